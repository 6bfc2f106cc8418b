"""Resource preflight: a run's memory and time, estimated before it starts, against what it may use.

:func:`estimate` gives the peak memory a run adds to its process and its wall
time, from the hydrodynamic model, the motion and the node count of every
level (:meth:`rodsim.params.Numerics.level_nodes`):

* resistive-force theory (``rft``): banded linear algebra, memory and time
  O(N) per level;
* slender-body theory (``sbt``, ``sbt-rss``; any model with a dense mobility,
  :class:`rodsim.hydro.mobility.MobilityModel`): a dense mobility of ``n_M``
  unknowns, as the model says (:meth:`rodsim.hydro.base.HydroModel.mobility_size`:
  ``3n + 6``, ``n`` its nodes: the rod's ``N - 2`` for ``sbt-rss``, the graded
  hydrodynamic mesh for ``sbt``, about ``1.18 N``); its LU, the Jacobian
  operator's dense block, the stability check's dense pencil and shift-inverted
  LUs: memory O(n_M^2), time O(n^3) per level. A model with ``mobility_size`` 0
  (RFT) is local.

The constants are measured on this project's 2-core machine
(``python scripts/preflight_calibration.py`` reprints them; docs/reliability.md):

==================  ===========================================================
``SBT_BYTES``       peak memory per ``n_M^2`` (bytes): ``sbt`` 229 at 386 nodes,
                    215 at 770; ``sbt-rss`` 278, 271 (set: 280, both covered)
``SBT_S_N3``        seconds per ``n^3``, one level: ``sbt`` 1.11x ``sbt-rss`` at
                    770 nodes in one load (3.73e-7 against 3.35e-7 at load 10),
                    ``sbt-rss`` 7.8e-8 at load 4-6 (set: 9e-8)
``RFT_BYTES_N``     bytes per node: 36e3 at 3200, 37e3 at 12800 (set: 40e3)
``RFT_S_N``         seconds per node and level (set: 7e-4, the idle machine's
                    0.66 s at 800 nodes; free motion 1.3x)
==================  ===========================================================

:func:`check` refuses (:class:`ResourceRefused`, a :class:`rodsim.params.ConfigError`
naming the key and the estimate, in one line) a run whose memory estimate exceeds
what this process may still use (:func:`available_memory`: ``MemAvailable``, the
cgroup's limit, ``RLIMIT_AS`` and ``RLIMIT_DATA``), or whose time is far beyond its
``wall_time_max``: more than :data:`TIME_REFUSAL_FACTOR` times the budget even on a
machine :data:`FAST_MACHINE` times faster than the one measured, and at least
:data:`TIME_REFUSAL_MIN_S`. A slower machine only makes a refused run more
hopeless; a run that is not refused but does not fit ends ``not_steady`` at its
budget (:mod:`rodsim.deadline`).
"""

from __future__ import annotations

import math
import resource
from dataclasses import dataclass

from .params import ConfigError, Numerics, Swimmer

__all__ = ["Estimate", "ResourceRefused", "estimate", "check", "available_memory", "SBT_BYTES", "SBT_S_N3",
           "RFT_S_N", "FAST_MACHINE", "TIME_REFUSAL_FACTOR", "TIME_REFUSAL_MIN_S"]

