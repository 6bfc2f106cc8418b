"""The fields stage: the SI fields of a steady state (kinematics, shape, internal loads, torque, resistance).

:func:`steady_fields` reads a state ``y`` of :class:`rodsim.swimmer.SwimmerDAE` at zero rates:
the kinematics (free motion: ``U = U_mean``, ``omega = Omega . n``, :func:`screw`, with the
vectors and the rigid reference's wobble and orbit), the shape at the reported points, the internal
force and moment (:func:`rodsim.rod.statics.internal_loads`), the torque (applied, or in rotation
mode the one the prescribed rate takes), the head's rate (its model's
:meth:`~rodsim.hydro.base.HydroModel.head_rate`) and, translation held, the holding force. Every
driver's last stage (:mod:`rodsim.steady.level`, the torque sweep). :func:`kinematic_fields` is the part
that needs no drag (the kinematics and the shape of another state: the error terms of a nonlocal model,
whose loads at a new shape cost an assembly).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..hydro.head import head_force, head_torque
from ..rod.statics import internal_loads

__all__ = ["View", "steady_fields", "kinematic_fields", "positions_SI", "screw"]


class View(NamedTuple):
    """A steady state as the stages after the solve read it, asked of the DAE once (:func:`rodsim.steady.level.level`):
    its :meth:`~rodsim.swimmer.SwimmerDAE.unpack` at zero rates, its reported points
    (:meth:`~rodsim.swimmer.SwimmerDAE.reported`) and, when the stability check will read them, its
    ``(rotation_rate, wobble_rate)`` (:mod:`rodsim.steady.stability`'s shifts), non-dimensional."""

    state: object
    reported: object
    rates: tuple | None = None


def positions_SI(dae, y) -> np.ndarray:
    """Positions of the reported points (the clamp point, then the nodes beyond it), in metres."""
    return dae.points(dae.unpack(y).X) * dae.scales.length


def screw(V, Omega, n) -> dict:
    """``U_mean = V . n``, ``omega = Omega . n``, ``orbit_radius = |V - (V.n) n| / |omega|``, ``wobble_angle_deg``
    (angle between ``n`` and ``e_z``) of the rigid motion ``(V, Omega)`` about the axis ``n`` (any consistent units).

    ``orbit_radius`` is the radius of the lab circle the body origin describes (0 when ``omega = 0``).
    """
    V, Om, n = (np.asarray(v, float) for v in (V, Omega, n))
    U, w = float(V @ n), float(Om @ n)
    Vp = V - U * n
    orbit = float(np.linalg.norm(Vp) / abs(w)) if w != 0.0 else 0.0
    return dict(U_mean=U, omega=w, orbit_radius=orbit,
                wobble_angle_deg=math.degrees(math.atan2(math.hypot(n[0], n[1]), n[2])))


def steady_fields(dae, y, view=None) -> dict:
    """The SI fields of a :class:`rodsim.result.Result` at state ``y``: kinematics, shape, internal loads, torque.

    Free motion adds nothing to the shape fields (body frame, as in axial motion);
    the kinematics are ``U = U_mean``, ``omega = Omega . n`` (:func:`screw`) with the
    vectors ``velocity``, ``angular_velocity``, ``rotation_axis`` and the rigid
    reference's ``wobble_angle_deg0``, ``orbit_radius0`` (same discretisation). ``view``: the
    :class:`View` of ``y`` when the caller has it (its state and reported points).
    """
    sw = dae.swimmer
    sc = dae.scales
    st = dae.unpack(y) if view is None else view.state
    Xr, th, U, w = st.X, st.th, st.U, st.w
    sc_now = screw(st.V, st.Omega, st.n)
    Fr, T, Ft, Tt = dae.hydro.loads(Xr, np.zeros_like(Xr), np.zeros(dae.N - 1), st.V, st.Omega)
    Fz, Tz = Ft[2], Tt[2]
    # reported points: the clamp point s = 0 (no load of its own) and nodes 1..
    rp = dae.reported(st) if view is None else view.reported
    X = rp.x
    Fint, Mint = internal_loads(X, np.vstack([np.zeros(3), Fr[1:]]), T, np.diff(Xr, axis=0))
    if sw.mode == "motor" and dae.free:
        # the head's angular velocity Omega + omega_rel e_z, along the rotation axis
        w_head = float((st.Omega + np.array([0.0, 0.0, st.omega_rel])) @ st.n) * sc.rate
    elif sw.mode == "motor":
        # the motor's head turns where its torque balances (under nonlocal drag, in the filament's flow too)
        w_head = dae.hydro.head_rate(Xr, U, w) * sc.rate
    else:
        w_head = w * sc.rate
    if dae.free:
        rg = dae.rigid_free()
        sc_0 = screw(rg["V"], rg["Omega"], rg["n"])
    else:
        sc_0 = dict(wobble_angle_deg=0.0, orbit_radius=0.0)
    if sw.mode == "rotation":
        torque = -(Tz + head_torque(w, dae.a)) * sc.torque
    else:
        torque = sw.torque
    return dict(
        U=float(U * sc.speed), omega=float(w * sc.rate), omega_head=float(w_head),
        s=dae.s * sc.length, x_ref=rp.x_ref * sc.length, x=X * sc.length,
        dr=rp.dr * sc.length, theta=th,
        internal_force=Fint * sc.force, internal_moment=Mint * sc.torque, torque_applied=float(torque),
        U_mean=float(sc_now["U_mean"] * sc.speed), wobble_angle_deg=sc_now["wobble_angle_deg"],
        orbit_radius=sc_now["orbit_radius"] * sc.length, wobble_angle_deg0=sc_0["wobble_angle_deg"],
        orbit_radius0=sc_0["orbit_radius"] * sc.length, velocity=st.V * sc.speed,
        angular_velocity=st.Omega * sc.rate, rotation_axis=np.array(st.n, float),
        # translation held: the axial force that holds the swimmer balances the fluid's (head included)
        force_applied=float(-(Fz + head_force(U, dae.a)) * sc.force) if dae.held else math.nan,
    )


def kinematic_fields(dae, y, like: dict) -> dict:
    """``like`` (a level's fields) with the kinematics and the shape of state ``y`` (axial motion): what needs
    no hydrodynamic loads. The load-derived fields (``omega_head`` in motor mode, ``torque_applied`` in
    rotation mode, ``force_applied``) are NaN; the rest (internal loads, ``x``) stay ``like``'s."""
    sc = dae.scales
    st = dae.unpack(y)
    out = dict(like)
    out.update(U=float(st.U * sc.speed), omega=float(st.w * sc.rate), dr=dae.point_displacements_of(st.dX) * sc.length,
               U_mean=float(st.U * sc.speed), velocity=st.V * sc.speed, angular_velocity=st.Omega * sc.rate)
    out["omega_head"] = math.nan if dae.swimmer.mode == "motor" else out["omega"]
    for k in ("torque_applied", "force_applied"):
        out[k] = math.nan if dae.swimmer.mode == "rotation" or k == "force_applied" else like[k]
    return out
