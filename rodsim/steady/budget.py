"""The error budget of a case's extrapolated values, by source (``Result.error_budget``, issue 24).

Per quantity of ``error_estimate`` the terms are

* ``discretisation`` - the levels' Richardson estimate (:func:`rodsim.steady.extrapolate.combine`,
  or the geometric-tail bound of a model whose error expansion is irregular);
* ``roundoff`` - the deformation's round-off, from the base level's relative round-off ``r``
  (:func:`rodsim.steady.relax.shape_roundoff`): :data:`ROUNDOFF_SHAPE_ERROR` ``r |q|`` for the shape,
  :data:`ROUNDOFF_KINEMATIC_ERROR` ``r |delta q|`` for the speed and rate (docs/stiff_limit.md);
* ``time_tolerance`` - the steady equations' remaining error: the change under one more Newton
  update at each level (:func:`rodsim.steady.level.stretching`), carried to the combined value;
* ``stretching`` (``stretching = "inextensible"``) - the error of the tangent extrapolation to
  ``EA -> infinity``, measured on the base level (:func:`rodsim.steady.inextensible.tangent_error`);
* ``model`` (``stretching = "physical"``) - the distance from the inextensible filament the theory
  assumes; *not* part of the total, but counted for ``largest`` and ``total_vs_theory``.

``total`` (the numerical terms' sum) is ``error_estimate``. :func:`stretching_record` is
``Result.stretching``: which filament the values are, and the other one's values.
"""

from __future__ import annotations

import math

import numpy as np

from ..status import STEADY, message
from .extrapolate import lagrange_at

__all__ = ["budget", "budget_entry", "force_entry", "stretching_record", "ROUNDOFF_SHAPE_ERROR", "ROUNDOFF_KINEMATIC_ERROR",
           "RICHARDSON_PROPAGATION"]

#: the shape's round-off error, measured (docs/stiff_limit.md): at most 0.043 times the relative round-off
#: ``shape_roundoff`` of the base level times the deformation (abf, Salmonella, rotation; 1e-3 < r < 0.1), which
#: the differences between levels miss (they resolve each level's round-off, not their common floor)
ROUNDOFF_SHAPE_ERROR = 0.05
#: round-off of the kinematic changes (delta_U, delta_omega; and so of U, omega), measured: at most 5.2 times
#: the base level's relative round-off ``shape_roundoff`` times the change (docs/stiff_limit.md: Salmonella
#: 7.3% at r = 0.014, 0.72% at r = 0.0014; abf 0.9 r)
ROUNDOFF_KINEMATIC_ERROR = 5.2
#: the error of a Richardson value R = (4 q2 - q1)/3 from errors e_k of its levels: at most 5/3 max|e_k|
RICHARDSON_PROPAGATION = 5.0 / 3.0
_SHAPE = ("delta_x_L", "delta_y_L", "delta_z_L")
_KINEMATIC = {"delta_U": "delta_U", "U": "delta_U", "U_mean": "delta_U", "delta_omega": "delta_omega",
              "omega": "delta_omega"}
#: the quantities of the other stretching model in ``Result.stretching["other"]``
OTHER = ("U", "omega", "delta_U", "delta_omega", "delta_x_L", "delta_y_L", "delta_z_L")


def _roundoff_term(q: str, kin: dict, dr, r_off: float) -> float:
    """The round-off of quantity ``q`` from the base level's relative round-off ``r_off`` (0 where negligible)."""
    if not math.isfinite(r_off):
        return 0.0
    if q in _SHAPE:
        return ROUNDOFF_SHAPE_ERROR * r_off * abs(kin[q])
    if q == "delta_r":
        return ROUNDOFF_SHAPE_ERROR * r_off * float(np.max(np.abs(dr)))
    if q in _KINEMATIC:
        return ROUNDOFF_KINEMATIC_ERROR * r_off * abs(float(kin[_KINEMATIC[q]]))
    return 0.0


def _level_term(levels, attr: str, q: str, irregular: bool) -> float:
    """A per-level error term of ``q`` carried to the combined value (max over the levels, propagated)."""
    vals = [getattr(lv, attr).get(q, 0.0) for lv in levels]
    if any(v is None or not math.isfinite(v) for v in vals):
        return math.nan
    return max(vals) * (1.0 if irregular else RICHARDSON_PROPAGATION)


def _stretch_term(base, q: str):
    """``stretching = "inextensible"``: the tangent extrapolation's error of ``q`` (base level), else ``None``."""
    if base.dae.swimmer.stretching != "inextensible":
        return None
    if base.stretch_error is None:
        return math.nan
    return base.stretch_error.get(q, 0.0)