#: peak memory of a slender-body level per n_M^2 (bytes), n_M the model's ``mobility_size``: measured (abf, one
#: level with its stability check) ``sbt`` 229 (386 nodes, n_M = 1374, 432 MB over the loaded interpreter) and
#: 215 (770, n_M = 2730, 1.60 GB); ``sbt-rss`` 278 (386, n_M = 1158, 373 MB) and 271 (770, n_M = 2310, 1.44 GB);
#: the stability check's dense arrays grow with the rod's 4N unknowns, not n_M: more per n_M^2 for sbt-rss
SBT_BYTES = 280.0
#: wall time of one slender-body level per n^3 [s], n = n_M / 3 the mobility's nodes: sbt-rss 7.8e-8 at 770 nodes
#: (35.6 s at load 4-6, one level with its stability check; the n^3 part dominates from about 400 nodes); sbt per n^3
#: 1.11x sbt-rss measured in one load at 770 nodes (3.73e-7 against 3.35e-7 at load 10; 0.63x at 386)
SBT_S_N3 = 9e-8
#: and its part that does not grow like N^3 [s per level]
SBT_S_0 = 1.5
#: wall time of one RFT level per node [s], and per level: 0.13 s at 50 nodes and 0.66 s at 800 on the idle
#: machine (README, Performance); 9.5 s at 3200 and 83 s at 12800 under a load of 6 (3e-3 and 6.5e-3 s/node)
RFT_S_N = 7e-4
RFT_S_0 = 0.15
#: free motion (all six balances) costs this much more than axial (docs: 1.00-1.27x measured)
FREE_FACTOR = 1.3
#: peak memory per node of an RFT level [bytes] (banded factors, sparse Jacobian, state history): measured
#: 36 kB at 3200 nodes (115 MB over the interpreter) and 37 kB at 12800 (472 MB), one level each
RFT_BYTES_N = 40e3
#: refusals assume a machine this many times faster than the one the constants were measured on
FAST_MACHINE = 4.0
#: a run is refused for time only when it needs more than this many times its wall_time_max ...
TIME_REFUSAL_FACTOR = 10.0
#: ... and at least this long [s] even on the fast machine (a run of a second is cheaper to try than to refuse)
TIME_REFUSAL_MIN_S = 10.0


class ResourceRefused(ConfigError):
    """A run that cannot fit: memory beyond what is available, or time far beyond its budget."""


@dataclass(frozen=True)
class Estimate:
    """A run's estimated peak memory [bytes] beyond its process's current use, and wall time [s] here."""

    memory_bytes: float
    seconds: float
    nodes: tuple
    model: str

    @property
    def seconds_fast(self) -> float:
        """The wall time on a machine :data:`FAST_MACHINE` times faster."""
        return self.seconds / FAST_MACHINE


def estimate(swimmer: Swimmer, numerics: Numerics, nodes=None, sizes=None) -> Estimate:
    """Memory and time of ``rodsim.run(swimmer, numerics)`` (module docstring); ``nodes``, ``sizes``: the levels'
    node counts and the model's mobility sizes when already known (:class:`rodsim.plan.Plan`)."""
    if nodes is None:
        from .hydro import model_class

        nodes = numerics.level_nodes(swimmer)
        sizes = [model_class(swimmer.hydrodynamics).mobility_size(swimmer, N) for N in nodes]  # the model says
    Ns, nM = tuple(nodes), list(sizes)
    if max(nM) > 0:  # a dense mobility
        per = [SBT_BYTES * n**2 for n in nM]
        # the finest level's arrays, plus what the coarser levels keep (their mobility caches)
        mem = max(per) + 0.25 * (sum(per) - max(per))
        sec = sum(SBT_S_0 + SBT_S_N3 * (n / 3.0) ** 3 for n in nM)
        model = "dense slender-body mobility, memory O(N^2), time O(N^3)"
    else:
        mem = RFT_BYTES_N * (max(Ns) + 0.5 * (sum(Ns) - max(Ns)))  # the coarser levels' DAEs are kept
        n_dense = 4 * max(Ns)
        from .steady.stability import DENSE_MAX

        if n_dense <= DENSE_MAX:  # the dense QZ fallback of the stability check: a few complex n x n arrays
            mem = max(mem, 6 * 16.0 * n_dense**2)
        sec = sum(RFT_S_0 + RFT_S_N * N for N in Ns) * (FREE_FACTOR if swimmer.motion == "free" else 1.0)
        model = "banded RFT, memory and time O(N)"
    return Estimate(float(mem), float(sec), Ns, model)


def _read_int(path: str) -> int | None:
    try:
        with open(path, "rb") as f:
            text = f.read(64).decode().strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None


