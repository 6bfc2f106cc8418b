"""Direct solves with the swimmer's Jacobian: a banded block bordered by the two global unknowns.

With the unknowns ordered node by node and ``U``, ``omega`` last, the
Jacobian is

    [ A  b ]     A: (n-2) x (n-2), banded (half-bandwidth ~ 2 nodes x 4 unknowns)
    [ c  d ]     b, c: the dense couplings to U and omega; d: 2 x 2

so ``A`` is factored by LAPACK's banded LU (``dgbtrf``, partial pivoting) and
the border by its 2 x 2 Schur complement ``S = d - c A^{-1} b``. A solve
costs ``O(n (k_l + k_u))``, memory ``O(n k)``: no fill-in estimate to
exceed. (SUNDIALS' SuperLU_MT aborts the whole process with "Storage for U
columns exceeded" on this matrix at 641-801 nodes when its pivots wander;
measured, sundials-notes pitfall list.) The band/border slot maps are built
once from the fixed CSC pattern, so a factorisation only scatters values.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

try:  # the gufunc np.linalg.solve calls, without its per-call wrapping (~25 us of a ~100 us solve)
    from numpy.linalg._umath_linalg import solve1 as _solve1
except ImportError:  # pragma: no cover - another NumPy's layout
    _solve1 = None

__all__ = ["BorderedBanded"]


class BorderedBanded:
    """Factorise and solve ``M x = r`` for CSC matrices on one fixed pattern.

    Parameters
    ----------
    pattern : scipy CSC matrix, the sparsity pattern (values ignored).
    n_border : number of trailing unknowns that couple densely (the swimmer's kinematic block,
        ``SwimmerDAE.n_border``: 2 for ``U``, ``omega``; 8 or 7 in free motion).
    """

    def __init__(self, pattern, n_border: int = 2):
        n = pattern.shape[0]
        m = self.m = n - n_border
        self.n = n
        indptr, rows = pattern.indptr, pattern.indices
        cols = np.repeat(np.arange(n), np.diff(indptr))
        inner = (rows < m) & (cols < m)
        r, c = rows[inner], cols[inner]
        self.kl = int(max(0, np.max(r - c))) if r.size else 0
        self.ku = int(max(0, np.max(c - r))) if r.size else 0
        self._band_slots = np.flatnonzero(inner)
        # dgbtrf storage: A[i, j] at ab[kl + ku + i - j, j], with kl extra rows for the fill
        self._band_pos = (self.kl + self.ku + r - c, c)
        self._ab_shape = (2 * self.kl + self.ku + 1, m)
        # the same positions in the Fortran-ordered storage LAPACK takes, flat: one scatter, no copy by f2py
        self._band_flat = self._band_pos[0] + self._ab_shape[0] * self._band_pos[1]
        bi = (rows < m) & (cols >= m)
        self._b_slots, self._b_pos = np.flatnonzero(bi), (rows[bi], cols[bi] - m)
        ci = (rows >= m) & (cols < m)
        self._c_slots, self._c_pos = np.flatnonzero(ci), (rows[ci] - m, cols[ci])
        di = (rows >= m) & (cols >= m)
        self._d_slots, self._d_pos = np.flatnonzero(di), (rows[di] - m, cols[di] - m)
        self.factorizations = 0
        self.solves = 0

    def factor(self, data) -> bool:
        """Factorise the matrix with CSC values ``data``; ``False`` when it is singular."""
        self.factorizations += 1
        m, k = self.m, self.n - self.m
        ab = np.zeros(self._ab_shape, order="F")
        ab.T.reshape(-1)[self._band_flat] = data[self._band_slots]  # ab.T is C-ordered: a view
        lu, piv, info = lapack.dgbtrf(ab, self.kl, self.ku, overwrite_ab=1)
        if info != 0:
            return False
        self._lu, self._piv = lu, piv
        b = np.zeros((m, k))
        b[self._b_pos] = data[self._b_slots]
        c = np.zeros((k, m))
        c[self._c_pos] = data[self._c_slots]
        d = np.zeros((k, k))
        d[self._d_pos] = data[self._d_slots]
        Ab, info = self._band_solve(b)
        if info != 0:
            return False
        S = d - c @ Ab
        if not np.all(np.isfinite(S)) or abs(np.linalg.det(S)) == 0.0:
            return False
        self._Ab, self._c, self._S = Ab, c, S
        return True

    def _band_solve(self, rhs):
        x, info = lapack.dgbtrs(self._lu, self.kl, self.ku, rhs, self._piv)
        return x, info

    def solve(self, r) -> np.ndarray:
        """``M^{-1} r`` with the last factorisation."""
        self.solves += 1
        m = self.m
        x1, _ = self._band_solve(r[:m])
        rhs = r[m:] - self._c @ x1
        # S is non-singular (factor checked det(S)); the same gufunc as np.linalg.solve, so the same digits
        if _solve1 is not None and rhs.dtype == np.float64:
            z = _solve1(self._S, rhs, signature="dd->d")
        else:
            z = np.linalg.solve(self._S, rhs)
        out = np.empty(self.n)
        out[:m] = x1 - self._Ab @ z
        out[m:] = z
        return out
