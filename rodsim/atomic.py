"""Atomic file writes: a file appears under its final name complete, or not at all.

The content goes to a hidden temporary name in the same directory, is fsynced,
renamed onto the final name (``os.replace``, atomic on POSIX) and the directory
is fsynced. On any exception (KeyboardInterrupt included) the temporary file is
removed and the final name is untouched. Used by the VTK export, the torque
sweep, the campaign store and the campaign report's figures.

A write that fails in the file system (a full disk, a read-only or vanished
folder, an I/O error) raises :class:`OutputError`, an ``OSError`` naming the
file: the one place where such faults are turned into a message. The
command line reports it in one line with exit status :data:`EXIT_OUTPUT`.

:func:`batch` groups writes that belong together (a campaign's table, plots and
report; the files of one VTK export): inside it every write goes to its
temporary file as usual, and the renames onto the final names happen only when
the block ends without an exception, in the order written (so the file written
last, e.g. ``report.md``, appears last). When a write of the group fails, every
temporary file of the group is removed and the earlier set of files is left
as it was: a half-written set never replaces a complete one.

``durable=False`` leaves out the two fsyncs (the file's and its folder's): the file still appears
complete or not at all to every process, and survives the writer's death (kill -9), but after a
crash of the machine itself it may be missing or empty until :func:`fsync_paths` has run on it.
The campaign store writes its records so and syncs them in groups (:meth:`rodsim.campaign.store.Store.sync`):
two fsyncs per record took 12 ms of its main process per case, more than a theory-only case takes.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import os
import secrets
from pathlib import Path
from typing import Callable

__all__ = ["TMP_PREFIX", "EXIT_OUTPUT", "OutputError", "atomic_write", "atomic_write_bytes", "atomic_write_text",
           "atomic_write_png", "png_bytes", "batch", "fsync_paths"]

TMP_PREFIX = ".rodsim-tmp-"
#: exit status of every command whose output could not be written (disk full, read-only, I/O error);
#: 2 stays bad input (nothing written), 1 a case that did not reach its goal
EXIT_OUTPUT = 3

_BATCH: contextvars.ContextVar[list | None] = contextvars.ContextVar("rodsim_atomic_batch", default=None)


class OutputError(OSError):
    """A file could not be written: ``path``, the ``errno`` and its ``strerror``; ``str()`` is one line."""

    def __init__(self, path, err: OSError):
        super().__init__(err.errno, err.strerror or str(err))
        self.path = str(path)
        self.cause = err

    def __str__(self) -> str:
        what = self.strerror or "write failed"
        hint = {errno.ENOSPC: "; free space and re-run (finished work is kept)",
                errno.EDQUOT: "; free space and re-run (finished work is kept)",
                errno.EROFS: "; the file system is read-only", errno.EACCES: "; permission denied"}
        return f"cannot write {self.path}: [Errno {self.errno}] {what}{hint.get(self.errno, '')}"


def _fsync_dir(d: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_file(p: Path) -> None:
    fd = os.open(p, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_paths(paths) -> None:
    """fsync the files ``paths`` and, once each, their folders (what ``durable=False`` left out).

    Raises :class:`OutputError` when the file system reports a failed write there (a file removed
    meanwhile is skipped: whoever removed it has its own copy to care for).
    """
    dirs = set()
    for p in paths:
        p = Path(p)
        try:
            _fsync_file(p)
        except FileNotFoundError:
            continue
        except OSError as e:
            raise OutputError(p, e) from e
        dirs.add(p.parent)
    for d in dirs:
        _fsync_dir(d)


def _write_tmp(path: Path, write: Callable[[Path], None], durable: bool = True) -> Path:
    """``write`` into a fresh temporary beside ``path``, fsynced (``durable``); the temporary is removed on any failure."""
    tmp = path.with_name(f"{TMP_PREFIX}{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        write(tmp)
        if durable:
            _fsync_file(tmp)
    except BaseException as e:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(path, e) from e
        raise
    return tmp


def atomic_write(path, write: Callable[[Path], None], durable: bool = True) -> Path:
    """Write ``path`` through ``write(tmp)``, ``tmp`` a temporary path beside it; create the folder.

    Raises :class:`OutputError` (an ``OSError``) when the file system refuses the write; the
    final name is then untouched and no temporary file is left. Inside :func:`batch` the rename
    waits for the end of the batch. ``durable=False``: no fsync (module docstring).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(path.parent, e) from e
    tmp = _write_tmp(path, write, durable)
    pending = _BATCH.get()
    if pending is not None:
        pending.append((tmp, path))
        return path
    _commit([(tmp, path)], durable)
    return path


def _commit(pairs, durable: bool = True) -> None:
    done = 0
    try:
        for tmp, path in pairs:
            os.replace(tmp, path)
            done += 1
    except OSError as e:
        for tmp, _ in pairs[done:]:
            with contextlib.suppress(OSError):
                tmp.unlink()
        raise OutputError(pairs[done][1], e) from e
    except BaseException:
        for tmp, _ in pairs[done:]:
            with contextlib.suppress(OSError):
                tmp.unlink()
        raise
    if durable:
        for d in {p.parent for _, p in pairs}:
            _fsync_dir(d)


@contextlib.contextmanager
def batch():
    """Group the atomic writes of the block: all renamed at its end, or none (module docstring).

    Nested batches join the outer one.
    """
    if _BATCH.get() is not None:
        yield
        return
    pending: list = []
    token = _BATCH.set(pending)
    try:
        yield
    except BaseException:
        _BATCH.reset(token)
        for tmp, _ in pending:
            with contextlib.suppress(OSError):
                tmp.unlink()
        raise
    _BATCH.reset(token)
    _commit(pending)


def atomic_write_bytes(path, data: bytes) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def atomic_write_text(path, text: str, durable: bool = True) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"), durable)


def png_bytes(fig, dpi: int = 110) -> bytes:
    """The matplotlib figure ``fig`` as PNG bytes, laid out once and drawn once; then closed.

    ``savefig`` of a figure with a layout engine draws it once to lay it out and once into the image,
    and ``bbox_inches="tight"`` adds a third pass for the tight box. Here the layout engine (constrained,
    tight) runs once at the saving ``dpi`` and is then removed, so ``savefig`` draws only the image. The
    image is the figure's own size, ``figsize x dpi``: the layout engines keep every label inside it.
    """
    import io

    import matplotlib.pyplot as plt

    try:
        fig.set_dpi(dpi)
        engine = fig.get_layout_engine()
        if engine is not None:
            engine.execute(fig)  # the layout at the image's dpi (a placeholder engine does nothing)
            fig.set_layout_engine(None)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        return buf.getvalue()
    finally:
        plt.close(fig)


def atomic_write_png(path, fig, dpi: int = 110) -> Path:
    """The matplotlib figure ``fig`` as a PNG at ``path`` (:func:`png_bytes`), atomically; then closed."""
    return atomic_write_bytes(path, png_bytes(fig, dpi))
