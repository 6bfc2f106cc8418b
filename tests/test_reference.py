"""The rod's reference (:mod:`rodsim.rod.reference`) computes the natural strains with the energy's formula."""

import numpy as np
import pytest

from rodsim.helix import centreline, frenet_frame
from rodsim.rod import energy as E
from rodsim.rod.reference import make_reference


@pytest.mark.parametrize("N, handedness", [(8, 1), (40, -1)])
def test_reference_strains_are_the_energy_formula_bit_for_bit(N, handedness):
    # a perturbed helix, so that curvature and twist are not uniform along the rod
    rng = np.random.default_rng(N)
    s = np.linspace(0.0, 1.0, N)
    x = centreline(s, 0.1, 0.4, handedness, 0.3) + 1e-3 * rng.standard_normal((N, 3))
    d1, _, _ = frenet_frame(np.zeros(1), 0.5, 0.4, handedness)
    ref = make_reference(x, d1[0], 1.0, 0.8, 50.0)
    cols = E._cols
    z = np.zeros(N - 2)
    k1, k2, tau = E.bend_twist_strains(cols(x[:-2]), cols(x[1:-1]), cols(x[2:]), z, z,
                                       cols(ref.tbar[:-1]), cols(ref.ubar[:-1]), cols(ref.tbar[1:]),
                                       cols(ref.ubar[1:]))
    # the same operations in the same order: equal, not merely close
    assert np.array_equal(ref.kbar1, k1) and np.array_equal(ref.kbar2, k2) and np.array_equal(ref.taubar, tau)
    assert np.max(np.abs(ref.kbar1)) > 1e-2  # a curved reference (discrete curvature ~ h kappa): not zeros
    # and the reference carries no elastic force
    g = E.gradient(ref, np.zeros((N, 3)), np.zeros(N - 1))
    assert np.max(np.abs(g)) < 1e-9 * max(1.0, np.max(np.abs(E.gradient(ref, 1e-3 * rng.standard_normal((N, 3)),
                                                                         np.zeros(N - 1)))))