def _other_values(levels, q: str):
    """``q`` of every level under the other stretching model (None when a level lacks it)."""
    if not all(lv.fields_other for lv in levels):
        return None
    if q == "force_applied":
        return [lv.fields_other["force_applied"] for lv in levels]
    return [lv.quantities(lv.fields_other)[q] for lv in levels]


def _model_term(levels, q: str, value, combine_):
    """``stretching = "physical"``: |value - the inextensible limit's value| (the model term), else ``None``."""
    if levels[0].dae.swimmer.stretching != "physical":
        return None
    other = _other_values(levels, q)
    if other is None:
        return math.nan
    R, _, _ = combine_(other)
    return float(np.max(np.abs(np.asarray(value, float) - np.asarray(R, float))))


def _model_term_shape(levels, dr, combine_):
    """:func:`_model_term` of the whole shape ``delta_r`` (max norm)."""
    if levels[0].dae.swimmer.stretching != "physical":
        return None
    if not all(lv.fields_other for lv in levels):
        return math.nan
    s0 = levels[0].fields["s"]
    shapes = [levels[0].fields_other["dr"]] + [lagrange_at(lv.fields["s"], lv.fields_other["dr"], s0)
                                                for lv in levels[1:]]
    R, _, _ = combine_(shapes)
    return float(np.max(np.abs(np.asarray(dr) - R)))


def budget_entry(disc: float, roundoff: float, time_tol: float, stretching, model) -> dict:
    """One quantity's error budget: the terms, ``total`` (the numerical ones) and the ``largest`` term's name.

    ``total = discretisation + roundoff + time_tolerance (+ stretching)`` is ``error_estimate``;
    ``model`` (physical stretching against the inextensible theory) is not part of it, but counts
    for ``largest`` and ``total_vs_theory``.
    """
    terms = {"discretisation": disc, "roundoff": roundoff, "time_tolerance": time_tol}
    if stretching is not None:
        terms["stretching"] = stretching
    if model is not None:
        terms["model"] = model
    total = sum(v for k, v in terms.items() if k != "model" and math.isfinite(v))
    out = dict(terms, total=total)
    if model is not None:
        out["total_vs_theory"] = total + (model if math.isfinite(model) else 0.0)
    finite = {k: v for k, v in terms.items() if math.isfinite(v)}
    out["largest"] = max(finite, key=finite.get) if finite else None
    return out


def budget(levels, kin: dict, dr, disc: dict, combine_, irregular: bool) -> dict:
    """The error budget of every extrapolated quantity; ``disc``: the discretisation estimates of
    ``combine_`` (:func:`rodsim.steady.extrapolate.combine` or ``combine_tail``, ``irregular``)."""
    base = levels[0]
    out = {}
    for q, e in disc.items():
        value = dr if q == "delta_r" else kin[q]
        out[q] = budget_entry(e, _roundoff_term(q, kin, dr, base.roundoff),
                              _level_term(levels, "time_tolerance", q, irregular), _stretch_term(base, q),
                              _model_term_shape(levels, dr, combine_) if q == "delta_r"
                              else _model_term(levels, q, value, combine_))
    return out


def force_entry(levels, disc: float, value: float, combine_, irregular: bool) -> dict:
    """The budget entry of the holding force ``force_applied`` (translation held): no round-off term."""
    return budget_entry(disc, 0.0, _level_term(levels, "time_tolerance", "force_applied", irregular),
                        _stretch_term(levels[0], "force_applied"),
                        _model_term(levels, "force_applied", value, combine_))


def stretching_record(swimmer, levels, combine_) -> dict:
    """``Result.stretching``: which stretching model the values are, the EA of the physical levels, how the limit
    was taken and checked, and the other model's (extrapolated) values: both are stated."""
    base = levels[0]
    rec = {"model": swimmer.stretching, "EA": swimmer.EA,
           "method": message("stretching_inextensible" if swimmer.stretching == "inextensible"
                             else "stretching_physical")}
    if base.stretch_message:
        rec["check"] = base.stretch_message
    other = {}
    ok = all(lv.status == STEADY for lv in levels)
    for q in OTHER:
        vals = _other_values(levels, q) if ok else None
        if vals is None:
            continue
        other[q] = float(combine_(vals)[0]) if len(vals) > 1 else float(vals[0])
    if other:
        other["stretching"] = "physical" if swimmer.stretching == "inextensible" else "inextensible"
        rec["other"] = other
    return rec
