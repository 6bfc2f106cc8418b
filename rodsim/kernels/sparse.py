"""Compiled products with the Jacobian's pencil in CSR storage: ``J v = dF/dy v + cj dF/dyp v``.

IDA's GMRES asks for ``J v`` every iteration (:class:`rodsim.steady.ida.BandedGMRES`); SciPy forms
it as two CSR products and a sum (``csr_matvec``: per row ``s = 0; s += A[jj] x[col[jj]]`` in
column order, then ``a + cj b``). Here the same sums in the same order, in one call, so the
digits are those of SciPy's products.
"""

from __future__ import annotations

from ._jit import jit

__all__ = ["pencil_matvec"]


@jit
def pencil_matvec(indptr, indices, dy, dyp, v, cj, out):
    """``out = A v + cj (B v)`` for CSR matrices ``A``, ``B`` (values ``dy``, ``dyp``) on one pattern."""
    for i in range(indptr.shape[0] - 1):
        a = 0.0
        b = 0.0
        for jj in range(indptr[i], indptr[i + 1]):
            x = v[indices[jj]]
            a += dy[jj] * x
            b += dyp[jj] * x
        out[i] = a + cj * b