def _proc_kb(path: str, key: str) -> int | None:
    """The ``key: N kB`` entry of a ``/proc`` table (``/proc/meminfo``, ``/proc/self/status``) in bytes."""
    try:
        with open(path, "rb") as f:
            for line in f.read(1 << 16).decode("ascii", "replace").splitlines():
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_free() -> int | None:
    """The memory this process's cgroup may still use (v2 or v1), None without a limit."""
    try:
        with open("/proc/self/cgroup", "rb") as f:
            lines = f.read(1 << 16).decode("ascii", "replace").splitlines()
    except OSError:
        lines = []
    for ln in lines:
        parts = ln.split(":", 2)
        if len(parts) == 3 and parts[0] == "0":  # v2
            base = "/sys/fs/cgroup" + parts[2].rstrip("/")
            lim, cur = _read_int(base + "/memory.max"), _read_int(base + "/memory.current")
            if lim is not None and cur is not None:
                return max(0, lim - cur)
    lim = _read_int("/sys/fs/cgroup/memory.max")
    cur = _read_int("/sys/fs/cgroup/memory.current")
    if lim is not None and cur is not None:
        return max(0, lim - cur)
    lim = _read_int("/sys/fs/cgroup/memory/memory.limit_in_bytes")
    cur = _read_int("/sys/fs/cgroup/memory/memory.usage_in_bytes")
    if lim is not None and cur is not None and lim < 1 << 60:
        return max(0, lim - cur)
    return None


def available_memory() -> tuple[float, str]:
    """``(bytes, source)``: the least of the memory this process may still allocate, by every limit known.

    ``MemAvailable`` (``/proc/meminfo``), the cgroup's ``memory.max - memory.current``, and the
    soft ``RLIMIT_AS`` / ``RLIMIT_DATA`` less the process's current address space / data size.
    ``(inf, "unknown")`` when none can be read.
    """
    cands = []
    v = _proc_kb("/proc/meminfo", "MemAvailable")
    if v is not None:
        cands.append((v, "MemAvailable"))
    v = _cgroup_free()
    if v is not None:
        cands.append((v, "the cgroup's memory limit"))
    for lim, key, name in ((resource.RLIMIT_AS, "VmSize", "RLIMIT_AS"), (resource.RLIMIT_DATA, "VmData",
                                                                         "RLIMIT_DATA")):
        soft = resource.getrlimit(lim)[0]
        if soft != resource.RLIM_INFINITY:
            used = _proc_kb("/proc/self/status", key) or 0
            cands.append((max(0, soft - used), f"the {name} limit"))
    if not cands:
        return math.inf, "unknown"
    return min(cands, key=lambda c: c[0])


def _size(b: float) -> str:
    for unit, k in (("GB", 1e9), ("MB", 1e6)):
        if b >= k:
            return f"{b / k:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def _nodes_key(numerics: Numerics):
    return ("numerics.nodes", numerics.nodes) if numerics.nodes is not None else (
        "numerics.intervals_per_turn", numerics.intervals_per_turn)


def check(swimmer: Swimmer, numerics: Numerics, *, available: tuple | None = None, nodes=None,
          sizes=None) -> Estimate:
    """The :func:`estimate` of a run that fits; :class:`ResourceRefused` (one line) for one that cannot.

    ``available``: ``(bytes, source)`` instead of :func:`available_memory` (a campaign checks
    many cases against one reading); ``nodes``, ``sizes``: as :func:`estimate`'s.
    """
    est = estimate(swimmer, numerics, nodes, sizes)
    levels = "-".join(str(n) for n in (est.nodes if len(est.nodes) < 2 else (est.nodes[0], est.nodes[-1])))
    avail, source = available if available is not None else available_memory()
    if est.memory_bytes > avail:
        key, value = _nodes_key(numerics)
        raise ResourceRefused(key, value, (
            f"the run needs about {_size(est.memory_bytes)} of memory ({swimmer.hydrodynamics}: {est.model}, "
            f"{levels} nodes over {len(est.nodes)} level(s)), more than the {_size(avail)} available ({source}); "
            "allowed: fewer nodes, or extrapolate = false"))
    fast, budget = est.seconds_fast, numerics.wall_time_max
    if fast > TIME_REFUSAL_FACTOR * budget and fast > TIME_REFUSAL_MIN_S:
        raise ResourceRefused("numerics.wall_time_max", budget, (
            f"the run needs about {est.seconds:.3g} s here ({swimmer.hydrodynamics}: {est.model}, {levels} nodes "
            f"over {len(est.nodes)} level(s)); even {FAST_MACHINE:g}x faster that is more than "
            f"{TIME_REFUSAL_FACTOR:g}x this budget; allowed: a budget of at least {fast / TIME_REFUSAL_FACTOR:.3g} s, "
            "or fewer nodes"))
    return est
