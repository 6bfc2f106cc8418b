"""Linear algebra for a model whose exact Jacobian is an operator (``HydroModel.jacobian = OPERATOR``, issue 13).

With slender-body drag (:class:`rodsim.hydro.sbt.SBT`, any :class:`rodsim.hydro.mobility.MobilityModel`)
every node's drag depends on every node's position and rate: the DAE's Jacobian is dense. The
engine never factorises it. It uses

* the exact Jacobian as an operator, :meth:`rodsim.swimmer.SwimmerDAE.jacobian_operator`
  (formed once per state: the mobility's shape derivative ``d(M x)/dX`` as a dense
  ``n_M x 3N`` block, then each product is a mat-vec and one solve with the mobility's LU);
* as preconditioner, the exact LU of the *local* (RFT-like) sparse Jacobian that
  :meth:`~rodsim.swimmer.SwimmerDAE.jacobian_data` returns for a nonlocal model (the
  model's ``jets`` are its local RFT's), bordered-banded as for RFT (:mod:`rodsim.linalg`).

The preconditioned operator differs from the identity only in the modes where the drag,
not the bending stiffness, dominates (long waves; ``chi = zeta omega L^4/EI`` of them), and
there by the ratio of slender-body to local drag (a factor 0.4-1): GMRES converges in a
handful of iterations (measured in docs/hydrodynamics.md).

Used by :func:`rodsim.steady.ida.make_ida` (IDA's GMRES: :func:`ida_callbacks`), by
:func:`rodsim.steady.newton.newton_steady` (Newton-Krylov), by
:meth:`rodsim.swimmer.SwimmerDAE.consistent_rates` (:func:`consistent_rates`) and by the stability check (the
dense pencil, :mod:`rodsim.steady.stability`). :func:`jacobian_solver` is the linear solve with ``J`` at a
steady state for either kind of Jacobian (the exact banded LU, or GMRES preconditioned by it): the
stretching stage's (:mod:`rodsim.steady.inextensible`, :mod:`rodsim.steady.stretching`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, gmres, splu

from .. import deadline as _deadline
from ..hydro.base import SPARSE

__all__ = ["KRYLOV_DIM", "local_preconditioner", "jacobian_solver", "local_bound_solver", "LOCAL_BOUND", "JACOBIAN_RTOL",
           "solve", "consistent_rates", "ida_callbacks",
           "SolveStats", "Lag", "LAG_TOL", "banded_psolve", "precondition"]

#: IDA's Krylov dimension for a nonlocal model (SPGMR without restarts: its iteration limit)
KRYLOV_DIM = 40


#: relative GMRES residual of :func:`jacobian_solver` under a nonlocal model (Newton-Krylov's is
#: :data:`rodsim.steady.newton.LINEAR_RTOL`)
JACOBIAN_RTOL = 1e-8


#: IDA with a lagged mobility (:class:`Lag`): refreshed when the shape has moved by more than this
#: fraction of its deformation since the last refresh
LAG_TOL = 0.2


class Lag:
    """The lagged mobility of IDA's transient for a nonlocal model (``numerics.lagged_mobility``).

    The mobility's assembly and LU (O(N^2) and O(N^3)) dominate a residual. During IDA's
    steps the model is held at the shape of the last refresh (a model with ``lagging``:
    :meth:`rodsim.hydro.base.HydroModel.lag_token`, :meth:`~rodsim.hydro.base.HydroModel.lagged`,
    only inside IDA's callbacks, :meth:`active`); after each accepted step, :meth:`update`
    refreshes it when the shape has moved by more than :data:`LAG_TOL` of its deformation
    (``max|x - x_ref|``). The transient is then that of a mobility lagging by at most 20% of
    the deformation; the steady state is polished by Newton with the exact model. Runs that
    output the transient (``--transient``) do not lag.
    """

    def __init__(self, dae, tol: float = LAG_TOL):
        self.dae, self.tol = dae, tol
        self.X = self.token = None
        self.refreshes = 0

    def refresh(self, y) -> None:
        X = self.dae.unpack(y).X
        self.token, self.X = self.dae.hydro.lag_token(X), X
        self.refreshes += 1

    def update(self, y) -> bool:
        """Refresh when the shape has moved too far from the lag's; ``True`` when it did."""
        X = self.dae.unpack(y).X
        if self.X is None:
            self.refresh(y)
            return True
        moved = float(np.max(np.abs(X - self.X)))
        deformation = float(np.max(np.abs(X - self.dae.ref.x)))
        if moved > self.tol * deformation:
            self.refresh(y)
            return True
        return False

    def active(self):
        """Context manager: the model held at the lag's shape while a callback runs."""
        return self.dae.hydro.lagged(self.token)


def banded_psolve(bb, store: dict, guard: dict, stopped, stats=None):
    """IDA's preconditioner solve ``z = P^-1 r`` by the bordered-banded LU ``bb`` (a scikit-sundae callback).

    Identity while ``stopped()`` or before a usable factorisation (``store["ok"]``);
    a non-finite solve sets ``guard["bad"]`` (the run's status) and returns ``r``.
    ``stats.psolves`` counts the calls when given.
    """

    def psolve(t, yy, yyp, res, rvec, zvec, cj, delta):
        if stats is not None:
            stats.psolves += 1
        precondition(bb, store["ok"], guard, stopped, rvec, zvec)

    return psolve


def precondition(bb, ok: bool, guard: dict, stopped, rvec, zvec) -> None:
    """``zvec = bb^-1 rvec`` by the bordered-banded LU ``bb``: the body of every banded preconditioner solve.

    Identity while ``stopped()`` or before a usable factorisation (``ok`` false); a non-finite solve sets
    ``guard["bad"]`` (the run's status) and returns ``rvec``.
    """
    if stopped() or not ok:
        zvec[:] = rvec
        return
    z = bb.solve(np.asarray(rvec))
    if not np.isfinite(z).all():
        guard["bad"] = "preconditioner solve not finite"
        zvec[:] = rvec
        return
    zvec[:] = z


class SolveStats:
    """Counts of the Krylov work (products, preconditioner solves, solves, exact linearisations)."""

    def __init__(self):
        self.matvecs = 0
        self.psolves = 0
        self.solves = 0
        self.iterations = 0
        self.linearizations = 0

    def to_dict(self) -> dict:
        return dict(matvecs=self.matvecs, psolves=self.psolves, solves=self.solves, iterations=self.iterations,
                    linearizations=self.linearizations)


def local_preconditioner(dae, y, yp, cj: float = 0.0):
    """``z -> (dF/dy + cj dF/dyp)_local^{-1} z`` from the bordered-banded LU of the local Jacobian, or ``None``."""
    from ..linalg import BorderedBanded

    Jy, Jyp = dae.jacobian_data(y, yp)
    bb = BorderedBanded(dae.sparsity)
    if not bb.factor(Jy + cj * Jyp):
        return None
    return bb.solve


def jacobian_solver(dae, y, operator=None):
    """``b -> J^{-1} b`` with ``J = dF/dy`` at the steady state ``y`` (``yp = 0``), or ``None`` when singular.

    A model with ``jacobian = SPARSE`` (local drag): the exact bordered-banded LU
    (:func:`local_preconditioner`). ``jacobian = OPERATOR`` (nonlocal drag):
    GMRES on the exact operator (``operator``, e.g. Newton's last, or formed here)
    preconditioned by that LU of the local Jacobian, to :data:`JACOBIAN_RTOL`.
    """
    zero = np.zeros_like(y)
    pre = local_preconditioner(dae, y, zero)
    if pre is None:
        return None
    if dae.hydro.jacobian == SPARSE:  # the local Jacobian is the exact one
        return pre
    op = operator if operator is not None else dae.jacobian_operator(y, zero)
    sc = unknown_scales(dae, y)

    def solve_J(b):
        x, _ = solve(op.matvec, b, pre, JACOBIAN_RTOL, maxiter=4, scale=sc)
        return x

    return solve_J


#: the eigenvalues of the local-preconditioned nonlocal Jacobian lie in [0.42, 1.04] (docs/hydrodynamics.md, abf
#: and Salmonella, 50-386 nodes): ``|J^{-1} r| <= |P^{-1} r| / 0.42``
LOCAL_BOUND = 2.5


def local_bound_solver(dae, y):
    """``b -> LOCAL_BOUND P^{-1} b`` with ``P`` the local Jacobian's LU: a bound of ``J^{-1} b`` for a nonlocal model
    (the size of the error budget's Newton correction without a Krylov solve), or ``None`` when singular."""
    pre = local_preconditioner(dae, y, np.zeros_like(y))
    if pre is None:
        return None
    return lambda b: LOCAL_BOUND * pre(b)


def unknown_scales(dae, y) -> np.ndarray:
    """Typical size of each unknown at ``y``: the shape's and the twist's largest, ``|U|``, ``|omega|``.

    ``U`` and ``omega`` are not scaled in the DAE (omega ~ 1e3 non-dimensional for Salmonella):
    without this, GMRES's norm is theirs, and a 1e-6 relative solve leaves shape errors that the
    stretching stiffness turns into residuals 1e3 times the last (measured: Newton alternated).
    """
    sc = np.ones(dae.n)
    pos, th = dae.pos_idx.ravel(), dae.th_idx
    tiny = 1e-12
    sc[pos] = max(float(np.max(np.abs(y[pos]))), tiny) if pos.size else 1.0
    sc[th] = max(float(np.max(np.abs(y[th]))), tiny) if th.size else 1.0
    for i in (dae.iU, dae.iW):
        sc[i] = max(abs(float(y[i])), tiny)
    return sc


def solve(apply, b, precond, rtol: float, maxiter: int = 2, stats: SolveStats | None = None, scale=None):
    """GMRES on ``apply(x) = b``, left-preconditioned by ``precond``; ``(x, converged)``.

    Solves ``P^{-1} A x = P^{-1} b`` and stops when ``|P^{-1} (b - A x)| <= rtol |P^{-1} b|``:
    the stretching stiffness makes ``cond(A)`` ~ 1e11, so the unpreconditioned residual
    cannot fall below ~1e-5 of ``|b|`` in double precision, while ``P^{-1} A`` is close to
    the identity (eigenvalues 0.4-1.1, docs/hydrodynamics.md) and its residual measures
    the error. Its own floor is the round-off of the stretching rows projected on the soft
    modes, ~1e-7 relative: ``rtol`` should stay above it. Restarted every 60 iterations, at
    most ``maxiter`` cycles; the last iterate is returned even when not converged. ``scale``
    (:func:`unknown_scales`): GMRES works on ``x / scale``, so that its norm weighs every
    group of unknowns by its own size.
    """
    n = len(b)
    st = stats if stats is not None else SolveStats()
    sc = np.ones(n) if scale is None else np.asarray(scale, float)

    def pv(v):
        st.psolves += 1
        return (v if precond is None else precond(v)) / sc

    def mv(v):
        _deadline.check("during GMRES")
        st.matvecs += 1
        return pv(apply(np.asarray(v).ravel() * sc))

    A = LinearOperator((n, n), matvec=mv, dtype=float)
    it = [0]

    def cb(_):
        it[0] += 1

    x, info = gmres(A, pv(np.asarray(b, float)), rtol=rtol, atol=0.0, restart=60, maxiter=maxiter, callback=cb,
                    callback_type="pr_norm")
    st.solves += 1
    st.iterations += it[0]
    return x * sc, info == 0


def consistent_rates(dae, y, drive: float = 1.0, rtol: float = 1e-6):
    """:meth:`rodsim.swimmer.SwimmerDAE.consistent_rates` for a nonlocal model (GMRES on the exact operator).

    The residual is linear in the rates and in ``U``, ``omega`` at a fixed shape; the
    columns of the algebraic unknowns come from ``dF/dy``, the others from ``dF/dyp``.
    """
    n = dae.n
    zero = np.zeros(n)
    alg = np.zeros(n)
    alg[dae.algebraic_idx] = 1.0
    op = dae.jacobian_operator(y, zero)
    Jy, Jyp = dae.jacobian_data(y, zero)
    K = dae.matrix(Jyp) @ sp.diags(1.0 - alg) + dae.matrix(Jy) @ sp.diags(alg)
    try:
        lu = splu(sp.csc_matrix(K))
        pre = lu.solve
    except RuntimeError:
        pre = None
    r = dae.residual(y, zero, drive=drive)
    d, _ = solve(lambda v: op.matvec(v * alg, v * (1.0 - alg)), -r, pre, rtol)
    y = y.copy()
    d_alg = d[dae.algebraic_idx]
    if not np.all(np.isfinite(d_alg)):
        d_alg = np.where(np.isin(dae.algebraic_idx, [dae.iU, dae.iW]), d_alg, 0.0)
    y[dae.algebraic_idx] += d_alg
    return y, d * (1.0 - alg)


#: IDA keeps the exact operator of an earlier Jacobian update while the shape has moved by less than this
#: fraction of its deformation and U, omega by less than OP_REUSE_KINEMATICS (relative): the operator is
#: cj-independent, and IDA's modified Newton needs an approximate Jacobian only (the preconditioner is
#: refactored at every update all the same)
OP_REUSE_SHAPE = 0.1
OP_REUSE_KINEMATICS = 0.01


def _close(dae, y0, y) -> bool:
    """Whether the operator formed at ``y0`` still serves at ``y`` (see :data:`OP_REUSE_SHAPE`)."""
    pos = dae.pos_idx.ravel()
    scale = max(float(np.max(np.abs(y0[pos]))), float(np.max(np.abs(y[pos]))))
    if scale == 0.0 or float(np.max(np.abs(y[pos] - y0[pos]))) > OP_REUSE_SHAPE * scale:
        return False
    for i in (dae.iU, dae.iW):
        if abs(y[i] - y0[i]) > OP_REUSE_KINEMATICS * max(abs(y0[i]), abs(y[i]), 1e-300):
            return False
    return True


def ida_callbacks(dae, guard: dict, cnt, stopped, guarded_jacobian, stats: SolveStats | None = None,
                  lag: Lag | None = None):
    """Preconditioner and Jacobian-vector product for IDA's GMRES on a nonlocal DAE.

    ``psetup`` (IDA's Jacobian update) factorises the local Jacobian ``dF/dy + cj dF/dyp``
    (bordered-banded LU, the preconditioner) and forms the exact Jacobian operator at the
    same state; ``jtimes`` applies that operator with the current ``cj``: IDA's modified
    Newton with the exact Jacobian of its last update, as for RFT (where the stored sparse
    Jacobian plays this part). ``guarded_jacobian(dae, guard, y, yp, cj)`` is the engine's
    guarded sparse Jacobian (:func:`rodsim.steady.ida._guarded_jacobian`).
    """
    import sksundae as sun

    from ..linalg import BorderedBanded

    st = stats if stats is not None else SolveStats()
    bb = BorderedBanded(dae.sparsity)
    store = {"op": None, "ok": False, "y_op": None}

    def psetup(t, yy, yyp, res, cj):
        cnt.njev += 1
        store["ok"] = False
        got = None if stopped() else guarded_jacobian(dae, guard, yy, yyp, cj)
        if got is None:
            return
        cnt.nlu += 1
        if not bb.factor(got[2]):
            guard["bad"] = "singular local Jacobian (banded LU)"
            return
        yy, yyp = np.array(yy), np.array(yyp)
        if lag is not None or store["op"] is None or not _close(dae, store["y_op"], yy):
            try:
                if lag is not None:
                    with lag.active():
                        store["op"] = dae.jacobian_operator(yy, yyp)
                else:
                    store["op"] = dae.jacobian_operator(yy, yyp)
            except Exception as e:  # noqa: BLE001 - reported as the run's status
                guard["bad"] = f"Jacobian operator raised {type(e).__name__}: {e}"
                return
            store["y_op"] = yy
            st.linearizations += 1
        store["ok"] = True

    psolve = banded_psolve(bb, store, guard, stopped, st)

    def jvsolve(t, yy, yyp, res, v, Jv, cj):
        st.matvecs += 1
        if stopped() or store["op"] is None:
            Jv[:] = v
            return
        v = np.asarray(v)
        out = store["op"].matvec(v, cj * v)
        if not np.all(np.isfinite(out)):
            guard["bad"] = "Jacobian-vector product not finite"
            Jv[:] = v
            return
        Jv[:] = out

    return sun.ida.IDAPrecond(psetup, psolve), sun.ida.IDAJacTimes(None, jvsolve)
