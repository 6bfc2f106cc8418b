"""numba's ``njit`` as the kernels use it: cached on disk where a cache location is writable.

``error_model="numpy"``: a division by zero gives inf/nan as in the NumPy reference (the
solvers' guards see a non-finite residual) instead of raising. No ``fastmath``: IEEE arithmetic,
so the two implementations agree to round-off. Not even fused multiply-adds (``contract``):
measured, they made the rigid helix's residual 1.0e-12 instead of 3e-16 (the cancellation-free
forms of the strains, e.g. ``2 ebar.de + de.de``, rely on each product being rounded alone), for
8% off the Hessian's time.

LLVM's SLP vectoriser (numba's ``NUMBA_SLP_VECTORIZE``, off by default) is on while numba compiles these
kernels, and only then (:func:`_slp`): it packs the 8 tangents of :mod:`.dual`'s operations into vector
instructions. Lane by lane they are the same IEEE operations (no reassociation without ``fastmath``), so every
result is the same bit for bit. Measured with :mod:`.dual` (abf, 194 nodes, ``PYTHONPATH=. python
scripts/bench_kernels.py``): the Hessian (:func:`rodsim.kernels.rod.hessian`) 0.22 ms with it, 0.38 ms without (as
the 8 complex steps before :mod:`.dual`, on which the vectoriser gained nothing).

numba marks a cached function stale when *its own* source file changes, not when a function it
calls (:mod:`.vec`) or these options change; the kernels' stamp is therefore one digest of every
source file of this package, the options and numba's version (:data:`STAMP`), set on each cached
function (a private attribute of numba's cache: where a numba version lacks it, numba's own
per-file stamp applies).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba

__all__ = ["jit", "CACHED", "STAMP", "OPTIONS"]

#: whether the kernels are cached on disk (False: no writable cache location, compiled per process)
CACHED = {"ok": True}
OPTIONS = dict(error_model="numpy")
#: numba's code-generation settings while the kernels compile (:func:`_slp`), part of :data:`STAMP`
CODEGEN = dict(SLP_VECTORIZE=1)


def _stamp() -> str:
    h = hashlib.sha256(f"{numba.__version__} {sorted((k, str(v)) for k, v in OPTIONS.items())} "
                       f"{sorted(CODEGEN.items())}".encode())
    for p in sorted(Path(__file__).parent.glob("*.py")):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


#: the digest every cached kernel is stamped with (sources of this package, options, numba version)
STAMP = _stamp()


def _slp(compile_):
    """``compile_`` (a dispatcher's ``compile``) run with :data:`CODEGEN` set in ``numba.config``, then restored:
    numba reads them when it builds a pass manager, within the compilation, so other numba code in the
    process keeps its own settings."""
    def compile(sig):
        old = {k: getattr(numba.config, k) for k in CODEGEN}
        for k, v in CODEGEN.items():
            setattr(numba.config, k, v)
        try:
            return compile_(sig)
        finally:
            for k, v in old.items():
                setattr(numba.config, k, v)
    return compile


def jit(f):
    """``numba.njit(cache=True, **OPTIONS)(f)`` stamped with :data:`STAMP` and compiled under :data:`CODEGEN`;
    uncached where numba finds no cache location."""
    try:
        d = numba.njit(cache=True, **OPTIONS)(f)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        CACHED["ok"] = False
        d = numba.njit(cache=False, **OPTIONS)(f)
    else:
        try:
            d._cache._cache_file._source_stamp = STAMP
        except AttributeError:  # another numba's cache layout: its per-file stamp
            pass
    d.compile = _slp(d.compile)
    return d
