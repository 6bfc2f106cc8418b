"""Linear stability of the steady state: sparse shift-invert against dense QZ, and its use in run()."""

import numpy as np
import pytest

import rodsim
from dataclasses import replace

from rodsim.params import Numerics
from rodsim.solve import run
from rodsim.steady import newton_steady
from rodsim.steady.stability import growth_rate
from rodsim.swimmer import SwimmerDAE

N = 41


def _steady(P):
    sw = rodsim.preset("abf", youngs_modulus=1e10 * rodsim.preset("abf").P / P)
    d = SwimmerDAE(sw, Numerics(nodes=N))
    y0 = np.zeros(d.n)
    y0[d.iU], y0[d.iW] = d.rigid_kinematics()
    nr = newton_steady(d, y0)
    assert nr.converged
    return sw, d, nr.y


@pytest.mark.parametrize("P", [0.035, 3.0, 20.0])
def test_sparse_rightmost_eigenvalue_equals_dense_qz(P):
    # below, near and beyond the loss of stability (at 41 nodes near P = 5)
    _, d, y = _steady(P)
    lam_s = growth_rate(d, y, dense_max=0)
    lam_d = growth_rate(d, y, dense_max=10**6)
    assert lam_s.real == pytest.approx(lam_d.real, rel=1e-6, abs=1e-8 * abs(lam_d))
    # imaginary parts: measured 1.4e-8, 6e-11, 4e-12 relative (P = 0.035, 3, 20; the sparse LU in natural
    # ordering since free motion's pencils); the pencil's own sensitivity there (the Rayleigh refinement's
    # residual bound, rodsim.steady.stability.refined) is 4e-7 relative at P = 0.035: asserted 1e-7
    assert abs(lam_s.imag) == pytest.approx(abs(lam_d.imag), rel=1e-7)


def test_stable_steady_state_is_reported_stable():
    r = run(rodsim.preset("abf"), Numerics(nodes=N))
    assert r.status == "steady"
    assert r.stability["stable"] is True and r.stability["growth_rate"] < 0
    assert r.to_dict()["stability"]["stable"] is True


def test_unstable_steady_state_is_not_steady():
    # beyond the Hopf point: loose-tolerance IDA damps the growing oscillation
    # numerically and settles, Newton polishes, the eigenvalue exposes it
    sw, d, y = _steady(20.0)
    lam = growth_rate(d, y, dense_max=10**6)
    assert lam.real > 0
    # the attractor off: the unstable steady state is the subject (with it on, the run would go on to the orbit)
    r = run(sw, Numerics(nodes=N, wall_time_max=30, attractor="off"))
    assert r.status == "not_steady" and r.stability["stable"] is False
    assert "linearly unstable" in r.message
    assert r.stability["growth_rate"] == pytest.approx(lam.real * d.scales.rate, rel=1e-6)


def test_stability_check_can_be_switched_off():
    r = run(rodsim.preset("abf"), Numerics(nodes=N, check_stability=False))
    assert r.status == "steady" and r.stability == {}


CASES = [
    ("abf", dict(alpha_deg=20.0), 0.5),
    ("abf", dict(alpha_deg=70.0, handedness=-1), 2.0),
    ("abf", dict(alpha_deg=45.0), 12.0),
    ("salmonella", dict(alpha_deg=15.0), 0.19),
    ("salmonella", dict(alpha_deg=45.0), 1.0),
    ("salmonella", dict(alpha_deg=80.0, handedness=-1), 5.0),
    ("abf", dict(mode="rotation", rotation_rate=2e4), None),
    ("abf", dict(mode="rotation", rotation_rate=5e3, translation="held"), None),
]


@pytest.mark.parametrize("name,kw,P", CASES)
def test_sparse_shifts_find_the_rightmost_eigenvalue(name, kw, P):
    # the shifts 0 and i omega find the mode that dense QZ says is rightmost,
    # over presets, actuation modes, handedness, angles and stiffness on both
    # sides of the loss of stability
    sw = rodsim.preset(name, **kw)
    if P is not None:
        sw = replace(sw, youngs_modulus=None, bending_stiffness=sw.EI * sw.P / P)
    d = SwimmerDAE(sw, Numerics(nodes=31))
    y0 = np.zeros(d.n)
    y0[d.iU], y0[d.iW] = d.rigid_kinematics()
    nr = newton_steady(d, y0)
    assert nr.converged
    lam_s = growth_rate(d, nr.y, dense_max=0)
    lam_d = growth_rate(d, nr.y, dense_max=10**6)
    assert lam_s.real == pytest.approx(lam_d.real, rel=1e-6, abs=1e-8 * abs(lam_d))


@pytest.mark.parametrize("P", [0.035, 20.0])
def test_shifted_pencil_is_scipys_sum_bit_for_bit(P):
    # the shift-invert matrix formed on the pencil's shared pattern is SciPy's (A + sigma B) with its zeros
    # dropped, bit for bit (data, indices, indptr), and the eigenvalues from it are the same numbers
    from scipy.sparse.linalg import splu

    from rodsim.steady import stability as S

    _, d, y = _steady(P)
    A, B = S.pencil(d, y)
    for sigma in S.shifts(d, y):
        dtype = complex if np.iscomplexobj(sigma) and sigma.imag != 0.0 else float
        old = (A + (sigma if dtype is complex else float(sigma)) * B).astype(dtype).tocsc()
        new = S._shifted(A, B, sigma if dtype is complex else float(sigma))
        assert new.dtype == old.dtype and new.nnz == old.nnz < A.nnz  # the pattern's explicit zeros dropped
        assert np.array_equal(new.indptr, old.indptr) and np.array_equal(new.indices, old.indices)
        assert new.data.tobytes() == old.data.tobytes()
        b = np.arange(d.n, dtype=dtype)
        assert splu(new, permc_spec=S.PERMC).solve(b).tobytes() == splu(old, permc_spec=S.PERMC).solve(b).tobytes()
    # another pattern (not shared): SciPy's sum itself
    B2 = B.copy()
    B2.data[:] = 0.0
    B2.eliminate_zeros()
    got = S._shifted(A, B2, 0.5)
    assert (got != (A + 0.5 * B2).tocsc()).nnz == 0
