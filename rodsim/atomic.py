"""Atomic file writes: a file appears under its final name complete, or not at all.

The content goes to a hidden temporary name in the same directory, is fsynced,
renamed onto the final name (``os.replace``, atomic on POSIX) and the directory
is fsynced. On any exception (KeyboardInterrupt included) the temporary file is
removed and the final name is untouched. Used by the VTK export, the torque
sweep, the campaign store and the campaign report's figures.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path
from typing import Callable

__all__ = ["TMP_PREFIX", "atomic_write", "atomic_write_bytes", "atomic_write_text", "atomic_write_png"]

TMP_PREFIX = ".rodsim-tmp-"


def _fsync_dir(d: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write(path, write: Callable[[Path], None]) -> Path:
    """Write ``path`` through ``write(tmp)``, ``tmp`` a temporary path beside it; create the folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{TMP_PREFIX}{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)
    return path


def atomic_write_bytes(path, data: bytes) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def atomic_write_text(path, text: str) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def atomic_write_png(path, fig, dpi: int = 110) -> Path:
    """The matplotlib figure ``fig`` as a PNG at ``path`` (``bbox_inches="tight"``), atomically; then closed."""
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    out = atomic_write_bytes(path, buf.getvalue())
    plt.close(fig)
    return out
