"""The progress line of a campaign run: cases done, failed, expected time left.

The time left is the work still to do times the workers' own seconds per unit of work so far,
over the worker slots (:meth:`Progress.add_work`): a case's work is the run time the cost model
gives it (:func:`rodsim.preflight.estimate`; a theory-only case none), its seconds the worker's wall
time in its record. The campaign runs its
heaviest cases first, so the older estimate (elapsed time per finished simulation times those left)
read ~27 min for a 58 s main job in its first minutes. Without measured work (cases taken from
another run) the count-based estimate stays.

On a terminal with tqdm installed (the ``progress`` extra) the line is a tqdm bar; otherwise the
line is redrawn with ``\r`` on a terminal, and written once per update elsewhere (a log file).
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress", "fmt_time"]


def fmt_time(s: float) -> str:
    if s != s or s == float("inf"):
        return "?"
    s = int(round(s))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


class Progress:
    """One progress line on stderr (redrawn with \\r on a terminal, one line per update otherwise).

    Parameters
    ----------
    name : str
        The campaign (the line's prefix).
    total, stored : int
        Cases in the campaign, and found in the store before the run.
    sims_todo : int
        Simulations this run has to do (the time left is extrapolated from
        them; theory-only cases take milliseconds).
    """

    def __init__(self, name: str, total: int, stored: int, stream=None, enabled: bool = True, sims_todo: int = 0,
                 work_todo: float = 0.0, slots: int = 1):
        self.name, self.total, self.stored = name, total, stored
        self.work_todo = float(work_todo)  # work (estimated seconds) of the simulations this run has to do
        self.work_done = 0.0
        self.work_s = 0.0  # the workers' own seconds for work_done
        self.slots = max(1, int(slots))  # worker slots (set by the runner once the executor is up)
        self.sims_todo = sims_todo  # simulations still to run (theory-only cases take ~ms)
        self.sims_done = 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self.done = stored
        self.failed = 0
        self.computed = 0
        self.lost = 0  # cases the executor lost (not stored)
        self.shared = 0  # cases stored meanwhile by a concurrent run of the same campaign
        self._bar = None
        if enabled and self.tty:
            try:
                from tqdm import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self._bar = tqdm(total=total, initial=stored, desc=f"[{name}]", unit="case", file=self.stream,
                                 dynamic_ncols=True, bar_format="{desc} {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                                                                "cases{postfix}")

    def add_work(self, work: float, seconds: float | None) -> None:
        """A unit finished: its work (estimated seconds; 0 for theory-only) and the worker's own seconds for it."""
        if work > 0 and seconds is not None and seconds == seconds and seconds >= 0:
            self.work_done += float(work)
            self.work_s += float(seconds)

    def drop_work(self, work: float) -> None:
        """Work that will not be done in this run (lost, or stored by another run)."""
        self.work_todo = max(0.0, self.work_todo - float(work))

    def eta(self) -> float:
        """Seconds left (nan before anything is known)."""
        el = time.monotonic() - self.t0
        left = max(0, self.total - self.done - self.lost)
        if not left:
            return 0.0
        if self.work_done > 0 and self.work_s > 0:
            rest = max(0.0, self.work_todo - self.work_done)
            return self.work_s / self.work_done * rest / self.slots
        if self.sims_todo > 0:
            sl = max(0, self.sims_todo - self.sims_done)
            return el / self.sims_done * sl if self.sims_done else float("nan")
        return el / self.computed * left if self.computed else float("nan")

    def update(self, failed_delta: int = 0, computed: bool = True, final: bool = False, sim: bool = True,
               lost: bool = False, shared: bool = False):
        """Count one case (``computed`` here, ``lost``, or ``shared`` from another run) and redraw."""
        if lost:
            self.lost += 1
            self.sims_todo -= int(sim)
        elif shared:
            self.shared += 1
            self.done += 1
            self.sims_todo -= int(sim)
        elif computed:
            self.computed += 1
            self.done += 1
            self.sims_done += int(sim)
        self.failed += failed_delta
        if not self.enabled:
            return
        el = time.monotonic() - self.t0
        left = max(0, self.total - self.done - self.lost)
        eta = self.eta()
        extra = (f", {self.lost} lost" if self.lost else "") + (f", {self.shared} by another run" if self.shared else "")
        if self._bar is not None:
            self._bar.n = self.done
            self._bar.set_postfix_str(f"{self.failed} failed{extra}, ~{fmt_time(max(0.0, eta)) if left else '0s'} "
                                      f"left, {fmt_time(el)} elapsed", refresh=True)
            if final or left == 0:
                self._bar.close()
                self._bar = None
            return
        line = (f"[{self.name}] {self.done}/{self.total} cases done ({self.stored} stored), "
                f"{self.failed} failed{extra}, ~{fmt_time(max(0.0, eta)) if left else '0s'} left, {fmt_time(el)} elapsed")
        if self.tty:
            self.stream.write("\r" + line + ("\n" if final or left == 0 else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
