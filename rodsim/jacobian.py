"""The exact Jacobian of the swimmer's DAE as a linear operator (nonlocal hydrodynamics, issue 13).

For a model whose exact Jacobian is dense (``HydroModel.jacobian = OPERATOR``), the engine never
forms ``dF/dy`` as a matrix: it applies it (Newton-Krylov, IDA's GMRES) or forms the stability
pencil once (:meth:`JacobianOperator.dense`). The elastic part is the rod's sparse Hessian, the
drag part the model's :class:`~rodsim.hydro.base.Linearization` with the nodal forces of the couples
about the edge tangents (:func:`rodsim.rod.energy.couple_forces`), the balance rows the linear part of
:meth:`rodsim.balances.Balances.axial`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .rod import energy as rod_energy

__all__ = ["JacobianOperator", "pattern_slots", "csr_order"]


class JacobianOperator:
    """``v, vp -> dF/dy v + dF/dyp vp`` of :class:`rodsim.swimmer.SwimmerDAE` at one state, exact (issue 13).

    The elastic part is the sparse Hessian of the rod; the drag part comes from the model's
    :meth:`linearize` (dense for a nonlocal model); the balance rows are the linear part of
    :meth:`rodsim.balances.Balances.axial`. :meth:`matvec` takes vectors (n,) or batches (n, m).
    """

    def __init__(self, dae, y, yp, product: str = "auto"):
        self.dae = dae
        self.y, self.yp = np.array(y, dtype=float), np.array(yp, dtype=float)
        st = dae.unpack(y, yp)
        X, dX, th, U, w, Xd, thd = st.X, st.dX, st.th, st.U, st.w, st.Xd, st.thd
        _, er, ec, ev = rod_energy.hessian_triplets(dae.ref, dX, th)
        r, c = dae._full2free[er], dae._full2free[ec]
        keep = (r >= 0) & (c >= 0)
        n = dae.n
        self.H = sp.csr_matrix((-dae.eps * ev[keep], (r[keep], c[keep])), shape=(n, n))
        self.lin = dae.hydro.linearize(X, Xd, thd, np.array([0.0, 0.0, U]), np.array([0.0, 0.0, w]), product)
        self._dX0 = dX
        # the spin rate thd = thetadot + psi_dot: psi_dot's linearisation (rod_energy.spin_linearization)
        self._ghost = dae.FREE_END != "node"
        self._G, self._D = rod_energy.spin_linearization(dae.ref, dX, Xd, self._ghost)
        self._T0 = dae.hydro.loads(X, Xd, thd, np.array([0.0, 0.0, U]), np.array([0.0, 0.0, w]))[1]

    def _couple_jvp(self, dX, dT):
        """Directional derivative (m, N, 3) of the couples' nodal forces (:func:`rodsim.rod.energy.couple_forces`)
        along displacements ``dX`` (m, N, 3) with couple changes ``dT`` (m, N-1): one complex step."""
        h = 1e-30
        Q = rod_energy.couple_forces(self.dae.ref, self._dX0[None] + 1j * h * dX, self._T0[None] + 1j * h * dT)
        return Q.imag / h

    def _dspin(self, dX, dXd):
        """``psi_dot``'s change (m, N-1) along displacements ``dX`` and rates ``dXd`` (m, N, 3)."""
        dw = rod_energy.rate_differences(dXd, self._ghost)
        return (np.einsum("jc,bjc->bj", self._G, dw) + np.einsum("jc,bjc->bj", self._D, dX[:, 1:] - dX[:, :-1]))

    def _spin_matrices(self):
        """``(P_X, P_Xd)`` (N-1, 3N): ``d psi_dot = P_X dX + P_Xd dXd`` (:meth:`_dspin`) as matrices."""
        N = self.dae.N
        out = []
        for W, rates in ((self._D, False), (self._G, True)):
            P = np.zeros((N - 1, 3 * N))
            j = np.arange(N - 1)
            a = j.copy()
            if rates and self._ghost:
                a[-1] = N - 3  # the last edge reads the rates of nodes N-3, N-2 (rod_energy.rate_differences)
            for c in range(3):
                P[j, 3 * (a + 1) + c] += W[:, c]
                P[j, 3 * a + c] -= W[:, c]
            out.append(P)
        return out

    def _split(self, v):
        """Directions of the rod's variables from (n, m) unknowns: ``dX (m, N, 3)``, ``dth (m, N-1)``, ``dU``, ``dw``."""
        d, m = self.dae, v.shape[1]
        dX = np.zeros((m, d.N, 3))
        dX[:, 2:] = d.eps * v[d.pos_idx].transpose(2, 0, 1).reshape(m, -1, 3)
        dth = np.zeros((m, d.N - 1))
        dth[:, 1:] = d.eps * v[d.th_idx].T
        return dX, dth, v[d.iU], v[d.iW]

    def matvec(self, v, vp=None, dMx=None):
        """``dF/dy v + dF/dyp vp`` (``vp = None``: zero; ``dMx``: the drag model's ``d(M x)`` along the
        shape directions, when the caller has it)."""
        d = self.dae
        v = np.asarray(v, dtype=float)
        one = v.ndim == 1
        v = v[:, None] if one else v
        vp = np.zeros_like(v) if vp is None else (np.asarray(vp, float)[:, None] if one else np.asarray(vp, float))
        dX, _, dU, dw = self._split(v)
        dXd, dthd, _, _ = self._split(vp)
        dthd = dthd + self._dspin(dX, dXd)
        dF, dT, dFz, dTz = self.lin.apply_z(dX, dXd, dthd, dU, dw, dMx)
        dF = dF + self._couple_jvp(dX, dT)
        out = self.H @ v
        out[d.pos_idx] += dF[:, 2:].transpose(1, 2, 0)
        out[d.th_idx] += dT[:, 1:].T
        rU, rW = d.bal.axial(dFz, dTz, dU, dw, drive=0.0)
        out[d.iU] += rU
        out[d.iW] += rW
        return out[:, 0] if one else out

    def dense(self):
        """``(A, B) = (dF/dy, dF/dyp)`` as dense arrays (the pencil of the stability check), from the
        model's dense derivatives (:meth:`rodsim.hydro.base.Linearization.matrices_z`)."""
        D = self.lin.matrices_z()
        d = self.dae
        n, N, eps = d.n, d.N, d.eps
        A = self.H.toarray()
        B = np.zeros((n, n))
        rows = d.pos_idx.ravel()  # residual rows of the free nodes' forces
        frow = (3 * (np.arange(N - 2)[:, None] + 2) + np.arange(3)).ravel()  # their forces among the 3N
        fcol = frow  # the free nodes' coordinates among the 3N, column order of pos_idx
        trow, tcol = d.th_idx, np.arange(1, N - 1)  # free edges: residual rows, twist rates
        iU, iW = d.iU, d.iW
        A[np.ix_(rows, rows)] += eps * D["F_X"][np.ix_(frow, fcol)]
        A[rows, iU] += D["F_U"][frow]
        A[rows, iW] += D["F_w"][frow]
        A[np.ix_(trow, rows)] += eps * D["T_X"][np.ix_(tcol, fcol)]
        A[trow, iW] += D["T_w"][tcol]
        B[np.ix_(rows, rows)] += eps * D["F_Xd"][np.ix_(frow, fcol)]
        B[trow, trow] += eps * D["T_thd"][tcol]
        # the couples' nodal forces Q(X, T) (rod_energy.couple_forces): dQ = Q_X dX + Q_T dT
        QX = self._couple_jvp(np.eye(3 * N).reshape(3 * N, N, 3), np.zeros((3 * N, N - 1)))
        QX = QX.reshape(3 * N, 3 * N).T  # (3N forces, 3N coordinates) at fixed T
        QT = self._couple_jvp(np.zeros((N - 1, N, 3)), np.eye(N - 1)).reshape(N - 1, 3 * N).T  # linear in T
        A[np.ix_(rows, rows)] += eps * (QX[np.ix_(frow, fcol)] + QT[frow] @ D["T_X"][:, fcol])
        A[rows, iW] += QT[frow] @ D["T_w"]
        B[np.ix_(rows, trow)] += eps * QT[np.ix_(frow, tcol)] * D["T_thd"][tcol]
        # the spin rate's psi_dot (rod_energy.spin_linearization): every thd column takes its X and Xd columns
        PX, PXd = self._spin_matrices()
        for M, P in ((A, PX), (B, PXd)):
            TP = D["T_thd"][:, None] * P[:, fcol]
            M[np.ix_(trow, rows)] += eps * TP[tcol]
            M[np.ix_(rows, rows)] += eps * (QT[frow] @ TP)
        # the balance rows: the linear part of Balances.axial in (Fz, Tz, U, omega)
        for which, row in ((0, iU), (1, iW)):
            def bal(fz, tz, du, dw):
                return d.bal.axial(fz, tz, du, dw, drive=0.0)[which]
            A[row, rows] += bal(eps * D["Fz_X"][fcol], eps * D["Tz_X"][fcol], 0.0, 0.0)
            A[row, iU] += bal(D["Fz_U"], D["Tz_U"], 1.0, 0.0)
            A[row, iW] += bal(D["Fz_w"], D["Tz_w"], 0.0, 1.0)
            B[row, rows] += bal(eps * D["Fz_Xd"][fcol], eps * D["Tz_Xd"][fcol], 0.0, 0.0)
            B[row, trow] += bal(0.0 * D["Fz_thd"][tcol], eps * D["Tz_thd"][tcol], 0.0, 0.0)
            for M, P in ((A, PX), (B, PXd)):
                M[row, rows] += bal(eps * (D["Fz_thd"] @ P[:, fcol]), eps * (D["Tz_thd"] @ P[:, fcol]), 0.0, 0.0)
        return A, B


