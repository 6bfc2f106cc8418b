"""The outcome of one run: status, kinematics, shape, solver counters, JSON; and its assembly.

:func:`assemble` builds the :class:`Result` from a case's levels (:mod:`rodsim.steady.level`) and
their extrapolation (:func:`rodsim.solve.extrapolated`), with IDA's counters and the theory
(:func:`rodsim.theory.summary`); :func:`not_computed`, the result of a case that computed nothing
(its wall-time budget ran out). All fields are SI. ``delta_* = value(steady) - value(rigid reference)``, the
rigid reference being the undeformed discrete helix moving rigidly (its
``U0``, ``omega0`` come from the same discretisation). End values are taken
at ``s = L`` in the frame that co-moves with the head.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .hydro import model_class
from .hydro.base import IRREGULAR
from .jsonsafe import clean
from .params import Numerics, Swimmer
from .status import CASE as STATUSES
from .status import DIVERGED, NOT_STEADY, PATH_IDA, PATH_NONE, PERIODIC, SOLVER_FAILED, STEADY
from .status import message as _message

__all__ = ["Result", "STATUSES", "QUANTITIES", "VECTORS", "assemble", "not_computed"]

#: the per-level, extrapolated and error-estimated quantities (SI; ``--json`` keys of the same names)
QUANTITIES = ("U0", "omega0", "U", "omega", "omega_head", "delta_U", "delta_omega", "delta_x_L", "delta_y_L",
              "delta_z_L", "torque_applied", "U_mean", "wobble_angle_deg", "orbit_radius", "wobble_angle_deg0",
              "orbit_radius0", "velocity", "angular_velocity", "rotation_axis")
#: the vector quantities among them (3 components each, extrapolated componentwise; error: max over components)
VECTORS = ("velocity", "angular_velocity", "rotation_axis")


def _frozen(a):
    if a is None:
        return None
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, repr=False)
class Result:
    """Steady state (or last state) of one swimmer; immutable once :func:`rodsim.run` returns.

    Attributes
    ----------
    swimmer, numerics : the case.
    status : {"steady", "not_steady", "diverged", "solver_failed", "periodic"}
        See :mod:`rodsim.status`; ``success`` is ``status`` steady or periodic.
    message : str
        What happened, in words (for a failure, the solver's own message).
    U, omega : float
        Steady swimming speed [m/s] and rotation rate of the filament [1/s] (lab frame).
    omega_head : float
        Rotation rate of the head [1/s] (equal to ``omega`` except in motor mode).
    U0, omega0 : float
        Rigid-helix kinematics of the same discretisation [m/s, 1/s].
    s : (N,) array
        Arclength of the reported points [m] (the clamp point ``s = 0``, then the nodes).
    x_ref, x : (N, 3) arrays
        Reference and final positions [m] of the base level (co-moving frame, clamp at s = 0):
        its own discrete steady state, consistent with ``theta`` and the internal loads.
    dr : (N, 3) array
        Displacement ``delta r`` [m] at the same points: the Richardson extrapolation over the
        levels when the run extrapolated, else ``x - x_ref`` (formed from the displacement
        unknowns: no cancellation for a stiff rod). ``delta_r`` and ``delta_*_L`` read it.
    theta : (N-1,) array
        Twist angle of each edge relative to its reference frame [rad].
    internal_force, internal_moment : (N, 3) arrays
        Internal force ``F(s)`` [N] and moment ``M(s)`` [N m] exerted by the part
        ``s' > s`` on the part ``s' < s`` (eqs. Fintegral, Mintegral with the discrete drag).
    torque_applied : float
        The z torque on the swimmer [N m] (magnetic/motor: the given M; rotation
        mode: the torque needed to keep the prescribed rate).
    steps, nfev, njev, nlu : int
        IDA's own counters: steps, residual and Jacobian evaluations, LU factorisations.
    newton_iterations : int
        Newton iterations of the polish and of the near-steady checks (not IDA's).
    wall_time_s : float
    newton, stability : dict
        The Newton cross-check and the stability verdict (:class:`rodsim.steady.Stability`).
    path : str
        How the base level's steady state was reached: ``ida`` (time stepping from the rigid helix),
        ``continuation`` or ``ida+newton`` (the fallback after time stepping failed,
        :mod:`rodsim.steady.fallback`; ``fallback`` then holds its record), ``newton`` / ``continuation``
        for the levels of a branch, ``none`` (not computed: a rod too stiff for double precision,
        :data:`rodsim.solve.ROUNDOFF_LIMIT`).
    levels : tuple of dict
        One entry per resolution (``nodes``, ``status``, ``message``, ``stable``, the
        :data:`QUANTITIES` unextrapolated, and the arrays ``s``, ``dr`` of its own points).
    error_estimate : dict
        Estimated absolute discretisation error of each extrapolated quantity (SI;
        ``delta_r``: max over the points); empty for a single level or a failed run.
    observed_order : dict or None
        Observed order of convergence of each quantity over three levels (2 expected).
    force_applied : float
        Rotation mode with the translation held: the axial force [N] that holds the swimmer
        (minus the fluid's z force on filament and head); NaN otherwise.
    resistance : dict or None
        ``{"filament": (6, 6), "swimmer": (6, 6)}`` rigid resistance [SI] of the reference
        filament alone and of the whole rigid swimmer for the chosen hydrodynamics, about the
        frame's origin on the helix axis: the fluid's force and torque are ``-R (U, Omega)``
        (:mod:`rodsim.hydro.resistance`; extrapolated entrywise over the levels).
    resistance_error_estimate : dict or None
        Entrywise error estimate of ``resistance`` (as ``error_estimate``).
    error_budget : dict or None
        Per quantity of ``error_estimate``: its terms by source, ``discretisation`` (the
        levels' Richardson estimate), ``roundoff`` (the deformation's round-off,
        docs/stiff_limit.md), ``time_tolerance`` (the steady equations' remaining error: one more
        Newton update), ``stretching`` (``stretching = "inextensible"``: the error of the
        extrapolation to ``EA -> infinity``), ``model`` (``stretching = "physical"``: the
        difference from the inextensible filament the theory assumes; *not* in the total), and
        ``total`` (= ``error_estimate``), ``total_vs_theory`` (total + model), ``largest`` (the
        name of the largest term).
    stretching : dict or None
        Which stretching model the values are (``model``: ``physical`` or ``inextensible``),
        the ``EA`` of the physical levels, the ``method`` and ``check`` of the limit, and
        ``other``: the same quantities under the other model (extrapolated alike).
    transient : tuple of (t, x) pairs
        Sampled shapes from the rigid helix on (only when requested).
    theory : dict or None
        :func:`rodsim.theory.summary` of the swimmer (``None`` when skipped).
    motion : {"axial", "free"}
        ``Swimmer.motion``. In free motion ``U`` is ``U_mean``, ``omega`` the rate about
        ``rotation_axis``, ``U0``, ``omega0`` those of the rigid *free* swimmer (same
        discretisation), so ``delta_U`` is the change from the rigid free swimmer.
    velocity, angular_velocity : (3,) arrays
        Velocity of the body origin [m/s] and angular velocity [1/s] (filament frame).
    rotation_axis : (3,) array
        Unit rotation axis in the filament frame (``n_z > 0``; magnetic: the torque's direction).
    U_mean : float
        ``velocity . rotation_axis`` [m/s], the mean lab speed along the rotation axis (axial: ``U``).
    wobble_angle_deg : float
        Angle between ``rotation_axis`` and the helix axis ``e_z`` [deg] (axial: 0).
    orbit_radius : float
        Radius of the lab circle the body origin describes, ``|V - (V.n) n| / |omega|`` [m] (axial: 0).
    wobble_angle_deg0, orbit_radius0 : float
        The same for the rigid free swimmer of the same discretisation (axial: 0).
    """

    swimmer: Swimmer
    numerics: Numerics
    status: str
    message: str
    U: float = math.nan
    omega: float = math.nan
    omega_head: float = math.nan
    U0: float = math.nan
    omega0: float = math.nan
    s: np.ndarray | None = None
    x_ref: np.ndarray | None = None
    x: np.ndarray | None = None
    dr: np.ndarray | None = None
    theta: np.ndarray | None = None
    internal_force: np.ndarray | None = None
    internal_moment: np.ndarray | None = None
    torque_applied: float = math.nan
    t_final: float = math.nan
    steps: int = 0
    nfev: int = 0
    njev: int = 0
    nlu: int = 0
    newton_iterations: int = 0
    wall_time_s: float = 0.0
    shape_rate: float = math.nan
    rtol_used: float = math.nan
    path: str = PATH_IDA
    fallback: dict = field(default_factory=dict)
    newton: dict = field(default_factory=dict)
    stability: dict = field(default_factory=dict)
    history: dict = field(default_factory=dict)
    transient: tuple = ()
    theory: dict | None = None
    levels: tuple = ()
    error_estimate: dict = field(default_factory=dict)
    observed_order: dict | None = None
    motion: str = "axial"
    velocity: np.ndarray | None = None
    angular_velocity: np.ndarray | None = None
    rotation_axis: np.ndarray | None = None
    U_mean: float = math.nan
    wobble_angle_deg: float = math.nan
    orbit_radius: float = math.nan
    wobble_angle_deg0: float = math.nan
    orbit_radius0: float = math.nan
    force_applied: float = math.nan
    resistance: dict | None = None
    resistance_error_estimate: dict | None = None
    error_budget: dict | None = None
    stretching: dict | None = None
    attractor: dict | None = None
    attractor_frames: dict | None = field(default=None, compare=False)

    def __post_init__(self):
        for name in ("s", "x_ref", "x", "dr", "theta", "internal_force", "internal_moment", "velocity",
                     "angular_velocity", "rotation_axis"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        if self.status not in STATUSES:
            raise ValueError(f"status {self.status!r} not in {STATUSES}")
        if self.status in (DIVERGED, SOLVER_FAILED):
            # the kinematics of a failed step are not a result (seen: U = 5.8e274 m/s): null in the JSON;
            # the shape stays the last state IDA accepted, for diagnosis
            for name in ("U", "omega", "omega_head", "U_mean", "wobble_angle_deg", "orbit_radius"):
                object.__setattr__(self, name, math.nan)
            for name in ("velocity", "angular_velocity", "rotation_axis"):
                object.__setattr__(self, name, None)
        object.__setattr__(self, "transient", tuple(self.transient))
        object.__setattr__(self, "levels", tuple(self.levels))

    # --- derived ----------------------------------------------------------
    @property
    def success(self) -> bool:
        """A steady state, or (past the loss of stability) a computed periodic attractor."""
        return self.status in (STEADY, PERIODIC)

    @property
    def nodes(self) -> int:
        return 0 if self.s is None else int(len(self.s))

    @property
    def delta_r(self) -> np.ndarray | None:
        """The displacement [m]: ``dr`` (extrapolated when the run was), else ``x - x_ref``."""
        if self.dr is not None:
            return self.dr
        if self.x is None or self.x_ref is None:
            return None
        return self.x - self.x_ref

    @property
    def delta_U(self) -> float:
        return self.U - self.U0

    @property
    def delta_omega(self) -> float:
        return self.omega - self.omega0

    def _end(self, k: int) -> float:
        d = self.delta_r
        return math.nan if d is None else float(d[-1, k])

    @property
    def delta_x_L(self) -> float:
        return self._end(0)

    @property
    def delta_y_L(self) -> float:
        return self._end(1)

    @property
    def delta_z_L(self) -> float:
        return self._end(2)

    @property
    def P(self) -> float:
        return self.swimmer.P

    @property
    def chi(self) -> float:
        return self.swimmer.chi(self.omega0)

    def replace(self, **changes) -> "Result":
        """A copy with ``changes`` (the result itself stays immutable)."""
        import dataclasses

        return dataclasses.replace(self, **changes)

    # --- outputs ----------------------------------------------------------
    def to_dict(self) -> dict:
        """The public JSON object of ``rodsim run --json`` (model.md); non-finite values become null."""
        d = {
            "U0": self.U0,
            "omega0": self.omega0,
            "U": self.U,
            "omega": self.omega,
            "omega_head": self.omega_head,
            "delta_U": self.delta_U,
            "delta_omega": self.delta_omega,
            "delta_z_L": self.delta_z_L,
            "delta_x_L": self.delta_x_L,
            "delta_y_L": self.delta_y_L,
            "P": self.P,
            "chi": self.chi,
            "status": self.status,
            "success": self.success,
            "message": self.message,
            "nodes": self.nodes,
            "wall_time_s": self.wall_time_s,
            "steps": self.steps,
            "nfev": self.nfev,
            "njev": self.njev,
            "nlu": self.nlu,
            "newton_iterations": self.newton_iterations,
            "path": self.path,
            "fallback": self.fallback,
            "t_final": self.t_final,
            "shape_rate": self.shape_rate,
            "rtol_used": self.rtol_used,
            "torque_applied": self.torque_applied,
            "motion": self.motion,
            "U_mean": self.U_mean,
            "wobble_angle_deg": self.wobble_angle_deg,
            "orbit_radius": self.orbit_radius,
            "rotation_axis": self.rotation_axis,
            "velocity": self.velocity,
            "angular_velocity": self.angular_velocity,
            "wobble_angle_deg0": self.wobble_angle_deg0,
            "orbit_radius0": self.orbit_radius0,
            "U_hat": self.swimmer.U_hat,
            "newton": self.newton,
            "stability": self.stability,
            "swimmer": self.swimmer.to_dict(),
            "numerics": self.numerics.to_dict(),
        }
        d["levels"] = [{k: v for k, v in lv.items() if k not in ("s", "dr")} for lv in self.levels]
        d["error_estimate"] = ({k: self.error_estimate.get(k) for k in QUANTITIES + ("delta_r",)}
                               if self.error_estimate else None)
        if self.observed_order is not None:
            d["observed_order"] = self.observed_order
        if d["error_estimate"] is not None and "force_applied" in self.error_estimate:
            d["error_estimate"]["force_applied"] = self.error_estimate["force_applied"]
        d["error_budget"] = self.error_budget
        d["stretching"] = self.stretching
        if math.isfinite(self.force_applied):
            d["force_applied"] = self.force_applied
        if self.resistance is not None:
            d["resistance"] = {k: np.asarray(v).tolist() for k, v in self.resistance.items()}
            if self.resistance_error_estimate is not None:
                d["resistance_error_estimate"] = {k: np.asarray(v).tolist()
                                                  for k, v in self.resistance_error_estimate.items()}
        _attractor_keys(self, d)
        if self.theory is not None:
            d["theory"] = self.theory
        return clean(d)

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), allow_nan=False, **kw)

    def summary(self) -> str:
        """The text table of ``rodsim run``: simulation beside the theory (SI)."""
        return summary_text(self)

    def __str__(self) -> str:
        return self.summary()

    def __repr__(self) -> str:
        sw = self.swimmer
        return (f"Result(status={self.status!r}, mode={sw.mode!r}, alpha_deg={sw.alpha_deg:g}, nodes={self.nodes}, "
                f"U={self.U:.6g}, omega={self.omega:.6g}, delta_U={self.delta_U:.4g}, "
                f"delta_z_L={self.delta_z_L:.4g}, P={self.P:.4g}, wall_time_s={self.wall_time_s:.3g})")


#: the attractor's top-level ``--json`` keys (model.md, third round), each with its ``error_estimate`` entry
ATTRACTOR_KEYS = ("period", "U_mean", "omega_mean", "delta_U_mean", "amplitude", "cycles", "tilt_mean_deg",
                  "amplitude_s", "lab_rate", "force_mean")


def _attractor_keys(res: "Result", d: dict) -> None:
    """The attractor's keys of ``--json``: ``attractor`` (kind), ``self_contact``, the :data:`ATTRACTOR_KEYS`
    and ``attractor_detail`` (the whole record). A steady state is its own attractor (period null,
    amplitude 0, the averages its values); not computed: ``attractor`` null."""
    a = res.attractor
    ee = d.get("error_estimate")
    if a is None:
        kind = STEADY if res.status == STEADY else None
        d["attractor"], d["self_contact"] = kind, (False if kind else None)
        if kind:
            held = math.isfinite(res.force_applied)
            d.update(period=None, omega_mean=res.omega, delta_U_mean=res.delta_U, amplitude=0.0, cycles=0,
                     tilt_mean_deg=res.wobble_angle_deg, amplitude_s=0.0, lab_rate=None,
                     force_mean=res.force_applied if held else None)
            if ee:
                ee.update(period=None, omega_mean=ee.get("omega"), delta_U_mean=ee.get("delta_U"), amplitude=0.0,
                          cycles=None, tilt_mean_deg=ee.get("wobble_angle_deg"), amplitude_s=0.0, lab_rate=None,
                          force_mean=ee.get("force_applied") if held else None)
        else:
            d.update({k: None for k in ATTRACTOR_KEYS if k != "U_mean"})
        return
    d["attractor"] = a.get("attractor")
    d["self_contact"] = bool(a.get("self_contact"))
    periodic = a.get("attractor") == PERIODIC
    # another steady state (polished, checked: docs/attractor.md 2.5) reports its own U as U_mean, with its bars
    settled = a.get("attractor") == STEADY and a.get("U_mean") is not None
    for k in ATTRACTOR_KEYS:
        if k == "U_mean" and not (periodic or settled):
            continue  # not periodic: U_mean stays the (unstable) steady state's
        d[k] = a.get(k)
    d["attractor_detail"] = a
    aee = a.get("error_estimate") or {}
    if periodic or (settled and aee):
        if d.get("error_estimate") is None:
            d["error_estimate"] = {}
        for k in ATTRACTOR_KEYS:
            d["error_estimate"][k] = aee.get(k)


def _levels_checked(res) -> str:
    """The summary's note on which levels' stability was checked (``numerics.stability_levels``)."""
    n = len(res.levels)
    if n <= 1:
        return ""
    skipped = [lv["stability_message"] for lv in res.levels if isinstance(lv, dict) and "stability_message" in lv]
    if not skipped:
        return f" (base level; all {n} levels checked)"
    return f" (base level; {n - len(skipped)} of {n} levels checked, the others {skipped[0]})"


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.6g}"


def _pm(res: Result, name: str, value) -> str:
    """``value +- error estimate`` (the estimate to 2 digits), or the value alone."""
    e = res.error_estimate.get(name) if res.error_estimate else None
    if e is None or value is None or not math.isfinite(value):
        return _fmt(value)
    return f"{value:.6g} +- {e:.2g}"


_HYDRO_LABEL = {"sbt": ", SBT hydrodynamics", "sbt-rss": ", SBT hydrodynamics (regularized segments)"}


def summary_text(res: Result) -> str:
    """Simulation (with its discretisation error) beside first order and closed form, one screen."""
    if res.motion == "free":
        return _free_summary_text(res)
    sw = res.swimmer
    th = res.theory or {}
    nodes = ", ".join(str(lv["nodes"]) for lv in res.levels) or str(res.nodes)
    w = 28
    hydro = getattr(sw, "hydrodynamics", "rft")
    sbt = hydro != "rft"
    irregular = model_class(hydro).error_expansion == IRREGULAR
    how = " (finest level, tail bound)" if irregular else " (extrapolated)"
    lines = [
        f"rodsim run: {sw.mode} swimmer, alpha = {sw.alpha_deg:g} deg, h = {sw.handedness:+d}, L = {sw.L:.4g} m, "
        f"N = {nodes} nodes" + (how if len(res.levels) > 1 and res.error_estimate else "") + _HYDRO_LABEL.get(hydro, ""),
        f"  status      {res.status}: {res.message}",
        f"  P = M L/EI  {sw.P:.4g}      chi = zeta_perp omega0 L^4/EI  {res.chi:.4g}",
        f"  {'':12s}{'simulation':>{w}s}{'first order':>16s}{'closed form':>16s}"
        + ("   (theory: RFT)" if sbt else ""),
        f"  {'U0 [m/s]':12s}{_pm(res, 'U0', res.U0):>{w}s}{_fmt(th.get('U0')):>16s}",
        f"  {'U [m/s]':12s}{_pm(res, 'U', res.U):>{w}s}",
        f"  {'omega [1/s]':12s}{_pm(res, 'omega', res.omega):>{w}s}",
        f"  {'delta U':12s}{_pm(res, 'delta_U', res.delta_U):>{w}s}{_fmt(th.get('delta_U_first_order')):>16s}"
        f"{_fmt(th.get('delta_U_closed_form')):>16s}",
        f"  {'delta z(L)':12s}{_pm(res, 'delta_z_L', res.delta_z_L):>{w}s}"
        f"{_fmt(th.get('delta_z_L_first_order')):>16s}{_fmt(th.get('delta_z_L_closed_form')):>16s}",
        f"  {'delta x(L)':12s}{_pm(res, 'delta_x_L', res.delta_x_L):>{w}s}{_fmt(th.get('delta_x_L_first_order')):>16s}",
        f"  {'delta y(L)':12s}{_pm(res, 'delta_y_L', res.delta_y_L):>{w}s}{_fmt(th.get('delta_y_L_first_order')):>16s}",
        f"  solver      {res.steps} steps, {res.nfev} residuals, {res.njev} Jacobians, {res.nlu} LU (IDA), "
        f"{res.newton_iterations} Newton iterations, {res.wall_time_s:.3f} s wall",
    ]
    if sw.mode == "motor":
        lines.insert(7, f"  {'omega_head':12s}{_pm(res, 'omega_head', res.omega_head):>{w}s}")
    lines.extend(_stretching_lines(res))
    if res.observed_order:
        po = res.observed_order
        expect = "no clean order" if irregular else "2 expected"
        lines.append("  order       observed over the levels (" + expect + "): "
                     + ", ".join(f"{k} {po[k]:.2f}" for k in ("U", "delta_U", "delta_z_L") if po.get(k) is not None
                                 and math.isfinite(po[k])))
    if res.newton and "U_rel_diff" in res.newton:
        lines.append(f"  Newton      |U_ida - U_newton|/U = {res.newton['U_rel_diff']:.2e} ({res.newton['message']})")
    st = res.stability or {}
    if st.get("stable") is not None:
        lines.append(f"  stability   {'stable' if st['stable'] else 'UNSTABLE'}: rightmost eigenvalue "
                     f"{st['growth_rate']:.4g} 1/s, frequency {st['growth_frequency']:.4g} rad/s"
                     + _levels_checked(res))
    elif st.get("message"):
        lines.append(f"  stability   {st['message']}")
    lines.extend(attractor_lines(res))
    return "\n".join(lines)


_TERM_NAMES = {"discretisation": "discretisation", "roundoff": "round-off", "time_tolerance": "steady-solve tolerance",
               "stretching": "extrapolation to EA -> inf", "model": "model: the rod's extensibility"}


def _stretching_lines(res: Result) -> list[str]:
    """The stretching model of the values, and per shape/speed quantity the total error and its largest term."""
    st = res.stretching or {}
    out = []
    if st:
        if st.get("model") == "inextensible":
            out.append("  stretching  inextensible (EA -> inf, the theory's filament; extrapolated from "
                       f"EA = {st.get('EA', math.nan):.3g} N)")
        else:
            other = (st.get("other") or {}).get("delta_z_L")
            out.append(f"  stretching  physical (EA = {st.get('EA', math.nan):.3g} N); the inextensible filament of "
                       "the theory: delta z(L) = " + _fmt(other) + " (--set stretching=inextensible)")
    b = res.error_budget or {}
    for name, label in (("delta_U", "delta U"), ("delta_z_L", "delta z(L)")):
        e = b.get(name)
        if not e:
            continue
        big = e.get("largest")
        line = f"  error       {label}: total {e['total']:.2g}, largest term {_TERM_NAMES.get(big, big)}"
        if big is not None:
            line += f" ({e[big]:.2g})"
        if "model" in e and big == "model":
            line += f"; against the theory {e['total_vs_theory']:.2g}"
        out.append(line)
    return out


def _vec(v) -> str:
    return "n/a" if v is None else "(" + ", ".join(f"{float(c):.6g}" for c in v) + ")"


def _free_summary_text(res: Result) -> str:
    """The free-motion table: simulation, first order of the free problem, first order of the axial model
    (the paper's), printed closed form (axial)."""
    sw = res.swimmer
    th = res.theory or {}
    nodes = ", ".join(str(lv["nodes"]) for lv in res.levels) or str(res.nodes)
    w = 28
    hdr = f"  {'':14s}{'simulation':>{w}s}{'1st order free':>16s}{'1st order axial':>16s}{'closed form':>16s}"

    def row(label, name, value, free_key=None, axial_key=None, closed_key=None):
        out = f"  {label:14s}{_pm(res, name, value) if name else _fmt(value):>{w}s}"
        for k in (free_key, axial_key, closed_key):
            out += f"{_fmt(th.get(k)) if k else '':>16s}"
        return out.rstrip()

    lines = [
        f"rodsim run: {sw.mode} swimmer, free motion, alpha = {sw.alpha_deg:g} deg, h = {sw.handedness:+d}, "
        f"L = {sw.L:.4g} m, N = {nodes} nodes" + (" (extrapolated)" if len(res.levels) > 1 and res.error_estimate else ""),
        f"  status      {res.status}: {res.message}",
        f"  P = M L/EI  {sw.P:.4g}      chi = zeta_perp omega0 L^4/EI  {res.chi:.4g}",
        hdr,
        row("U0 [m/s]", "U0", res.U0, "U0_free", "U0"),
        row("U_mean [m/s]", "U", res.U),
        row("omega [1/s]", "omega", res.omega),
        row("delta U", "delta_U", res.delta_U, "delta_U_first_order_free", "delta_U_first_order",
            "delta_U_closed_form"),
        row("delta z(L)", "delta_z_L", res.delta_z_L, "delta_z_L_first_order_free", "delta_z_L_first_order",
            "delta_z_L_closed_form"),
        row("delta x(L)", "delta_x_L", res.delta_x_L, "delta_x_L_first_order_free", "delta_x_L_first_order"),
        row("delta y(L)", "delta_y_L", res.delta_y_L, "delta_y_L_first_order_free", "delta_y_L_first_order"),
        row("wobble [deg]", "wobble_angle_deg", res.wobble_angle_deg, "wobble_angle_deg_first_order"),
        row("  rigid", "wobble_angle_deg0", res.wobble_angle_deg0, "wobble_angle_deg0"),
        row("orbit r [m]", "orbit_radius", res.orbit_radius, "orbit_radius_first_order"),
        row("  rigid", "orbit_radius0", res.orbit_radius0, "orbit_radius0"),
        f"  axis        {_vec(res.rotation_axis)} (filament frame)",
        f"  V [m/s]     {_vec(res.velocity)}",
        f"  Omega [1/s] {_vec(res.angular_velocity)}",
        f"  solver      {res.steps} steps, {res.nfev} residuals, {res.njev} Jacobians, {res.nlu} LU (IDA), "
        f"{res.newton_iterations} Newton iterations, {res.wall_time_s:.3f} s wall",
    ]
    if sw.mode == "motor":
        lines.insert(7, row("omega_head", "omega_head", res.omega_head))
    lines.extend(_stretching_lines(res))
    if res.observed_order:
        po = res.observed_order
        lines.append("  order       observed over the levels (2 expected): "
                     + ", ".join(f"{k} {po[k]:.2f}" for k in ("U", "delta_U", "wobble_angle_deg", "delta_z_L")
                                 if po.get(k) is not None and math.isfinite(po[k])))
    if res.newton and "U_rel_diff" in res.newton:
        lines.append(f"  Newton      |U_ida - U_newton|/U = {res.newton['U_rel_diff']:.2e} ({res.newton['message']})")
    st = res.stability or {}
    if st.get("message"):
        lines.append(f"  stability   {st['message']}" + (_levels_checked(res) if st.get("stable") else ""))
    if th.get("nutation_rate") is not None:
        lines.append(f"  wobble pair theory: rigid +-i {th['nutation_rate']:.6g} rad/s, real part (stiff limit) "
                     f"{_fmt(th.get('wobble_re_first_order'))} 1/s")
    lines.extend(attractor_lines(res))
    return "\n".join(lines)


def attractor_lines(res: Result) -> list:
    """The attractor's lines of the text summary (none when it was not computed)."""
    a = res.attractor
    if not a:
        return []
    ee = a.get("error_estimate") or {}

    def pm(k, unit, fmt=".6g"):
        v, e = a.get(k), ee.get(k)
        if v is None:
            return "n/a"
        return f"{v:{fmt}}" + (f" +- {e:.2g}" if e is not None else "") + f" {unit}"

    m = a.get("mode") or {}
    out = [f"  attractor   {a['attractor']}: {a.get('message', '')}"]
    th = res.theory or {}
    if a["attractor"] == STEADY and a.get("U_mean") is not None:
        out += [f"              U {pm('U_mean', 'm/s')} (unstable steady U {res.U:.6g}), delta U "
                f"{pm('delta_U_mean', 'm/s', '.5g')} (first order {_fmt(th.get('delta_U_first_order'))}), omega "
                f"{pm('omega_mean', '1/s')}" + ("" if a.get("complete") else " (not every level converged)"),
                f"              free end {pm('amplitude', 'm', '.5g')} from its unstable steady position"
                + (f"; tilt {pm('tilt_mean_deg', 'deg', '.5g')}" if res.motion == "free" else "")]
        return out
    if a["attractor"] != PERIODIC:
        return out
    T_lin = m.get("period_linear")
    out += [
        f"              period {pm('period', 's')}" + (f" (2 pi/Im lambda = {T_lin:.6g} s)" if T_lin else "")
        + f", {a.get('cycles')} cycles at the base level" + ("" if a.get("complete") else " (not every level or "
                                                                   "the tolerance check converged)"),
        f"              U_mean {pm('U_mean', 'm/s')} (unstable steady U {res.U:.6g}), delta U_mean "
        f"{pm('delta_U_mean', 'm/s', '.5g')} (first order {_fmt(th.get('delta_U_first_order'))})",
        f"              omega_mean {pm('omega_mean', '1/s')}, U from {_fmt(a.get('U_min'))} to {_fmt(a.get('U_max'))} m/s",
        f"              amplitude {pm('amplitude', 'm', '.5g')} (free end), {pm('amplitude_s', 'm', '.5g')} (max over s); "
        f"pattern turns at {_fmt(a.get('lab_rate'))} rad/s in the lab",
    ]
    if res.motion == "free":
        out.append(f"              mean tilt {pm('tilt_mean_deg', 'deg', '.5g')}")
    if m.get("growth_measured") is not None:
        out.append(f"              growth from the perturbation {m['growth_measured']:.5g} 1/s over "
                   f"{m.get('growth_cycles')} cycles (Re lambda {m['growth_rate']:.5g} 1/s)")
    return out


def _theory_of(swimmer: Swimmer) -> dict:
    """:func:`rodsim.theory.summary`, its failure recorded as ``{"error": ...}`` (:func:`rodsim.theory.recorded`)."""
    from . import theory as _theory

    return _theory.recorded(swimmer)


def not_computed(swimmer: Swimmer, numerics: Numerics, message: str, *, theory: bool = True,
                 wall_time_s: float = 0.0) -> Result:
    """The :class:`Result` of a case that computed nothing (its wall-time budget ran out): ``not_steady``,
    path ``none``, no kinematics (NaN; null in the JSON), no levels; the theory attached when ``theory``."""
    return Result(swimmer=swimmer, numerics=numerics, status=NOT_STEADY, message=message, path=PATH_NONE,
                  wall_time_s=wall_time_s, motion=swimmer.motion, theory=_theory_of(swimmer) if theory else None)


def assemble(swimmer: Swimmer, numerics: Numerics, levels, extrapolated, relaxation=None, *, transient=(),
             theory: bool = True, t_start: float | None = None, attractor=None,
             theory_summary: dict | None = None) -> Result:
    """The :class:`Result` of a case: its ``levels`` (base first), their ``extrapolated`` values
    (:class:`rodsim.solve.Extrapolated`; its ``records`` are ``Result.levels``), the base level's IDA run
    (``relaxation``: its counters and history), the ``transient`` shapes ``[(t_s, x (N, 3))]``, and
    :func:`rodsim.theory.summary` when ``theory`` (its failure recorded as ``{"error": ...}``; ``theory_summary``:
    that record when the caller made it, :func:`rodsim.theory.recorded`).
    ``wall_time_s`` runs from ``t_start`` (default: the levels' own times).

    ``attractor`` (:class:`rodsim.dynamics.Attractor`, past the loss of stability): a periodic one makes
    the status :data:`~rodsim.status.PERIODIC` and the top-level ``U_mean`` its time average; any other
    kind is added to the message.
    """
    base, ex = levels[0], extrapolated
    status, msg, fields, error_estimate = ex.status, ex.message, dict(ex.fields), ex.error_estimate
    att_rec = att_frames = None
    if attractor is not None:
        att_rec, att_frames = attractor.to_dict(), attractor.frames
        if attractor.kind == PERIODIC:
            status = PERIODIC
            msg = _message("attractor_periodic", attractor=attractor.message, steady=msg)
            fields["U_mean"] = attractor.values.get("U_mean", math.nan)
            error_estimate = dict(error_estimate or {})
            error_estimate["U_mean"] = attractor.error_estimate.get("U_mean") if attractor.error_estimate else None
        else:
            msg = _message("attractor_other", steady=msg, kind=attractor.kind, attractor=attractor.message)
    counters = {}
    if relaxation is not None:
        rel, sc = relaxation, base.dae.scales
        counters = dict(t_final=rel.t * sc.time, steps=rel.steps, nfev=rel.counters.nfev, njev=rel.counters.njev,
                        nlu=rel.counters.nlu, shape_rate=rel.rate, rtol_used=rel.rtol,
                        history={"t": np.array(rel.times) * sc.time, "rate": np.array(rel.rates)})
    th = (theory_summary if theory_summary is not None else _theory_of(swimmer)) if theory else None
    wall = time.perf_counter() - t_start if t_start is not None else sum(lv.wall_time_s for lv in levels)
    return Result(
        swimmer=swimmer, numerics=numerics, status=status, message=msg,
        U0=ex.kin["U0"], omega0=ex.kin["omega0"], **fields, **counters,
        newton_iterations=sum(lv.newton_iterations for lv in levels),
        path=base.path, fallback=base.fallback, newton=base.newton, stability=base.stability,
        transient=transient, theory=th, wall_time_s=wall, motion=swimmer.motion,
        levels=ex.records, error_estimate=error_estimate,
        observed_order=ex.observed_order, resistance=ex.resistance, resistance_error_estimate=ex.resistance_error,
        error_budget=ex.error_budget, stretching=ex.stretching,
        attractor=att_rec, attractor_frames=att_frames,
    )
