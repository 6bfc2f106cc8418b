"""The outcome of one run: status, kinematics, shape, solver counters, JSON.

All fields are SI. ``delta_* = value(steady) - value(rigid reference)``, the
rigid reference being the undeformed discrete helix moving rigidly (its
``U0``, ``omega0`` come from the same discretisation). End values are taken
at ``s = L`` in the frame that co-moves with the head.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .params import Numerics, Swimmer

__all__ = ["Result", "STATUSES"]

STATUSES = ("steady", "not_steady", "diverged", "solver_failed")


def _clean(v: Any) -> Any:
    """JSON-safe value: numpy scalars to Python, non-finite floats to None."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


@dataclass
class Result:
    """Steady state (or last state) of one swimmer.

    Attributes
    ----------
    status : {"steady", "not_steady", "diverged", "solver_failed"}
    message : str
        What happened, in words (for a failure, the solver's own message).
    U, omega : float
        Steady swimming speed and rotation rate of the filament (lab frame).
    omega_head : float
        Rotation rate of the head (equal to ``omega`` except in motor mode).
    U0, omega0 : float
        Rigid-helix kinematics of the same discretisation.
    s : (N,) array
        Arclength of the nodes.
    x_ref, x : (N, 3) arrays
        Reference and final node positions (co-moving frame, head at s = 0).
    theta : (N-1,) array
        Twist angle of each edge relative to its reference frame (rad).
    internal_force, internal_moment : (N, 3) arrays
        Internal force ``F(s)`` and bending moment ``M(s)`` exerted by the part
        ``s' > s`` on the part ``s' < s``, at the nodes (eqs. Fintegral, Mintegral
        evaluated with the discrete drag).
    torque_applied : float
        The z torque on the swimmer (magnetic/motor: the given M; rotation
        mode: the torque needed to keep the prescribed rate).
    transient : list of (t, x) pairs
        Sampled shapes from the rigid helix on (only when requested).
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
    theta: np.ndarray | None = None
    internal_force: np.ndarray | None = None
    internal_moment: np.ndarray | None = None
    torque_applied: float = math.nan
    t_final: float = math.nan
    steps: int = 0
    nfev: int = 0
    njev: int = 0
    wall_time_s: float = 0.0
    shape_rate: float = math.nan
    rtol_used: float = math.nan
    newton: dict = field(default_factory=dict)
    stability: dict = field(default_factory=dict)
    history: dict = field(default_factory=dict)
    transient: list = field(default_factory=list)
    theory: dict | None = None

    @property
    def success(self) -> bool:
        return self.status == "steady"

    @property
    def nodes(self) -> int:
        return 0 if self.s is None else int(len(self.s))

    @property
    def delta_r(self) -> np.ndarray | None:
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
            "t_final": self.t_final,
            "shape_rate": self.shape_rate,
            "rtol_used": self.rtol_used,
            "torque_applied": self.torque_applied,
            "U_hat": self.swimmer.U_hat,
            "newton": self.newton,
            "stability": self.stability,
            "swimmer": self.swimmer.to_dict(),
            "numerics": self.numerics.to_dict(),
        }
        if self.theory is not None:
            d["theory"] = self.theory
        return _clean(d)

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)
