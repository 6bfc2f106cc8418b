"""Drawing the report's figures (:class:`.section.Figure` specs) into PNGs, in parallel processes.

Nearly all of a report's time is matplotlib drawing its figures, each independent of the others
and single-threaded. :class:`Drawing` draws them in helper processes (as many as CPUs), which
this process waits for; the helpers return PNG bytes and only this process writes files, atomically and in the order of the
specs (inside :func:`rodsim.atomic.batch` all appear together or none do). A figure's PNG is the
same bytes whichever process draws it (``tests/test_report_render.py``). A helper is a fork of
this process when it runs no other thread (matplotlib already imported: it starts drawing at
once), else a forkserver or spawned process, which first imports matplotlib.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import pickle
from pathlib import Path

from ...atomic import atomic_write_bytes, png_bytes

__all__ = ["DPI", "MIN_FIGURES", "Drawing", "draw_png", "usable_cpus"]

#: resolution of every report PNG [dots per inch]
DPI = 110
#: fewer figures than this are drawn here when a helper cannot be forked: a helper's start
#: (importing matplotlib) costs about as much CPU as drawing one to three report figures
MIN_FIGURES = 4


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _draw_fn(spec):
    if callable(spec.draw):
        return spec.draw
    from . import plots

    return getattr(plots, spec.draw)


def draw_png(spec) -> bytes:
    """The PNG bytes of ``spec`` (``spec.draw`` a function name in :mod:`.plots` or a callable), its
    unlabelled minor ticks drawn as one artist per axis (:func:`.minor_ticks.lighten`)."""
    from .minor_ticks import lighten

    return png_bytes(lighten(_draw_fn(spec)(**spec.data)), DPI)


def _warm(helper: bool = True) -> None:
    """Import what drawing needs (a helper: before its first figure arrives; Ctrl-C is the main process's)."""
    if helper:
        import signal

        signal.signal(signal.SIGINT, signal.SIG_IGN)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401

    from . import plots  # noqa: F401


def _sendable(spec) -> bool:
    """Whether ``spec`` can be sent to a helper (pickled: a lambda or a local function cannot)."""
    try:
        pickle.dumps(spec)
    except Exception:  # noqa: BLE001 - whatever pickle refuses is drawn here
        return False
    return True


class Drawing:
    """Draw figure specs into an output folder with up to ``workers`` helper processes.

    A context manager (its end stops the helpers); :meth:`draw` starts them when there is more than
    one figure. ``workers`` None: :func:`usable_cpus`; 1: everything in this process.
    """

    def __init__(self, workers: int | None = None):
        self.workers = max(1, usable_cpus() if workers is None else int(workers))
        self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def start(self, figures: int) -> None:
        """Start the helpers (``min(workers, figures)`` processes) for ``figures`` figures, if worth it."""
        if self._pool is not None or self.workers < 2 or figures < 2:
            return
        import threading

        methods = mp.get_all_start_methods()
        fork = "fork" in methods and threading.active_count() == 1
        if not fork and figures < MIN_FIGURES:
            return
        if fork:
            # a copy of this process, matplotlib already imported: the helper starts drawing at once
            _warm(helper=False)
            ctx = mp.get_context("fork")
        else:  # never fork beside other threads (a Dask client's): a lock they hold would stay held
            ctx = mp.get_context("forkserver" if "forkserver" in methods else "spawn")
        try:
            self._pool = cf.ProcessPoolExecutor(min(self.workers, figures), mp_context=ctx, initializer=_warm)
        except OSError:  # no processes or semaphores here (/dev/shm): draw everything in this process
            self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def draw(self, specs, out) -> list[Path]:
        """Draw ``specs`` and write ``out / spec.file`` for each, in order; returns the paths.

        An exception of a drawing function propagates (as when drawn here); a helper that dies
        leaves its figures to this process.
        """
        specs = list(specs)
        self.start(len(specs))
        pngs = self._draw_all(specs) if self._pool is not None else [draw_png(s) for s in specs]
        return [atomic_write_bytes(Path(out) / s.file, b) for s, b in zip(specs, pngs)]

    def _draw_all(self, specs) -> list[bytes]:
        from concurrent.futures.process import BrokenProcessPool

        # the pool hands the next figure, in the report's order, to whichever helper is free (a figure's
        # cost is not known before it is drawn: its data's size says little of it); an unpicklable spec
        # is drawn here meanwhile
        pngs: list = [None] * len(specs)
        futs = {}
        for i in [i for i, s in enumerate(specs) if _sendable(s)]:
            try:
                futs[i] = self._pool.submit(draw_png, specs[i])
            except (BrokenProcessPool, RuntimeError):
                break
        for i in [i for i in range(len(specs)) if i not in futs]:
            pngs[i] = draw_png(specs[i])
        for i, f in futs.items():
            try:
                pngs[i] = f.result()
            except BrokenProcessPool:  # a helper died (killed, out of memory): draw it here
                pngs[i] = draw_png(specs[i])
        return pngs
