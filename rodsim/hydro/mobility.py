"""Nonlocal drag given by a nodal mobility: the loads, their exact linearisation, lagging and the rigid resistance.

A :class:`MobilityModel` is a :class:`~rodsim.hydro.base.HydroModel` whose fluid velocities at the
nodes carrying drag (and, with a head, the head's velocity and rotation) follow from the forces on
the fluid through one mobility matrix ``M(X)``:

    [V_active; U_h; Omega_h] = M(X) [G_active; G_h; L_h]

(non-dimensional, ``mu = 1``; ``G``: the force the filament exerts on the fluid, lumped on the
nodes with their lengths ``w``, ``G = w f``). The nodes are the *mobility's nodes*: by default the
rod's own (:func:`node_lengths`: their Voronoi lengths, ``active`` those with a length); a
discretisation may collocate elsewhere (:meth:`MobilityModel.to_nodes`: positions and velocities
from the rod nodes by a fixed linear map, rigid motions carried exactly; :meth:`MobilityModel.from_nodes`:
its adjoint, the rod nodes' forces ``F = -from_nodes(G)``, so that the drag does the same work on
both). The head is a sphere of radius ``a`` at
``c``: its flow at the filament is the exact flow of a translating and rotating sphere, the
filament's flow acts on it through Faxen's laws (:func:`head_blocks`; the two are each other's
adjoints, so ``M`` is symmetric up to the discretisation's own asymmetry). Rotation about each edge
tangent keeps the local drag ``zeta_r |e_j| (Omega . t_j + s_j)`` (``s_j = thetadot_j + psi_dot_j``, eq.
psi_dot of :mod:`rodsim.hydro.rft`: the DAE passes it as ``thd``, and :class:`rodsim.jacobian.JacobianOperator`
carries ``psi_dot``'s linearisation).

What is generic lives here: the mobility's LU cached per shape, the loads by one solve (a motor's
head turning at the rate that balances its torque), the lagged mobility (:meth:`MobilityModel.freeze`),
the exact derivative (:class:`MobilityLinearization`: ``dx = M^{-1} (dv - d(M) x)``), the rigid
resistance. A discretisation subclasses it and supplies:

* :meth:`MobilityModel.filament_mobility` - the filament's part of ``M`` at shape ``X`` (any dtype);
* :meth:`MobilityModel.filament_velocity` - the filament's flow of given densities (complex steps);
* optionally :meth:`MobilityModel.mobility_jacobian` - ``d(M x)/dX`` as a dense ``(n_M, 3N)`` array
  (default: one complex step of :meth:`MobilityModel.mobility_jvp` per coordinate);
* optionally where its nodes are: :meth:`MobilityModel.to_nodes`, :meth:`MobilityModel.from_nodes`,
  :meth:`MobilityModel.node_weights` (default: the rod's nodes and their Voronoi lengths).

:class:`rodsim.hydro.sbt_second_kind.SBTSecondKind` (``hydrodynamics = "sbt"``: slender-body theory
as a second-kind equation on a graded mesh of its own) and :class:`rodsim.hydro.sbt.SBT`
(``"sbt-rss"``: regularized Stokeslet segments on the rod's nodes) are the two shipped; a wall's
image system would be another. The model's jets are those of its
``local`` RFT on the same nodes: the DAE's sparse Jacobian is then the local approximation the
engine preconditions with (``jacobian = OPERATOR``).
"""

from __future__ import annotations

import contextlib
import math
from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from .. import deadline as _deadline
from .base import OPERATOR, HydroModel, Linearization

__all__ = ["MobilityModel", "MobilityLinearization", "MobilityLoads", "Geometry", "head_blocks", "node_lengths",
           "node_tangents", "plain_weights", "AUTO_DENSE"]

#: :meth:`MobilityModel.linearize` with ``product="auto"`` forms the dense ``d(M x)/dX`` beyond this many products
AUTO_DENSE = 8


# ---------------------------------------------------------------------------
# nodal lumping (as rodsim.hydro.rft)
# ---------------------------------------------------------------------------
def plain_weights(n_nodes):
    """``(wt_m, wt_p, wl_m, wl_p, edge_mask)`` of a plain rod (= :func:`rodsim.hydro.rft.end_weights`)."""
    wm, wp = np.ones(n_nodes), np.ones(n_nodes)
    wm[0], wp[-1] = 0.0, 0.0
    return wm, wp, wm.copy(), wp.copy(), np.ones(n_nodes - 1)


def _weights(n, weights):
    w = plain_weights(n) if weights is None else tuple(np.asarray(x, dtype=float) for x in weights)
    for x in w[2:4]:
        if not np.all((x == 0.0) | (x == 1.0)):
            raise ValueError("length weights wl_m, wl_p must be 0 or 1 per node")
    return w


def _chords(X):
    e = X[1:] - X[:-1]
    return e, np.sqrt(np.sum(e * e, axis=-1))


