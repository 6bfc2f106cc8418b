"""The swimmer's residual rows of the rod and its RFT drag in one compiled call.

:meth:`rodsim.swimmer.SwimmerDAE.residual` forms the shape rows ``-dE/dx_i + F_i + Q_i`` and the twist
rows ``-dE/dtheta_j + T_j`` through several Python layers (the state's unpacking, the drag model, the
rod's forces, the couples' forces), ~0.1 ms a call on a few hundred nodes where the arithmetic is a
fraction of that. :func:`rft_rows` does the same steps in one call, each by the same compiled kernel
(:mod:`.drag`, :mod:`.rod`, :mod:`.couple`) in the same order, so the rows carry the same digits;
the drag's totals are NumPy's pairwise sums (:func:`pairwise_sum`, NumPy's algorithm), as
:meth:`rodsim.hydro.rft.RFT.loads` forms them.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ._jit import jit
from .couple import forces as couple_forces
from .couple import spin
from .drag import loads as drag_loads
from .rod import gradient as rod_gradient

__all__ = ["pairwise_sum", "unpack", "rft_rows", "rft_residual"]

_BLOCK = 128  # NumPy's PW_BLOCKSIZE


@jit
def _block(a, lo, n):
    """NumPy's ``pairwise_sum`` of ``a[lo:lo + n]`` for ``n <= 128``: 8 accumulators, then the rest in turn."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        k = lo + i
        r0 += a[k]
        r1 += a[k + 1]
        r2 += a[k + 2]
        r3 += a[k + 3]
        r4 += a[k + 4]
        r5 += a[k + 5]
        r6 += a[k + 6]
        r7 += a[k + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@jit
def _pairwise(a, lo, n):
    """NumPy's ``pairwise_sum`` of ``a[lo:lo + n]``: blocks of up to 128, above that the sum of the two halves
    (the first ``n2 = n/2 - (n/2 mod 8)`` and the rest). Without recursion (numba's cache does not load
    recursive functions safely): a stack of the pending halves, each node's state 1 (left half running) or
    2 (left sum held, right half running)."""
    if n <= _BLOCK:
        return _block(a, lo, n)
    L = np.empty(64, np.int64)
    M = np.empty(64, np.int64)
    S = np.empty(64, np.int64)
    V = np.empty(64)
    top = 0
    L[0], M[0] = lo, n
    while True:
        while M[top] > _BLOCK:  # down the left halves
            n2 = M[top] // 2
            n2 -= n2 % 8
            S[top] = 1
            L[top + 1], M[top + 1] = L[top], n2
            top += 1
        val = _block(a, L[top], M[top])
        top -= 1
        while top >= 0 and S[top] == 2:  # right halves done: left + right, upwards
            val = V[top] + val
            top -= 1
        if top < 0:
            return val
        V[top], S[top] = val, 2  # a left half done: its right half next
        n2 = M[top] // 2
        n2 -= n2 % 8
        L[top + 1], M[top + 1] = L[top] + n2, M[top] - n2
        top += 1


@jit
def pairwise_sum(a):
    """``np.sum(a)`` of a contiguous 1-d float array, the same digits: the pairwise sum of all of it added
    to the identity 0 (NumPy 2's reduction; checked bit for bit in tests/test_kernels.py)."""
    return 0.0 + _pairwise(a, 0, a.shape[0])


@jit
def unpack(y, yp, pos_idx, th_idx, xref, eps):
    """``(X, dX, th, Xd, thetadot)`` of :meth:`rodsim.swimmer.SwimmerDAE.unpack` (the same products and sums;
    the reference spin ``psi_dot`` is added by the callers, which have the reference)."""
    N = xref.shape[0]
    dX = np.zeros((N, 3))
    Xd = np.zeros((N, 3))
    for k in range(N - 2):
        for m in range(3):
            dX[k + 2, m] = eps * y[pos_idx[k, m]]
            Xd[k + 2, m] = eps * yp[pos_idx[k, m]]
    th = np.zeros(N - 1)
    thd = np.zeros(N - 1)
    for k in range(N - 2):
        th[k + 1] = eps * y[th_idx[k]]
        thd[k + 1] = eps * yp[th_idx[k]]
    X = np.empty((N, 3))
    for i in range(N):
        for m in range(3):
            X[i, m] = xref[i, m] + dX[i, m]
    return X, dX, th, Xd, thd


@jit
def rft_rows(y, yp, pos_idx, th_idx, xref, eps, V, Om, wtm, wtp, wlm, wlp, emask, zp, rho, zr, e0, tbar, ubar,
             ebar, lbar, kbar1, kbar2, taubar, EI, GJ, EA, ghost, r):
    """The shape and twist rows of the residual into ``r``; returns ``(X, dX, th, Xd, thd, Ft, Tt)``.

    As :meth:`rodsim.swimmer.SwimmerDAE.unpack` (``thd`` the spin rate ``thetadot + psi_dot``,
    :func:`rodsim.rod.energy.reference_spin`), :func:`rodsim.hydro.rft.RFT.loads` (compiled) and
    :func:`rodsim.rod.energy.forces` (compiled), then ``r[pos] = (F + Q - g)[2:]``, ``r[th] = (T - g)[1:]``;
    ``Ft``, ``Tt`` (3,) the drag's total force and torque (pairwise sums, component by component).
    """
    N = xref.shape[0]
    X, dX, th, Xd, thd = unpack(y, yp, pos_idx, th_idx, xref, eps)
    psid = spin(e0, tbar, dX, Xd, ghost)
    for j in range(N - 1):
        thd[j] = thd[j] + psid[j]
    F, Q, T, S = drag_loads(X, Xd, thd, V, Om, wtm, wtp, wlm, wlp, emask, zp, rho, zr)
    g = rod_gradient(dX, th, e0, tbar, ubar, ebar, lbar, kbar1, kbar2, taubar, EI, GJ, EA)
    Qc = couple_forces(e0, tbar, dX, T)
    for k in range(N - 2):
        i = k + 2
        for m in range(3):
            r[pos_idx[k, m]] = (F[m, i] + Qc[i, m]) - g[3 * i + m]
    for k in range(N - 2):
        r[th_idx[k]] = T[k + 1] - g[3 * N + k + 1]
    Ft = np.empty(3)
    Tt = np.empty(3)
    for m in range(3):
        Ft[m] = pairwise_sum(F[m])
        Tt[m] = pairwise_sum(Q[m]) + pairwise_sum(S[m])
    return X, dX, th, Xd, thd, Ft, Tt


def rft_residual(dae, y, yp, r, kin):
    """:func:`rft_rows` for the DAE ``dae`` (its own RFT) at the kinematics ``kin`` (``dae.kinematics_of``):
    ``(st, Ft, Tt)`` with the rows written into ``r``; ``st`` has the fields of :class:`rodsim.swimmer.State`
    (a namespace: this module does not import the DAE's)."""
    y = np.array(y, dtype=float)  # writable copies: IDA's vectors are read-only (one kernel signature)
    yp = np.zeros(dae.n) if yp is None else np.array(yp, dtype=float)
    V, Om, e, n, wrel = kin
    hy = dae.hydro
    X, dX, th, Xd, thd, Ft, Tt = rft_rows(y, yp, dae.pos_idx, dae.th_idx, dae.ref.x, float(dae.eps), V, Om,
                                          *hy._weights(dae.N), float(hy.zeta_perp), float(hy.rho),
                                          float(hy.zeta_r), *dae.ref.kernel_args, dae.FREE_END != "node", r)
    if dae.free:
        U, w = float(V @ n), float(Om @ n)
    else:
        U, w = float(y[dae.iU]), float(y[dae.iW])
    ed = np.asarray(yp[dae.ie], float) if dae.ie is not None else None
    st = SimpleNamespace(X=X, dX=dX, th=th, U=U, w=w, Xd=Xd, thd=thd, V=V, Omega=Om, e=e, n=n, omega_rel=wrel, ed=ed)
    return st, Ft, Tt
