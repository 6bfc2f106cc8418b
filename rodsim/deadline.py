"""The wall-time budget of a run, enforced inside its longest operations.

:func:`within` makes a deadline active for the code it runs (a context
variable: per thread, nested deadlines keep the earlier one). Long loops call
:func:`check` (the slender-body mobility's assembly, chunk by chunk; GMRES
products), which raises :class:`WallTimeExceeded` once the deadline has passed.
One dense LAPACK call cannot be interrupted: :func:`timed` runs it only when its
estimated duration fits in the time left, and otherwise raises before it
starts. The estimate is this machine's: before the first call of a kind is
timed, a 400 x 400 LU (a few milliseconds, once per process) gives the rate,
taken :data:`OPTIMISM` times faster (large blocked factorisations run faster
than small ones: 11.6 Gflop/s at n = 500 against 13.5 at 3000 here), so that
nothing is refused that could fit; after each call the measured rate of that
kind replaces it. Hence a run ends within its budget plus one bounded
operation: the chunk of assembly or the dense call running when the budget ran out.

:class:`WallTimeExceeded` derives from ``BaseException``, like
``KeyboardInterrupt``: it is an interruption, not an error, and must pass the
engine's ``except Exception`` guards (IDA's callbacks, the fallback, the
stability check) up to the driver that set the budget: :func:`rodsim.solve.bounded`
turns it into the case's result (status ``not_steady``, the message
:data:`rodsim.status.MESSAGES` ``["wall_time_out"]`` saying where the budget ran
out); a torque sweep ends ``incomplete`` with its earlier points. :func:`within`
returns a :class:`Budget`; :meth:`Budget.owns` tells a driver whether an
exception is its own budget's or an enclosing one's (which it must let pass).
This module imports nothing from rodsim, so that any module may use it.

Without an active deadline :func:`check` and :func:`timed` cost a context-variable
lookup and do nothing else.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import time

__all__ = ["WallTimeExceeded", "Budget", "within", "check", "remaining", "timed", "dense_flops", "FAST_FLOPS",
           "OPTIMISM"]

_DEADLINE: contextvars.ContextVar[tuple | None] = contextvars.ContextVar("rodsim_deadline", default=None)

#: the rate [flop/s] assumed when the machine's cannot be measured (this 2-core machine: 12-14 Gflop/s for
#: LU, 19-31 for GEMM, one thread, load 3.7-4.5): a fast machine, so that nothing is refused that could fit
FAST_FLOPS = 50e9
#: the first estimate of a kind takes the measured small-LU rate this many times faster
OPTIMISM = 2.0
#: calls smaller than this many flops are not timed (their rate is overhead, not arithmetic)
_TIMED_MIN_FLOPS = 5e7
_rate: dict = {}  # kind -> measured flop/s (the last call of at least _TIMED_MIN_FLOPS)
_base: list = []  # the machine's small-LU rate, measured once


def _base_rate() -> float:
    """``OPTIMISM`` x the flop rate of a 400 x 400 LU on this machine (best of 3), measured once per process."""
    if not _base:
        try:
            import numpy as np
            import scipy.linalg as sla

            A = np.random.default_rng(0).standard_normal((400, 400))
            best = math.inf
            for _ in range(3):
                t0 = time.perf_counter()
                sla.lu_factor(A, check_finite=False)
                best = min(best, time.perf_counter() - t0)
            _base.append(OPTIMISM * (2.0 / 3.0 * 400**3) / best if best > 0 else FAST_FLOPS)
        except Exception:  # noqa: BLE001 - no LAPACK to measure: assume the fast machine
            _base.append(FAST_FLOPS)
    return _base[0]


class WallTimeExceeded(BaseException):
    """The active wall-time budget ran out (``budget_s``, ``what`` was running or about to start).

    ``deadline``: the ``time.perf_counter()`` value of the budget that ran out (:meth:`Budget.owns`).
    """

    def __init__(self, budget_s: float, what: str, detail: str = "", deadline: float = math.nan):
        self.budget_s, self.what, self.detail, self.deadline = float(budget_s), what, detail, float(deadline)
        super().__init__(self.message)

    @property
    def message(self) -> str:
        return (f"wall_time_max = {self.budget_s:g} s: the wall-time budget ran out {self.what}"
                + (f" ({self.detail})" if self.detail else ""))


class Budget:
    """The budget :func:`within` made active: ``deadline`` and ``budget_s`` in force in its block, and
    ``own``: whether they are the block's own (``False``: an enclosing budget ends earlier)."""

    __slots__ = ("deadline", "budget_s", "own")

    def __init__(self, deadline: float, budget_s: float, own: bool):
        self.deadline, self.budget_s, self.own = deadline, budget_s, own

    def owns(self, e: WallTimeExceeded) -> bool:
        """``e`` is this block's budget running out (not an enclosing or an inner one's): the block handles it."""
        return self.own and e.deadline == self.deadline