def node_lengths(X, weights=None):
    """Voronoi lengths ``w_i = (wl_m |e_{i-1}| + wl_p |e_i|)/2`` (SI, or whatever units ``X`` has)."""
    X = np.asarray(X)
    _, _, wl_m, wl_p, _ = _weights(len(X), weights)
    _, le = _chords(X)
    w = np.zeros(len(X), dtype=X.dtype)
    w[1:] += 0.5 * wl_m[1:] * le
    w[:-1] += 0.5 * wl_p[:-1] * le
    return w


def node_tangents(X, weights=None):
    """Node tangents: normalised sum of the switched-on adjacent unit chords (as :mod:`rodsim.hydro.rft`)."""
    X = np.asarray(X)
    wt_m, wt_p, _, _, _ = _weights(len(X), weights)
    e, le = _chords(X)
    u = e / le[:, None]
    t = np.zeros_like(X)
    t[1:] += wt_m[1:, None] * u
    t[:-1] += wt_p[:-1, None] * u
    return t / np.sqrt(np.sum(t * t, axis=-1))[:, None]



def _dot(a, b):
    return np.sum(a * b, axis=-1)


# ---------------------------------------------------------------------------
# the head: its flow at the nodes and Faxen's laws
# ---------------------------------------------------------------------------
def _cross_matrix(R):
    """``[R]_x`` with ``[R]_x v = R x v``, for rows of ``R`` (n, 3) -> (n, 3, 3)."""
    Z = np.zeros_like(R[..., 0])
    return np.stack(
        [
            np.stack([Z, -R[..., 2], R[..., 1]], -1),
            np.stack([R[..., 2], Z, -R[..., 0]], -1),
            np.stack([-R[..., 1], R[..., 0], Z], -1),
        ],
        -2,
    )


def head_blocks(Xa, c, a):
    """(na, 3, 3) blocks (times ``8 pi``): node velocity from the head force, and from the head torque.

    The transposes give the Faxen rows (head velocity and rotation from the nodal forces).
    """
    R = Xa - c[None, :]
    r2 = _dot(R, R)
    r = np.sqrt(r2)
    RR = R[:, :, None] * R[:, None, :]
    I3 = np.eye(3)
    S = I3 / r[:, None, None] + RR / (r * r2)[:, None, None]
    D = I3 / (r * r2)[:, None, None] - 3.0 * RR / (r2 * r2 * r)[:, None, None]
    Bf = S + (a * a / 3.0) * D
    Bt = -_cross_matrix(R) / (r * r2)[:, None, None]
    return Bf, Bt



def _cross_outer(a, X):
    """``a_b x X_n`` for every pair: (b, 3), (n, 3) -> (b, n, 3) (outer products, no broadcast temporaries)."""
    o = np.multiply.outer
    return np.stack([o(a[:, 1], X[:, 2]) - o(a[:, 2], X[:, 1]), o(a[:, 2], X[:, 0]) - o(a[:, 0], X[:, 2]),
                     o(a[:, 0], X[:, 1]) - o(a[:, 1], X[:, 0])], axis=-1)


def _cross_sum(A, F):
    """``sum_n A_bn x F_n``: (b, n, 3), (n, 3) -> (b, 3) by mat-vecs."""
    return np.stack([A[..., 1] @ F[:, 2] - A[..., 2] @ F[:, 1], A[..., 2] @ F[:, 0] - A[..., 0] @ F[:, 2],
                     A[..., 0] @ F[:, 1] - A[..., 1] @ F[:, 0]], axis=-1)


def _cross(a, b):
    """Cross product over the last axis (broadcasting)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)



class MobilityLoads(NamedTuple):
    """Loads of the fluid (non-dimensional) from :meth:`MobilityModel.solve`."""

    F: np.ndarray  # (N, 3) force on each node (zero on nodes without drag)
    T: np.ndarray  # (N-1,) torque about each edge tangent (local spin drag)
    F_fil: np.ndarray  # (3,) the filament's total force
    T_fil: np.ndarray  # (3,) the filament's total torque about the origin (edge torques included)
    F_head: np.ndarray  # (3,) force on the head (zero without a head)
    T_head: np.ndarray  # (3,) torque on the head about its centre
    head_omega: np.ndarray  # (3,) the head's rotation (motor: from its torque balance)
    x: np.ndarray  # the mobility's unknowns [G_active; G_h; L_h] (forces on the fluid)


class Geometry(NamedTuple):
    """The mobility at one shape, its LU, and (motor head) ``M^{-1} e_k`` of the head's z rotation row."""

    key: bytes
    X: np.ndarray
    active: np.ndarray
    w: np.ndarray
    M: np.ndarray  # mobility (n_M, n_M), non-dimensional (mu = 1)
    lu: tuple  # scipy.linalg.lu_factor(M)
    z: np.ndarray | None  # M^{-1} e_k, k the head's z rotation row (motor head only)



