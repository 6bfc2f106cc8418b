"""Stiff-filament theory of Katsamba & Lauga, to compare the simulation with.

* :mod:`.closed` - the closed forms as printed (equation labels in docstrings);
* :mod:`.firstorder` - the exact first order in ``1/EI`` by quadrature, any shape;
* :mod:`.corrected` - corrected forms of printed formulas found wrong;
* :mod:`.resistance` - 6x6 resistance matrices (quadrature, head, the DAE's lumped RFT);
* :mod:`.free` - free swimming (six balances): rigid solution, exact first order, wobble stability.

:func:`summary` collects, for one swimmer, the numbers the simulator reports next
to its own (SI floats; ``None`` where no formula exists for the mode), in one pass whose
stages take the previous stage's values as data: the printed closed forms
(:func:`.closed.printed`), the exact first order, the corrected forms from the printed
ones (:func:`.corrected.from_printed`).
"""

from __future__ import annotations

import numpy as np

from . import closed, corrected, firstorder, free, resistance
from .closed import Helix
from .firstorder import Curve, FirstOrder, Physics, axial_first_order, first_order, first_order_helix, helix_curve

__all__ = [
    "closed",
    "corrected",
    "firstorder",
    "free",
    "resistance",
    "Helix",
    "Curve",
    "Physics",
    "FirstOrder",
    "first_order",
    "first_order_helix",
    "helix_curve",
    "summary",
    "recorded",
    "first_order_shape",
    "closed_form_shape",
]

_PANELS_PER_TURN = 4
_ORDER = 8


def summary(swimmer, *, panels_per_turn: int = _PANELS_PER_TURN, order: int = _ORDER) -> dict:
    """Theory values for ``swimmer`` (SI floats, ``None`` where a formula does not exist for the mode).

    Keys: ``U0``, ``omega0`` (closed form, exact for RFT on a helix; rotation mode:
    force balance with the prescribed rate), ``delta_U_first_order``,
    ``delta_omega_first_order``, ``delta_x_L_first_order``, ``delta_y_L_first_order``,
    ``delta_z_L_first_order`` (exact first order, :mod:`.firstorder`),
    ``delta_U_closed_form`` (eq. ``deltaUgenformCalculated`` as printed),
    ``delta_U_genform`` (eq. ``deltaUHelixGenform`` with the printed clamped
    ``delta A, B, D``), ``delta_U_corrected`` (same with the corrected ones),
    ``delta_U_small_head`` / ``delta_U_small_head_corrected`` (``Gamma`` forms),
    ``delta_z_L_closed_form`` (eq. ``extensioncompression`` as printed), ``delta_x_L_closed_form``,
    ``delta_y_L_closed_form`` (Appendix delta r at ``s = L`` as printed) and their
    ``_corrected`` versions, ``U0_first_order``, ``omega0_first_order`` (quadrature), ``P``.
    The closed forms use ``EI`` (they assume ``GJ = EI``); the first order uses both.

    Every key above is the axial model's (the paper's), whatever ``swimmer.motion``.
    For ``motion = "free"`` the free problem's keys are added (:func:`.free.free_summary`,
    full-tensor first order): ``motion``, ``U0_free``, ``omega0_free`` (rigid free
    swimmer: ``U_mean``, rate about the axis), ``wobble_angle_deg0``, ``orbit_radius0``,
    ``rotation_axis0``, ``velocity0``, ``angular_velocity0``, ``omega_rel0``;
    ``delta_U_first_order_free`` (of ``U_mean``), ``delta_omega_first_order_free``,
    ``delta_{x,y,z}_L_first_order_free``, ``delta_wobble_angle_deg_first_order``,
    ``delta_orbit_radius_first_order`` (linearised), ``wobble_angle_deg_first_order``,
    ``orbit_radius_first_order`` (from the first-order vectors), ``delta_rotation_axis_first_order``,
    ``delta_velocity_first_order``, ``delta_angular_velocity_first_order``; magnetic:
    ``nutation_rate`` (rad/s) and ``wobble_re_first_order`` (1/s, quasi-static stiff limit).
    """
    sw = swimmer
    rate, held = _prescribed(sw)
    p = Helix.from_swimmer(sw)
    # one pass, each stage taking the previous one's values: printed -> exact first order -> corrected
    pr = closed.printed(p, rate, held)
    fo = axial_first_order(sw, panels_per_turn, order)
    co = corrected.from_printed(p, pr, held)
    drL = fo.dr_L
    out = dict(
        U0=pr.U0,
        omega0=pr.omega0,
        U0_first_order=fo.U0,
        omega0_first_order=fo.omega0,
        P=float(sw.P),
        delta_U_first_order=fo.dU,
        delta_omega_first_order=fo.domega,
        delta_x_L_first_order=float(drL[0]),
        delta_y_L_first_order=float(drL[1]),
        delta_z_L_first_order=float(drL[2]),
        delta_z_L_closed_form=pr.dz_L,
        delta_z_L_closed_form_exact=pr.dz_L_exact,
        delta_x_L_closed_form=float(pr.r_L[0]),
        delta_y_L_closed_form=float(pr.r_L[1]),
        delta_x_L_corrected=float(co.r_L[0]),
        delta_y_L_corrected=float(co.r_L[1]),
        delta_z_L_corrected=float(co.r_L[2]),
    )
    if getattr(sw, "motion", "axial") == "free":
        fs = free.free_summary(sw, panels_per_turn=panels_per_turn, order=order)
        for k, v in fs.items():
            if k not in free.SUMMARY_DUPLICATES:
                out[free.SUMMARY_RENAMES.get(k, k)] = v
    out.update(
        delta_U_closed_form=pr.dU_calculated,
        delta_U_genform=pr.dU_genform,
        delta_U_corrected=co.dU,
        delta_U_small_head=pr.dU_small_head,
        delta_U_small_head_corrected=co.dU_small_head,
    )
    return out