def pattern_slots(rows, cols, rate, n: int):
    """The CSC pattern of the DAE's Jacobian and each entry's slot (:func:`rodsim.assembly.pattern`).

    ``rows, cols, rate``: every entry in the fixed order of the values (``-1``: clamped, dropped;
    ``rate``: an entry of dF/dyp). Returns ``(keep, nnz, slot_y, slot_yp, rate, slot_all, sparsity, csr)``
    (read-only arrays): one scatter fills both matrices, dF/dy in slots ``[0, nnz)``, dF/dyp in
    ``[nnz, 2 nnz)``, dropped entries in slot ``2 nnz``; ``csr``: :func:`csr_order` of the pattern.
    """
    keep = (rows >= 0) & (cols >= 0)
    rows, cols, rate = rows[keep], cols[keep], rate[keep]
    key = cols * n + rows
    uniq, inv = np.unique(key, return_inverse=True)
    nnz = len(uniq)
    slot_all = np.full(len(keep), 2 * nnz, dtype=np.int64)
    slot_all[keep] = inv + nnz * rate
    prow = (uniq % n).astype(np.int32)
    pcol = (uniq // n).astype(np.int64)
    indptr = np.cumsum(np.concatenate([[0], np.bincount(pcol, minlength=n)])).astype(np.int32)
    sparsity = sp.csc_matrix((np.ones(nnz), prow, indptr), shape=(n, n))
    sparsity.indices = sparsity.indices.astype(np.int32)
    sparsity.indptr = sparsity.indptr.astype(np.int32)
    out = (keep, nnz, inv[~rate], inv[rate], rate, slot_all)
    csr = csr_order(sparsity)
    for a in out + csr:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False
    return out + (sparsity, csr)


def csr_order(pattern):
    """``(indptr, indices, perm)``: the CSR arrays of the CSC ``pattern`` and the order of its values,
    ``csc.tocsr().data == csc.data[perm]`` (rows' columns sorted, as SciPy's conversion leaves them)."""
    m = pattern.copy()
    m.data = np.arange(m.nnz, dtype=float)  # exact below 2^53
    c = m.tocsr()
    return c.indptr.copy(), c.indices.copy(), c.data.astype(np.int64)