class MobilityModel(HydroModel):
    """Nonlocal drag from a nodal mobility with a Faxen-coupled head (see the module docstring).

    ``zeta_r``: the spin drag about the tangents; ``weights = (wt_m, wt_p, wl_m, wl_p, edge_mask)``
    (0/1 switches, as :mod:`rodsim.hydro.rft`); the head (a sphere of radius ``head_radius`` at
    ``head_centre``; none when the radius is 0) turns with the frame (``head_spin =
    "co-rotating"``: magnetic and rotation modes) or at its own rate about ``e_z`` (``"motor"``),
    fixed by its torque balance: the fluid's z torque on it is ``motor_torque``
    (eq. TorqueBalancezBioHead with the interaction). ``local``: the RFT on the same nodes whose
    jets are this model's (the preconditioner).

    Subclasses supply :meth:`filament_mobility` and :meth:`filament_velocity` (and, for speed,
    :meth:`mobility_jacobian`; and, collocating elsewhere than at the rod's nodes,
    :meth:`to_nodes`, :meth:`from_nodes`, :meth:`node_weights`).
    """

    jacobian = OPERATOR
    lagging = True
    coarse_transient = True
    CACHE = 3  # geometries kept (IDA alternates between a few states)
    #: ``linearize(product="auto")``: complex-step products for the first this many directions, then the dense
    #: ``d(M x)/dX`` (:meth:`mobility_jacobian`)
    auto_dense = AUTO_DENSE

    def __init__(self, zeta_r: float, weights, head_radius: float = 0.0, head_centre=None,
                 head_spin: str = "co-rotating", motor_torque: float = 0.0, local=None):
        if head_spin not in ("co-rotating", "motor"):
            raise ValueError(f"head_spin must be 'co-rotating' or 'motor', not {head_spin!r}")
        self.zeta_r = float(zeta_r)
        self.weights = tuple(np.asarray(x, dtype=float) for x in weights)
        self.a = float(head_radius)
        self.c = np.zeros(3) if head_centre is None else np.asarray(head_centre, dtype=float)
        self.has_head = self.a > 0.0
        self.head_spin = head_spin
        self.motor = head_spin == "motor" and self.has_head
        self.motor_torque = float(motor_torque)
        self.local = local
        self._cache: list[Geometry] = []
        self.n_assemble = 0
        self.frozen: Geometry | None = None  # lagged mobility (see freeze)

    @classmethod
    def mobility_size(cls, swimmer, N: int) -> int:
        """``n_M`` (:meth:`mobility`): 3 per drag-carrying node (the rod's but its two ghosts), 6 for a head."""
        return 3 * (N - 2) + (6 if swimmer.head_radius > 0.0 else 0)

    # --- what a discretisation supplies ----------------------------------------------------
    def filament_mobility(self, X, active, w):
        """``8 pi`` times the filament's node-node mobility ``(3 na, 3 na)`` over the ``active`` mobility
        nodes (lengths ``w``, :meth:`node_weights`) at rod nodes ``X``: the velocities ``u_i`` from the
        nodal forces ``G_m``; any dtype."""
        raise NotImplementedError

    def filament_velocity(self, X, active, f):
        """``8 pi`` times the filament's flow ``(na, 3)`` at the ``active`` mobility nodes from the nodal
        force densities ``f = G / w`` (n, 3) at rod nodes ``X``; complex-analytic in ``X`` (complex-step
        derivatives)."""
        raise NotImplementedError

    # --- the mobility's nodes (default: the rod's own) -------------------------------------
    def to_nodes(self, A):
        """Rod-node vectors ``A`` (..., N, 3) (positions, velocities) at the mobility's nodes (..., n, 3)."""
        return A

    def from_nodes(self, G):
        """The adjoint of :meth:`to_nodes`: forces at the mobility's nodes (..., n, 3) as generalised forces
        on the rod nodes (..., N, 3) (the same work)."""
        return G

    def node_weights(self, X):
        """The lengths ``w`` (n,) of the mobility's nodes at rod nodes ``X`` (any dtype), ``G = w f``: here the
        Voronoi lengths :func:`node_lengths`; ``active`` are the nodes with ``w > 0``."""
        return node_lengths(X, self.weights)

    def mobility_jacobian(self, X, x, g: Geometry):
        """``d(M x)/dX`` (n_M, 3N) at fixed ``x = [G_active; G_h; L_h]``: by default one
        :meth:`mobility_jvp` per node coordinate (a discretisation may supply a faster form)."""
        n = 3 * len(X)
        return self.mobility_jvp(X, x, g, np.eye(n).reshape(n, len(X), 3)).T

    def mobility_jvp(self, X, x, g: Geometry, dX):
        """``d(M x)`` along each shape direction of ``dX`` (m, N, 3) -> (m, n_M), by complex steps
        through :meth:`node_weights`, :meth:`filament_velocity` and the head's flow."""
        h = 1e-30
        na3 = 3 * len(g.active)
        out = np.empty((len(dX), len(x)))
        G = np.zeros((len(g.w), 3))
        G[g.active] = x[:na3].reshape(-1, 3)
        for k, d in enumerate(dX):
            Xc = X + 1j * h * d
            wc = self.node_weights(Xc)
            f = np.zeros(G.shape, dtype=complex)
            f[g.active] = G[g.active] / wc[g.active][:, None]
            u = self.filament_velocity(Xc, g.active, f)
            if self.has_head:
                Bf, Bt = head_blocks(self.to_nodes(Xc)[g.active], self.c, self.a)
                u = u + np.einsum("nij,j->ni", Bf, x[na3 : na3 + 3]) + np.einsum("nij,j->ni", Bt, x[na3 + 3 :])
                hU = np.einsum("nji,nj->i", Bf, G[g.active])
                hW = np.einsum("nji,nj->i", Bt, G[g.active])
                out[k] = np.concatenate([u.reshape(-1), hU, hW]).imag / h / (8.0 * math.pi)
            else:
                out[k] = u.reshape(-1).imag / h / (8.0 * math.pi)
        return out

    # --- the mobility and its LU, cached per shape --------------------------------------------
    def mobility(self, X, with_head=True):
        """``(M, active, w)``: the non-dimensional mobility (n_M, n_M) at shape ``X`` (any dtype), the
        mobility's nodes carrying drag and their lengths (:meth:`node_weights`); ``with_head=False``: the
        filament alone."""
        w = self.node_weights(X)
        active = np.flatnonzero(np.asarray(w.real) > 0.0)
        na3 = 3 * len(active)
        head = with_head and self.has_head
        nM = na3 + (6 if head else 0)
        M = np.zeros((nM, nM), dtype=X.dtype)
        M[:na3, :na3] = self.filament_mobility(X, active, w)
        if head:
            a = self.a
            Bf, Bt = head_blocks(self.to_nodes(X)[active], self.c, a)
            M[:na3, na3 : na3 + 3] = Bf.reshape(na3, 3)
            M[:na3, na3 + 3 :] = Bt.reshape(na3, 3)
            M[na3 : na3 + 3, :na3] = Bf.transpose(2, 0, 1).reshape(3, na3)
            M[na3 + 3 :, :na3] = Bt.transpose(2, 0, 1).reshape(3, na3)
            M[na3 : na3 + 3, na3 : na3 + 3] = np.eye(3) * (8.0 * math.pi / (6.0 * math.pi * a))
            M[na3 + 3 :, na3 + 3 :] = np.eye(3) * (8.0 * math.pi / (8.0 * math.pi * a**3))
        M /= 8.0 * math.pi
        return M, active, w

    def freeze(self, X=None) -> None:
        """Hold the mobility (and its LU) at shape ``X`` until released (``X = None``).

        While frozen, :meth:`solve` uses it for every shape: the *lagged-mobility* model
        ``F = -M(X_f)^{-1} V(X)``, whose shape dependence is the rigid motion's only
        (:meth:`linearize` then has no ``d(M x)/dX`` term, exactly). The engine freezes it
        inside IDA's callbacks between refreshes (:class:`rodsim.steady.krylov.Lag`); every
        steady state is then polished with the exact, current-shape model.
        """
        self.frozen = None if X is None else self.geometry(X)

    def lag_token(self, X) -> Geometry:
        """The mobility at shape ``X`` (the current shape's, whatever is frozen now), for :meth:`lagged`."""
        held, self.frozen = self.frozen, None
        try:
            return self.geometry(X)
        finally:
            self.frozen = held

    def lagged(self, token: Geometry):
        """Context manager: the model frozen at ``token``'s mobility inside it."""

        @contextlib.contextmanager
        def cm():
            self.frozen = token
            try:
                yield
            finally:
                self.frozen = None

        return cm()

    def geometry(self, X) -> Geometry:
        if self.frozen is not None:
            return self.frozen
        X = np.ascontiguousarray(X, dtype=float)
        key = X.tobytes()
        for g in self._cache:
            if g.key == key:
                return g
        g = self._assemble(X, key)
        self._cache = [g] + self._cache[: self.CACHE - 1]
        return g

    def _assemble(self, X, key) -> Geometry:
        self.n_assemble += 1
        M, active, w = self.mobility(X)
        lu = _deadline.timed("lu", len(M), sla.lu_factor, M, check_finite=False, what="the mobility LU")
        z = None
        if self.motor:
            e = np.zeros(len(M))
            e[-1] = 1.0  # Omega_h,z is the last row
            z = sla.lu_solve(lu, e, check_finite=False)
        return Geometry(key, X, active, w, M, lu, z)

    # --- loads ---------------------------------------------------------------------------
    def _rhs(self, g, X, Xd, V, Omega):
        Vn = self.to_nodes(Xd + _cross(Omega, X) + V)
        v = Vn[g.active].reshape(-1)
        if self.has_head:
            v = np.concatenate([v, V + _cross(Omega, self.c), Omega])
        return v

    def _edges(self, X, thd, Omega):
        e = X[1:] - X[:-1]
        le = np.sqrt(np.sum(e * e, axis=-1))
        t = e / le[:, None]
        T = -self.zeta_r * self.weights[4] * le * (t @ Omega + thd)
        return T, t, le

    def solve(self, X, Xd, thd, V, Omega) -> MobilityLoads:
        """The fluid's loads for node positions ``X``, co-moving rates ``Xd``, ``thd`` and the
        frame's velocity ``V`` (3,) and rotation ``Omega`` (3,): lab velocity ``Xd + Omega x X + V``."""
        X = np.asarray(X, dtype=float)
        V, Omega = np.asarray(V, dtype=float), np.asarray(Omega, dtype=float)
        g = self.geometry(X)
        x = sla.lu_solve(g.lu, self._rhs(g, X, Xd, V, Omega), check_finite=False)
        head_omega = Omega.copy()
        if self.motor:
            # the head's z rotation is unknown; its torque on the fluid is -motor_torque
            wr = (-self.motor_torque - x[-1]) / g.z[-1]
            x = x + wr * g.z
            head_omega[2] += wr
        na3 = 3 * len(g.active)
        Fm = np.zeros((len(g.w), 3))
        Fm[g.active] = -x[:na3].reshape(-1, 3)
        F = self.from_nodes(Fm)
        T, t, _ = self._edges(X, thd, Omega)
        F_fil = F.sum(axis=0)
        T_fil = _cross(X, F).sum(axis=0) + (T[:, None] * t).sum(axis=0)
        if self.has_head:
            Fh, Th = -x[na3 : na3 + 3], -x[na3 + 3 :]
        else:
            Fh, Th = np.zeros(3), np.zeros(3)
        return MobilityLoads(F, T, F_fil, T_fil, Fh, Th, head_omega, x)

    def _isolated_head(self, V, Omega):
        """Force and torque (about its centre) of the isolated head translating with the frame."""
        a = self.a
        return -6.0 * math.pi * a * (V + _cross(Omega, self.c)), -8.0 * math.pi * a**3 * Omega

    def loads3(self, X, Xd, thd, V, Omega):
        """``(F (N, 3), T (N-1,), F_total (3,), T_total (3,))`` with 3-vector ``V``, ``Omega``.

        ``F_total``, ``T_total`` (torque about the origin): what the fluid exerts on the
        swimmer *beyond the isolated head's Stokes drag* (:mod:`rodsim.hydro.head`, which the
        balances add as for RFT): the filament's loads plus the interaction's change of the
        head's. In motor mode the head's torque is balanced by the motor (not in ``T_total``).
        """
        s = self.solve(X, Xd, thd, V, Omega)
        F_tot, T_tot = s.F_fil.copy(), s.T_fil.copy()
        if self.has_head:
            Fi, Ti = self._isolated_head(np.asarray(V, float), np.asarray(Omega, float))
            F_tot += s.F_head - Fi
            T_tot += _cross(self.c, s.F_head - Fi)
            if not self.motor:
                T_tot += s.T_head - Ti
        return s.F, s.T, F_tot, T_tot

    def loads(self, X, Xd, thd, V, Omega):
        """:meth:`loads3` (3-vector ``V``, ``Omega``)."""
        return self.loads3(X, Xd, thd, np.asarray(V, float), np.asarray(Omega, float))

    def jets(self, X, Xd, thd, V, Omega):
        """The local model's jets: the RFT-like Jacobian the engine preconditions with."""
        return self.local.jets(X, Xd, thd, V, Omega)

    def head_rate(self, X, U, omega) -> float:
        """The head's rotation rate about z at the rigid motion ``(U, omega)`` of shape ``X`` (steady: no rates):
        the motor's head turns where its torque balances in the filament's flow."""
        s = self.solve(X, np.zeros_like(X), np.zeros(len(X) - 1), np.array([0.0, 0.0, U]), np.array([0.0, 0.0, omega]))
        return float(s.head_omega[2])

    # --- linearisation -------------------------------------------------------------------
    def linearize(self, X, Xd, thd, V, Omega, product: str = "auto") -> "MobilityLinearization":
        """The exact derivative of :meth:`solve` at this state, as a linear map (:class:`MobilityLinearization`).

        ``product = "dense"`` forms ``d(M x)/dX`` once (:meth:`mobility_jacobian`): every product
        is then a dense mat-vec and one LU solve. ``"complex"``: each product takes one
        complex-step pass instead (:meth:`mobility_jvp`). ``"auto"``: complex passes for the first
        :data:`AUTO_DENSE` products, then dense (IDA uses 5-10 products per Jacobian update,
        Newton-Krylov and the stability pencil many more).
        """
        return MobilityLinearization(self, X, Xd, thd, V, Omega, product)

    # --- rigid resistance ----------------------------------------------------------------
    def resistance(self, X):
        """``(R_filament, R_swimmer)`` (6, 6) non-dimensional, about the origin: the fluid's force and
        torque are ``-R (U, Omega)`` for a rigid motion ``U + Omega x x``. ``R_filament``: the
        filament alone (no head in the fluid); ``R_swimmer``: filament and head moving together.
        Both include the local spin drag about the edge tangents. The mobility's nodes move rigidly
        with the rod's (:meth:`to_nodes` carries rigid motions exactly): the velocities and the torques'
        arms are theirs."""
        X = np.asarray(X, dtype=float)
        T, t, le = self._edges(X, np.zeros(len(X) - 1), np.zeros(3))
        twist = self.zeta_r * np.einsum("j,ja,jb->ab", self.weights[4] * le, t, t)
        Y = self.to_nodes(X)
        out = []
        for with_head in (False, True) if self.has_head else (False,):
            M, active, _ = self.mobility(X, with_head)
            na3 = 3 * len(active)
            Xa = Y[active]
            cols = []
            for k in range(6):
                U, Om = np.zeros(3), np.zeros(3)
                (U if k < 3 else Om)[k % 3] = 1.0
                v = (U + _cross(Om, Xa)).reshape(-1)
                if with_head:
                    v = np.concatenate([v, U + _cross(Om, self.c), Om])
                cols.append(v)
            Gs = _deadline.timed("solve", len(M), sla.solve, M, np.stack(cols, axis=1), nrhs=6, what="the resistance")
            R = np.zeros((6, 6))
            for k in range(6):
                G = Gs[:na3, k].reshape(-1, 3)
                R[:3, k] = G.sum(axis=0)
                R[3:, k] = _cross(Xa, G).sum(axis=0)
                if with_head:
                    R[:3, k] += Gs[na3 : na3 + 3, k]
                    R[3:, k] += _cross(self.c, Gs[na3 : na3 + 3, k]) + Gs[na3 + 3 :, k]
            R[3:, 3:] += twist
            out.append(R)
        if not self.has_head:
            out.append(out[0].copy())
        return out[0], out[1]