def recorded(swimmer) -> dict:
    """:func:`summary`, its failure recorded as ``{"error": ...}`` (what a :class:`rodsim.result.Result` carries)."""
    try:
        return summary(swimmer)
    except (ArithmeticError, ValueError) as e:  # the quadrature's SI products out of range
        return {"error": f"theory not computed: {type(e).__name__}: {e}"}


def _prescribed(sw):
    """``(rotation_rate, held)`` of a rotation-mode swimmer, ``(None, False)`` of a torque-driven one."""
    if sw.mode == "rotation":
        return float(sw.rotation_rate), sw.translation == "held"
    return None, False


def first_order_shape(swimmer, s, *, panels_per_turn: int = _PANELS_PER_TURN, order: int = _ORDER) -> np.ndarray:
    """Exact first-order ``delta r(s)`` (SI), shape ``(len(s), 3)``, of the swimmer's own motion.

    ``motion = "free"``: the deformation under the load of the rigid free motion
    (:func:`.free.first_order_free_helix`); axial: :func:`.firstorder.first_order_helix`.
    """
    if getattr(swimmer, "motion", "axial") == "free":
        ff = free.first_order_free_helix(swimmer, panels_per_turn=panels_per_turn, order=order)
        return ff.shape_at(np.atleast_1d(np.asarray(s, float)))
    fo = axial_first_order(swimmer, panels_per_turn, order)
    return fo.shape_at(np.atleast_1d(np.asarray(s, float)))


def _shape(swimmer, s, fn):
    rate, held = _prescribed(swimmer)
    p = Helix.from_swimmer(swimmer)
    U0, w0 = closed.rigid_kinematics(p, rate, held)
    ax, az = closed.Ax(p, U0, w0), closed.Az(p, U0, w0)
    return fn(p, np.atleast_1d(np.asarray(s, float)), ax, az, w0)


def closed_form_shape(swimmer, s) -> np.ndarray:
    """``delta r(s)`` of Appendix ``AppendixCalcDeform`` as printed (SI), shape ``(len(s), 3)``."""
    return _shape(swimmer, s, closed.deltar_appendix)


def corrected_shape(swimmer, s) -> np.ndarray:
    """``delta r(s)`` of the Appendix with the sign correction of :func:`corrected.deltar_appendix`."""
    return _shape(swimmer, s, corrected.deltar_appendix)


__all__.append("corrected_shape")
