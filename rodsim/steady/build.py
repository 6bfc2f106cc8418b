"""The build stage of a level (:mod:`rodsim.steady.level`): the DAE at one resolution and what is known of
it before any solve (the rigid helix's kinematics and state, the relaxation time), as data for the stages
after it."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from .. import deadline as _deadline
from ..status import STEADY
from ..swimmer import SwimmerDAE
from .relax import relaxation_time

__all__ = ["Built", "build", "rigid_state"]


@dataclass(frozen=True)
class Built:
    """The build stage's outcome: the DAE, the rigid helix's kinematics (SI), when building began, the
    rigid helix's state ``y_rigid`` (:meth:`~rodsim.swimmer.SwimmerDAE.initial_state` at full drive: the
    round-off check and a Newton start from the rigid helix read it here) and the filament's relaxation
    time ``t_relax`` (:func:`rodsim.steady.relax.relaxation_time`, non-dimensional: the time stepping's clock)."""

    dae: SwimmerDAE
    U0: float
    omega0: float
    t0: float
    status: str = STEADY
    message: str = ""
    y_rigid: np.ndarray | None = None
    t_relax: float = math.nan

    @property
    def success(self) -> bool:
        return True


def build(swimmer, numerics, nodes: int | None = None) -> Built:
    """The :class:`~rodsim.swimmer.SwimmerDAE` of ``swimmer`` (``nodes``: the resolution, else ``numerics``')."""
    t0 = time.perf_counter()
    dae = SwimmerDAE(swimmer, numerics if nodes is None else dataclasses.replace(numerics, nodes=nodes))
    _deadline.check("while setting up the run")
    y_rigid = dae.initial_state(1.0)
    U0, w0 = dae.rigid_kinematics()
    return Built(dae, U0 * dae.scales.speed, w0 * dae.scales.rate, t0, y_rigid=y_rigid, t_relax=relaxation_time(dae))


def rigid_state(built: Built) -> np.ndarray:
    """The rigid helix's state of a build (a copy: a start may be changed in place)."""
    return built.dae.initial_state(1.0) if built.y_rigid is None else built.y_rigid.copy()