class MobilityLinearization(Linearization):
    """``d(loads)`` of a :class:`MobilityModel` at one state, applied to (batches of) directions.

    :meth:`apply` maps ``(dX (m, N, 3), dXd (m, N, 3), dthd (m, N-1), dV (m, 3), dOmega (m, 3))``
    to ``(dF (m, N, 3), dT (m, N-1), dF_total (m, 3), dT_total (m, 3))``, the derivative of
    :meth:`MobilityModel.loads3` (exact: ``dx = M^{-1} (dv - d(M) x)``, with the motor head's rate
    adjusting so that its torque stays fixed). :meth:`apply_z` is the adapter for the z-only
    kinematics (``dU``, ``domega`` scalars per direction, z totals).
    """

    def __init__(self, model: MobilityModel, X, Xd, thd, V, Omega, product="auto"):
        self.model = m = model
        self.X = X = np.array(X, dtype=float)
        self.Xd, self.thd = np.asarray(Xd, float), np.asarray(thd, float)
        self.V, self.Omega = np.asarray(V, float), np.asarray(Omega, float)
        self.g = m.geometry(X)
        self.s = m.solve(X, Xd, thd, V, Omega)
        if product not in ("dense", "complex", "auto"):
            raise ValueError(f"product must be 'dense', 'complex' or 'auto', not {product!r}")
        self.product = product
        self.JM = None
        self.n_complex = 0
        self.lagged = m.frozen is not None  # the lagged mobility does not depend on the shape: d(M x)/dX = 0
        if product == "dense" and not self.lagged:
            self._form_dense()
        _, self.t, self.le = m._edges(X, self.thd, self.Omega)

    def _form_dense(self):
        self.JM = self.model.mobility_jacobian(self.X, self.s.x, self.g)

    def _dMx(self, dX):
        """``d(M x)`` along ``dX`` (m, N, 3) -> (m, n_M)."""
        if self.lagged:
            return np.zeros((len(dX), len(self.s.x)))
        if self.JM is None and self.product != "complex" and (
                self.product == "dense" or self.n_complex + len(dX) > self.model.auto_dense):
            self._form_dense()
        if self.JM is not None:
            return dX.reshape(len(dX), -1) @ self.JM.T
        self.n_complex += len(dX)
        return self.model.mobility_jvp(self.X, self.s.x, self.g, dX)

    def apply(self, dX, dXd, dthd, dV, dOmega, dMx=None):
        """The derivative along a batch of directions (see the class); ``dMx``: ``d(M x)`` along ``dX``
        when the caller has it, else it is formed here."""
        m, g, s = self.model, self.g, self.s
        X, Om = self.X, self.Omega
        dX, dXd = np.asarray(dX, float), np.asarray(dXd, float)
        dthd, dV, dOmega = np.asarray(dthd, float), np.asarray(dV, float), np.asarray(dOmega, float)
        nb = len(dX)
        moved = bool(np.any(dX))
        act = g.active
        # lab velocities of the rod nodes, then at the mobility's active nodes
        dVr = dXd + dV[:, None, :] + _cross_outer(dOmega, X)
        if moved:
            dVr += _cross(Om, dX)
        dv = m.to_nodes(dVr)[:, act].reshape(nb, -1)
        if m.has_head:
            dv = np.concatenate([dv, dV + _cross(dOmega, m.c), dOmega], axis=1)
        if dMx is None:
            dMx = self._dMx(dX) if moved else 0.0
        rhs = dv - dMx
        dx = sla.lu_solve(g.lu, rhs.T, check_finite=False).T
        if m.motor:
            dx = dx - np.outer(dx[:, -1] / g.z[-1], g.z)
        na3 = 3 * len(act)
        dFa = -dx[:, :na3].reshape(nb, -1, 3)
        dFm = np.zeros((nb, len(g.w), 3))
        dFm[:, act] = dFa
        dF = m.from_nodes(dFm)
        # spin drag about the edge tangents: T_j = -zeta_r m_j |e_j| (Omega . t_j + thd_j)
        t, le = self.t, self.le
        Ot = t @ Om + self.thd
        cm = -m.zeta_r * m.weights[4]
        T = s.T
        dT = cm * le * (np.einsum("jc,bc->bj", t, dOmega) + dthd)
        # the totals at the mobility's nodes (positions Y = to_nodes(X)): -sum G_k, -sum Y_k x G_k
        dF_tot = dFa.sum(axis=1)
        dT_tot = -_cross_sum(dFa, m.to_nodes(X)[act])
        if moved:
            de = dX[:, 1:] - dX[:, :-1]
            dle = np.einsum("bjc,jc->bj", de, t)
            dt = (de - dle[..., None] * t) / le[:, None]
            dT += cm * (dle * Ot + le * np.einsum("bjc,c->bj", dt, Om))
            dT_tot += _cross_sum(dX, s.F) + np.einsum("j,bjc->bc", T, dt)
        dT_tot += np.einsum("bj,jc->bc", dT, t)
        if m.has_head:
            dFh, dTh = -dx[:, na3 : na3 + 3], -dx[:, na3 + 3 :]
            dFi = -6.0 * math.pi * m.a * (dV + _cross(dOmega, m.c))
            dF_tot += dFh - dFi
            dT_tot += _cross(m.c, dFh - dFi)
            if not m.motor:
                dT_tot += dTh + 8.0 * math.pi * m.a**3 * dOmega
        return dF, dT, dF_tot, dT_tot

    def _rows_to_rod(self, A):
        """``S^T A``: rows ``A`` (3 na, K) over the mobility's active node coordinates as rows over the rod's 3N
        (:meth:`MobilityModel.from_nodes`, the adjoint of the map ``S`` of :meth:`MobilityModel.to_nodes`)."""
        act, K = self.g.active, A.shape[1]
        B = np.zeros((K, len(self.g.w), 3))
        B[:, act] = A.reshape(len(act), 3, K).transpose(2, 0, 1)
        return self.model.from_nodes(B).reshape(K, -1).T

    def matrices_z(self):
        """The derivative as dense matrices, for the z-only kinematics (``V = U e_z``, ``Omega = omega e_z``).

        Returns a dict: ``F_X``, ``F_Xd`` (3N, 3N), ``F_U``, ``F_w`` (3N,) for the nodal forces;
        ``T_X`` (N-1, 3N), ``T_thd``, ``T_w`` (N-1,) for the edge torques; and the rows ``Fz_*``,
        ``Tz_*`` of :meth:`apply_z`'s totals (``*`` in X, Xd, thd, U, w). Cost: the mobility's
        inverse and one product with ``d(M x)/dX`` (O(n_M^3)), about 60% of
        :meth:`apply` on the identity, whose results these equal (tests/test_sbt_dae.py).
        """
        m, g, s = self.model, self.g, self.s
        X, Om = self.X, self.Omega
        N = len(X)
        act = g.active
        na3 = 3 * len(act)
        nM = len(s.x)
        # columns of the mobility's inverse, with the motor head's rate adjusting (x_k fixed)
        Minv = _deadline.timed("inv", nM, sla.lu_solve, g.lu, np.eye(nM), check_finite=False, what="the inverse")
        if m.motor:
            Minv = Minv - np.outer(g.z, Minv[-1] / g.z[-1])
        # dv/dXd = S (S: the rod nodes to the mobility's active ones, to_nodes); dv/dX = S (Omega x .) - d(M x)/dX
        KX = np.zeros((nM, 3 * N))
        if not self.lagged:
            if self.JM is None:
                self._form_dense()
            KX -= self.JM
        units = np.eye(3 * N).reshape(3 * N, N, 3)
        KX[:na3] += m.to_nodes(_cross(Om, units))[:, act].reshape(3 * N, na3).T
        ez = np.array([0.0, 0.0, 1.0])
        vU = np.concatenate([m.to_nodes(np.tile(ez, (N, 1)))[act].ravel()] + ([ez, np.zeros(3)] if m.has_head else []))
        vw = np.concatenate([m.to_nodes(_cross(ez, X))[act].ravel()] + ([_cross(ez, m.c), ez] if m.has_head else []))
        dxX = _deadline.timed("gemm", nM, np.matmul, Minv, KX, nrhs=3 * N, what="the dense Jacobian")  # (nM, 3N)
        dxU, dxw = Minv @ vU, Minv @ vw
        out = {}
        F_X = self._rows_to_rod(-dxX[:na3])
        F_Xd = self._rows_to_rod(self._rows_to_rod(-Minv[:na3, :na3].T).T)
        F_U, F_w = self._rows_to_rod(-dxU[:na3, None])[:, 0], self._rows_to_rod(-dxw[:na3, None])[:, 0]
        out.update(F_X=F_X, F_Xd=F_Xd, F_U=F_U, F_w=F_w)
        # spin drag about the edge tangents (local)
        t, le = self.t, self.le
        cm = -m.zeta_r * m.weights[4]
        Ot = t @ Om + self.thd
        gj = cm[:, None] * (t * Ot[:, None] + (Om[None, :] - t * (t @ Om)[:, None]))  # dT_j / d e_j
        T_X = np.zeros((N - 1, 3 * N))
        j = np.arange(N - 1)
        for c in range(3):
            T_X[j, 3 * (j + 1) + c] += gj[:, c]
            T_X[j, 3 * j + c] -= gj[:, c]
        out.update(T_X=T_X, T_thd=cm * le, T_w=cm * le * t[:, 2])
        # z totals (as apply_z): Fz = sum F_z + F_head,z + 6 pi a U; Tz = sum (X x F)_z + sum T t_z [+ head]
        zr = np.arange(N) * 3 + 2
        xr, yr = zr - 2, zr - 1
        F = s.F
        out["Fz_X"] = F_X[zr].sum(axis=0)
        out["Fz_Xd"] = F_Xd[zr].sum(axis=0)
        out["Fz_thd"] = np.zeros(N - 1)
        out["Fz_U"] = F_U[zr].sum()
        out["Fz_w"] = F_w[zr].sum()
        # (X x F)_z = X_x F_y - X_y F_x
        def tz(Fmat):
            return X[:, 0] @ Fmat[yr] - X[:, 1] @ Fmat[xr]

        Tz_X = tz(F_X)
        Tz_X[xr] += F[:, 1]
        Tz_X[yr] -= F[:, 0]
        # d(t_z) / d e_j = (e_z - t t_z) / le
        dtz = (ez[None, :] - t * t[:, 2:3]) / le[:, None]
        Tz_X += t[:, 2] @ T_X
        for c in range(3):
            Tz_X[3 * (j + 1) + c] += s.T * dtz[:, c]
            Tz_X[3 * j + c] -= s.T * dtz[:, c]
        out["Tz_X"] = Tz_X
        out["Tz_Xd"] = tz(F_Xd)
        out["Tz_thd"] = cm * le * t[:, 2]
        out["Tz_U"] = tz(F_U[:, None])[0]
        out["Tz_w"] = tz(F_w[:, None])[0] + float(np.sum(cm * le * t[:, 2] ** 2))
        if m.has_head:
            ih = na3 + 2
            out["Fz_X"] = out["Fz_X"] - dxX[ih]
            Fz_Xd_h = self._rows_to_rod(Minv[ih, :na3, None])[:, 0]
            out["Fz_Xd"] = out["Fz_Xd"] - Fz_Xd_h
            out["Fz_U"] += -dxU[ih] + 6.0 * math.pi * m.a
            out["Fz_w"] += -dxw[ih]
            if not m.motor:
                it = na3 + 5
                out["Tz_X"] = out["Tz_X"] - dxX[it]
                Tz_Xd_h = self._rows_to_rod(Minv[it, :na3, None])[:, 0]
                out["Tz_Xd"] = out["Tz_Xd"] - Tz_Xd_h
                out["Tz_U"] += -dxU[it]
                out["Tz_w"] += -dxw[it] + 8.0 * math.pi * m.a**3
        return out
