"""Rigid-body resistance of the discrete swimmer (``rodsim run --json``'s ``resistance``, issue 13).

Convention (SI): a rigid motion about the swimmer frame's origin (on the helix axis at the
clamp's height: the head centre is at ``(0, 0, -a)``) moves a material point ``x`` at
``U + Omega x x``; the force and torque (about the origin) that the fluid exerts are

    (F, T) = -R (U_x, U_y, U_z, Omega_x, Omega_y, Omega_z).

``R`` is positive definite (the dissipation ``(U, Omega) . R (U, Omega)`` is positive). The
paper writes the fluid's z force and torque as ``A U + B omega`` and ``B U + D omega`` (eqs.
Afil, Bfil, Dfil for the filament, A, B, D for filament and head), so its z-z entries are
``R[2, 2] = -A``, ``R[2, 5] = R[5, 2] = -B``, ``R[5, 5] = -D`` (the paper's A, D are negative
and B positive for a right-handed helix; R[2, 5] is negative).

``filament``: the reference filament alone (under ``"sbt"``: no head in the fluid);
``swimmer``: filament and head moving together (under ``"rft"`` the head is the isolated
sphere; under ``"sbt"`` the head interacts with the filament). Both include the filament's
local spin drag about the edge tangents. The matrices are the model's own
(:meth:`rodsim.hydro.base.HydroModel.resistance`, the one implementation); here they go to SI.
Under RFT the discrete rod's matrix converges to the paper's closed forms at second order in
the node spacing (tests/test_resistance.py).
"""

from __future__ import annotations

import numpy as np

__all__ = ["rigid_resistance", "si_resistance", "to_si"]


def to_si(R, viscosity: float, length: float) -> np.ndarray:
    """Non-dimensional (``mu = 1``, lengths in ``length``) 6x6 to SI: blocks scale as ``mu L``, ``mu L^2``, ``mu L^3``."""
    s = np.array([1.0, 1.0, 1.0, length, length, length])
    return np.asarray(R) * viscosity * length * s[:, None] * s[None, :]


def si_resistance(R, scales) -> dict:
    """``{"filament": 6x6, "swimmer": 6x6}`` (SI arrays) from a model's non-dimensional pair ``R = (R_filament,
    R_swimmer)`` (:meth:`~rodsim.hydro.base.HydroModel.resistance`) in the units ``scales``
    (:class:`rodsim.scales.Scales`)."""
    Rf, Rs = R
    mu, ell = scales.viscosity, scales.length
    return {"filament": to_si(Rf, mu, ell), "swimmer": to_si(Rs, mu, ell)}


def rigid_resistance(dae) -> dict:
    """:func:`si_resistance` of the rigid reference shape of ``dae`` (:class:`rodsim.swimmer.SwimmerDAE`)."""
    return si_resistance(dae.hydro.resistance(dae.ref.x), dae.scales)
