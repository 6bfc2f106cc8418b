"""The balance rows of the swimmer's DAE: the total force and torque on filament and head with the drive,
which close its kinematic unknowns (:class:`rodsim.swimmer.SwimmerDAE`, non-dimensional).

* axial motion (:meth:`Balances.axial`): the ``U`` row is the z-force balance (eq. ForceBalance /
  ForceBalancezBio; ``U = 0`` when held), the ``omega`` row the z-torque balance: magnetic (eq.
  TorqueBalance) ``M + head torque + filament torque = 0``, motor (eq. TorqueBalancezBioFil)
  ``M + filament torque = 0``, rotation: ``omega`` given;
* free motion (:meth:`Balances.free`): the total force and the total torque about the origin, with
  the applied torque ``M e`` (magnetic) or the head spinning at ``Omega + omega_rel e_z`` (motor;
  its torque is internal). Formulation: ``docs/free_motion.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .hydro import head as _head

__all__ = ["Balances"]


@dataclass(frozen=True)
class Balances:
    """The balances of one DAE: ``mode`` (``magnetic``, ``motor``, ``rotation``), ``held`` (rotation mode,
    translation held), ``sign_M`` (the drive's sign, 0 in rotation mode), ``omega_given`` (rotation mode's
    rate) and the head radius ``a``, non-dimensional."""

    mode: str
    held: bool
    sign_M: float
    omega_given: float
    a: float

    def axial(self, Fz, Tz, U, w, drive=1.0):
        """Axial motion: residuals of the ``U`` and ``omega`` rows from the filament's total z force and torque.

        ``drive`` in [0, 1] scales the applied torque (or prescribed rate): the
        switch-on ramp of the transient; 1 in the steady equations.
        """
        if self.held:
            rU = U
        else:
            rU = Fz + _head.head_force(U, self.a)
        if self.mode == "magnetic":
            rW = drive * self.sign_M + Tz + _head.head_torque(w, self.a)
        elif self.mode == "motor":
            rW = drive * self.sign_M + Tz
        else:
            rW = w - drive * self.omega_given
        return rU, rW

    def free(self, F_total, T_total, st, drive=1.0) -> np.ndarray:
        """Free motion: the six balances (total force; total torque about the origin), ``(6,)``, at the state
        ``st`` (:class:`rodsim.swimmer.State`: ``V``, ``Omega``, ``e``, ``omega_rel``).

        Magnetic: the applied torque is ``drive sign(M) e``. Motor: the motor
        torque is internal; the head spins at ``Omega + omega_rel e_z``.
        """
        spin = st.Omega if self.mode == "magnetic" else st.Omega + np.array([0.0, 0.0, st.omega_rel])
        Fh, Th = _head.head_loads(st.V, st.Omega, self.a, spin)
        T = T_total + Th
        if self.mode == "magnetic":
            T = T + drive * self.sign_M * st.e
        return np.concatenate([F_total + Fh, T])