@contextlib.contextmanager
def within(deadline: float, budget_s: float):
    """Make ``deadline`` (a ``time.perf_counter()`` value; ``budget_s`` the budget it stands for) active in the block.

    An outer deadline that ends earlier stays in force. Yields the :class:`Budget` in force.
    """
    outer = _DEADLINE.get()
    cur = (float(deadline), float(budget_s))
    own = outer is None or outer[0] > cur[0]
    if not own:
        cur = outer
    token = _DEADLINE.set(cur)
    try:
        yield Budget(cur[0], cur[1], own)
    finally:
        _DEADLINE.reset(token)


def remaining() -> float:
    """Seconds left of the active budget (``inf`` without one; negative once it has passed)."""
    d = _DEADLINE.get()
    return math.inf if d is None else d[0] - time.perf_counter()


def check(what: str = "during the computation") -> None:
    """Raise :class:`WallTimeExceeded` when the active deadline has passed."""
    d = _DEADLINE.get()
    if d is not None and time.perf_counter() > d[0]:
        raise WallTimeExceeded(d[1], what, deadline=d[0])


def dense_flops(kind: str, n: int, nrhs: int = 0) -> float:
    """Floating-point operations of one dense call on an ``n x n`` matrix (``nrhs`` right-hand sides).

    ``lu``: ``2/3 n^3``; ``solve``: LU plus ``2 n^2 nrhs``; ``inv``: ``2 n^3``; ``gemm``: an
    ``n x n`` times ``n x nrhs`` product, ``2 n^2 nrhs``; ``qz``
    (generalised eigenvalues, :func:`scipy.linalg.eigvals` of a pencil): ``60 n^3``, the
    measured cost of QZ in units of the LU's flop rate on this machine (5.5-10 ns n^3
    at 12-14 Gflop/s, n = 300-1500); a complex matrix (``*_complex``) costs 4x.
    """
    base = kind.removesuffix("_complex")
    n = float(n)
    f = {"lu": 2.0 / 3.0 * n**3, "solve": 2.0 / 3.0 * n**3 + 2.0 * n * n * nrhs, "inv": 2.0 * n**3,
         "qz": 60.0 * n**3, "gemm": 2.0 * n * n * nrhs}[base]
    return 4.0 * f if kind.endswith("_complex") else f


def _estimate_s(kind: str, flops: float) -> float:
    rate = _rate.get(kind.removesuffix("_complex"))
    return flops / (rate if rate is not None else _base_rate())


def timed(kind: str, n: int, fn, *args, what: str = "", nrhs: int = 0, **kwargs):
    """``fn(*args, **kwargs)``, one dense call of :func:`dense_flops` ``(kind, n, nrhs)``, when it fits the budget.

    Raises :class:`WallTimeExceeded` before the call when its estimated duration exceeds the time
    left of the active budget; without one, just calls ``fn``. The call's measured rate becomes the
    estimate of the next call of that kind.
    """
    d = _DEADLINE.get()
    flops = dense_flops(kind, n, nrhs)
    if d is not None:
        left = d[0] - time.perf_counter()
        est = _estimate_s(kind, flops)
        if est > left:
            label = what or f"a dense {kind} of {int(n)} unknowns"
            raise WallTimeExceeded(d[1], f"before {label}", f"it needs about {est:.3g} s, {max(left, 0.0):.3g} s "
                                                            "were left; not started", deadline=d[0])
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    dt = time.perf_counter() - t0
    if flops >= _TIMED_MIN_FLOPS and dt > 0.0:
        _rate[kind.removesuffix("_complex")] = (flops / (4.0 if kind.endswith("_complex") else 1.0)) / dt
    return out


