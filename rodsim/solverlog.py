"""What the SUNDIALS C library prints during a computation, counted instead of flooding the terminal.

IDA writes its warnings (``[WARNING][rank 0][.../ida_ls.c:1687][idaLsPerf] Warning: at t = ..., poor
iterative algorithm performance ...``) through SUNDIALS' logger with the C library's stdio, by the hundred in a
long attractor search: measured with scikit-sundae 1.2.0 (SUNDIALS 7.9), on **stdout** (fd 1, block-buffered
when it is not a terminal), not stderr; scikit-sundae prints IDA's errors (``[IDAHandleFailure, Error: -4] At t
= ...``) with Python's ``print``. Neither goes through Python's :mod:`warnings`, and scikit-sundae exposes no
logger level. :func:`captured` points fd 1, fd 2 and ``sys.stdout`` at a temporary file around a computation
(flushing the C library's buffers before, at each :meth:`Capture.mark` and after), counts those lines by kind
(the SUNDIALS function that printed them) and writes every other line to the real stderr when the block ends.
A regular file, not a pipe: the C library writes while holding the GIL, so a pipe drained by a Python thread
could fill and deadlock. A crash inside the C library still reaches the real stderr: :mod:`faulthandler`
writes there while the capture lasts.
"""

from __future__ import annotations

import contextlib
import faulthandler
import io
import os
import re
import sys
import tempfile
import threading
from collections import Counter

__all__ = ["captured", "Capture", "count_lines", "summary"]

# the SUNDIALS logger: [LEVEL][rank r][file:line][function] text
_LOGGER = re.compile(r"^\[(WARNING|ERROR|INFO|DEBUG)\]\[rank [^\]]*\]\[[^\]]*\]\[([A-Za-z_][A-Za-z0-9_]*)\]")
# scikit-sundae's error handler: [function, Error: code] text
_HANDLER = re.compile(r"^\[([A-Za-z_][A-Za-z0-9_]*), Error: -?\d+\]")
_LOCK = threading.Lock()  # one capture per process: fds 1 and 2 are the process's, not a thread's


def _flush() -> None:
    """Python's and the C library's output buffers written out (``fflush(NULL)``)."""
    for s in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            s.flush()
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).fflush(None)


def count_lines(text: str) -> tuple[Counter, str]:
    """The solver's lines of ``text`` counted by kind (``{"idaLsPerf": n, ...}``), and the other lines (blank
    lines around the handler's messages dropped)."""
    kinds, other = Counter(), []
    for line in text.splitlines(keepends=True):
        m = _LOGGER.match(line) or _HANDLER.match(line)
        if m:
            kinds[m.groups()[-1]] += 1
        elif line.strip():
            other.append(line)
    return kinds, "".join(other)


def summary(kinds) -> str:
    """``"12 lines (idaLsPerf 11, IDAHandleFailure 1)"``, most frequent first."""
    n = sum(kinds.values())
    parts = ", ".join(f"{k} {v}" for k, v in sorted(kinds.items(), key=lambda kv: (-kv[1], kv[0])))
    return f"{n} line{'s' if n != 1 else ''} ({parts})"


class Capture:
    """Counts of a running :func:`captured` block; :meth:`mark` splits them between the cases it computes."""

    def __init__(self, fd: int | None, stdout: io.StringIO | None):
        self._fd, self._stdout = fd, stdout
        self._pos = 0  # bytes of the file already counted
        self._out = 0  # characters of the captured stdout already counted
        self.kinds: Counter = Counter()  # every solver line counted so far
        self.other: list[str] = []  # the other text, written back at the end
        self.active = fd is not None

    def _read(self, whole: bool) -> str:
        """The new text of the file and of the captured stdout, up to the last complete line unless ``whole``."""
        _flush()
        size = os.fstat(self._fd).st_size
        raw = os.pread(self._fd, size - self._pos, self._pos) if size > self._pos else b""
        cut = len(raw) if whole else raw.rfind(b"\n") + 1  # a partial last line waits for the next read
        self._pos += cut
        out = self._stdout.getvalue()[self._out:]
        cut_o = len(out) if whole else out.rfind("\n") + 1
        self._out += cut_o
        return raw[:cut].decode("utf-8", "replace") + out[:cut_o]

    def _count(self, text: str) -> dict:
        kinds, other = count_lines(text)
        if other:
            self.other.append(other)
        self.kinds.update(kinds)
        return dict(kinds)

    def mark(self) -> dict:
        """The solver's lines since the last mark (or the start), by kind; also added to :attr:`kinds`."""
        if not self.active:
            return {}
        return self._count(self._read(whole=False))

    def _finish(self) -> dict:
        """The rest, partial last lines included."""
        return self._count(self._read(whole=True))


@contextlib.contextmanager
def captured(enabled: bool = True):
    """Fds 1 and 2 and ``sys.stdout`` into a temporary file around the block; yields a :class:`Capture`.

    On exit the lines that are not the solver's go to the real stderr (Python's own warnings and messages
    are kept, only later; what the block printed on stdout too). Nested or concurrent use in one process
    (another thread capturing already), or ``enabled=False``, yields an inactive capture that counts nothing
    and changes nothing. Restoring never raises.
    """
    if not enabled or not _LOCK.acquire(blocking=False):
        yield Capture(None, None)
        return
    saved, tmp, cap, real_fd, fh_on = {}, None, None, None, False
    try:
        _flush()
        tmp = tempfile.TemporaryFile()
        for fd in (1, 2):
            saved[fd] = os.dup(fd)
        real_fd = os.dup(saved[2])
        fh_on = faulthandler.is_enabled()
        faulthandler.enable(file=real_fd)  # a crash in the C library: its traceback on the real stderr
        for fd in (1, 2):
            os.dup2(tmp.fileno(), fd)
        buf = io.StringIO()
        cap = Capture(tmp.fileno(), buf)
        with contextlib.redirect_stdout(buf):
            try:
                yield cap
            finally:
                with contextlib.suppress(Exception):
                    cap._finish()
    finally:
        _flush()
        for fd, keep in saved.items():
            with contextlib.suppress(Exception):
                os.dup2(keep, fd)
            with contextlib.suppress(Exception):
                os.close(keep)
        with contextlib.suppress(Exception):
            if fh_on:
                faulthandler.enable(file=2)  # fd 2 is the real stderr again (sys.stderr may have no fd)
            else:
                faulthandler.disable()
        if real_fd is not None:
            with contextlib.suppress(Exception):
                os.close(real_fd)
        if tmp is not None:
            with contextlib.suppress(Exception):
                tmp.close()
        _LOCK.release()
        if cap is not None and cap.other:
            with contextlib.suppress(Exception):
                sys.stderr.write("".join(cap.other))
                sys.stderr.flush()
