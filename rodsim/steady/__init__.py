"""The steady-state engine every driver uses.

One level is a pipeline (:mod:`.level`): build -> relax -> polish -> stability -> fields, each
stage a function returning a typed outcome (``status`` from :mod:`rodsim.status`, ``message`` from
its ``MESSAGES``, ``success``). The pieces:

* :mod:`.level` - the pipeline of one level (:func:`~.level.polish`, :func:`~.level.level`) and
  :class:`~.level.Level`, its stages :mod:`.build` (:func:`~.build.build`), :mod:`.start`
  (:func:`~.start.relax_from_rigid`, :func:`~.start.start_at`), :mod:`.stretching`;
* :mod:`.ida` - IDA with guarded callbacks and the one step loop (:func:`relax`);
* :mod:`.newton` - Newton on the steady equations (:func:`newton_steady`; Newton-Krylov for a model
  whose exact Jacobian is an operator);
* :mod:`.krylov` - the Krylov linear algebra of such a model (IDA's GMRES, the lagged mobility);
* :mod:`.stability` - the rightmost eigenvalue, the one stability rule (:func:`assess`) and the
  stability stage (:func:`~.stability.verdict`);
* :mod:`.fields` - the fields stage: a steady state's SI fields;
* :mod:`.fallback`, :mod:`.drive` - Newton with continuation in the drive, the drive in physical units;
* :mod:`.extrapolate` - Richardson extrapolation over the levels;
* :mod:`.relax` - the slowest relaxation time (:func:`relaxation_time`), the linear response at the rigid
  helix and the deformation's round-off (:func:`~.relax.shape_roundoff`).

:func:`rodsim.solve.run` (one case from the rigid helix), :func:`rodsim.continuation.sweep_torque`
(steady states along the drive) and a time-dependent driver are built from these. The linear algebra
follows the model's declared ``jacobian`` (:mod:`rodsim.hydro.base`); nothing here asks which
model it is.
"""

from __future__ import annotations

from .ida import Counters, Relaxation, effective_tolerances, make_ida, relax, shape_rate
from .newton import NewtonResult, newton_steady
from .relax import T_RELAX_FACTOR, relaxation_time
from .stability import Stability, assess, growth_rate, is_stable

__all__ = [
    "Counters", "Relaxation", "effective_tolerances", "make_ida", "relax", "shape_rate",
    "NewtonResult", "newton_steady", "T_RELAX_FACTOR", "relaxation_time",
    "Stability", "assess", "growth_rate", "is_stable",
]
