"""Discrete elastic rod: bending, twisting and stretching energies.

Degrees of freedom: node positions ``x_i`` (N) and one twist angle
``theta_j`` per edge (N-1), the angle of the material frame about the edge
tangent relative to a reference director ``u_j``. The reference director is
the minimal rotation (parallel transport) of the reference helix's director
``ubar_j`` from the reference tangent ``tbar_j`` to the current tangent
``t_j``: a local function of one edge, so every energy is a sum of stencils
of at most three nodes and two edges (Bergou et al. 2008; Jawed, Novelia &
O'Reilly's primer, with this choice of reference frame). The directors
``ubar_j`` are space-parallel transported along the reference helix, so the
reference twist there is zero and ``theta = 0`` is the stress-free state.

Per interior node ``i`` (edges ``a = i-1``, ``b = i``)::

    kb    = 2 t_a x t_b / (1 + t_a . t_b)                 curvature binormal
    kappa1 = (m2_a + m2_b)/2 . kb,  kappa2 = -(m1_a + m1_b)/2 . kb
    tau    = theta_b - theta_a + m_ref                     m_ref: angle from P(t_a->t_b) u_a to u_b
    E_i   = EI [(kappa1 - kbar1)^2 + (kappa2 - kbar2)^2] / (2 lbar_i) + GJ (tau - taubar)^2 / (2 lbar_i)

and per edge ``E_j = EA (|e_j|/ebar_j - 1)^2 ebar_j / 2``. The natural
``kbar1, kbar2, taubar`` are those of the *discrete* reference helix,
computed by the same formula (:mod:`rodsim.rod.reference`), so the reference carries no elastic force.
Gradients are closed-form and Hessians their complex-step Jacobians
(:mod:`rodsim.rod.analytic`, the fast path); :func:`gradient_jet` and
:func:`hessian_triplets_jet` derive both by forward-mode jets
(:mod:`rodsim.rod.jet`) from the energy itself and are the reference the
fast path is tested against.
"""

from __future__ import annotations

import numpy as np

from . import analytic as AN
from .. import kernels
from ..helix import transport
from . import jet as J
from .reference import RodReference, make_reference  # noqa: F401 - the rod's reference, named here too

__all__ = [
    "RodReference", "make_reference", "bend_twist_strains", "edge_strains", "energy",
    "gradient", "hessian_triplets", "gradient_jet", "hessian_triplets_jet", "couple_gradient", "couple_forces",
    "couple_force_jets", "forces", "force_jets", "reference_spin", "rate_differences", "spin_jets", "spin_linearization", "N_SPIN",
]


def _unit(e):
    n = J.sqrt(J.dot(e, e))
    inv = 1.0 / n
    return tuple(e[m] * inv for m in range(3)), n


def _frame(t, tbar, ubar, theta):
    u = transport(tbar, t, ubar)
    v = J.cross(t, u)
    c, s = J.cos(theta), J.sin(theta)
    m1 = tuple(c * u[m] + s * v[m] for m in range(3))
    m2 = tuple(c * v[m] - s * u[m] for m in range(3))
    return u, m1, m2


def _cols(a):
    return (a[:, 0], a[:, 1], a[:, 2])


def bend_twist_strains(xa, xb, xc, tha, thb, tbar_a, ubar_a, tbar_b, ubar_b):
    """Material curvatures ``kappa1, kappa2`` and twist ``tau`` at interior nodes.

    Arguments are tuples of 3 components (arrays or Jets) for points and the
    reference data, arrays or Jets for the angles.
    """
    return edge_strains(J.vsub(xb, xa), J.vsub(xc, xb), tha, thb, tbar_a, ubar_a, tbar_b, ubar_b)


def edge_strains(ea, eb, tha, thb, tbar_a, ubar_a, tbar_b, ubar_b):
    """:func:`bend_twist_strains` from the two edge vectors ``ea``, ``eb`` of each stencil."""
    ta, _ = _unit(ea)
    tb, _ = _unit(eb)
    ua, m1a, m2a = _frame(ta, tbar_a, ubar_a, tha)
    ub, m1b, m2b = _frame(tb, tbar_b, ubar_b, thb)
    den = 1.0 + J.dot(ta, tb)
    kb = J.cross(ta, tb)
    kb = tuple(2.0 * kb[m] / den for m in range(3))
    k1 = 0.5 * J.dot(J.vadd(m2a, m2b), kb)
    k2 = -0.5 * J.dot(J.vadd(m1a, m1b), kb)
    w = transport(ta, tb, ua)
    mref = J.atan2(J.dot(J.cross(w, ub), tb), J.dot(w, ub))
    tau = thb - tha + mref
    return k1, k2, tau


def _stencil_vars(dX, th):
    """Local variables of every stencil: bend-twist (N-2, 11) and stretch (N-1, 6)."""
    bt = np.concatenate([dX[:-2], dX[1:-1], dX[2:], th[:-1, None], th[1:, None]], axis=1)
    st = np.concatenate([dX[:-1], dX[1:]], axis=1)
    return bt, st


def _bend_twist_energy(ref: RodReference, dX, th, second):
    """Stencil energies with their local derivatives (11 local variables)."""
    v = J.seed(_stencil_vars(dX, th)[0], 11, second)
    # edges as reference edge + change of displacement: no cancellation of
    # O(|x|) coordinates, which would swamp the O(P) deformation of a stiff rod
    e0 = np.diff(ref.x, axis=0)
    ea = tuple(v[3 + m] - v[m] + e0[:-1, m] for m in range(3))
    eb = tuple(v[6 + m] - v[3 + m] + e0[1:, m] for m in range(3))
    k1, k2, tau = edge_strains(
        ea, eb, v[9], v[10],
        _cols(ref.tbar[:-1]), _cols(ref.ubar[:-1]), _cols(ref.tbar[1:]), _cols(ref.ubar[1:]),
    )
    d1, d2, d3 = k1 - ref.kbar1, k2 - ref.kbar2, tau - ref.taubar
    w = 0.5 / ref.lbar
    return (d1 * d1 + d2 * d2) * (ref.EI * w) + (d3 * d3) * (ref.GJ * w)


def _stretch_energy(ref: RodReference, dX, second):
    v = J.seed(np.concatenate([dX[:-1], dX[1:]], axis=1), 6, second)
    e0 = np.diff(ref.x, axis=0)
    de = (v[3] - v[0], v[4] - v[1], v[5] - v[2])
    # strain from |e|^2 - |ebar|^2 = 2 ebar.de + de.de, free of the cancellation in
    # |e| - |ebar|: with EA/EI ~ (L/r)^2 that round-off would dominate the forces
    D = 2.0 * J.dot(_cols(e0), de) + J.dot(de, de)
    n = J.sqrt(D + ref.ebar**2)
    d = D / (ref.ebar * (n + ref.ebar))
    return (d * d) * (0.5 * ref.EA * ref.ebar)


_INDEX_MAPS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _index_maps(N: int):
    """Full-vector indices of the local variables: positions ``3 i + c``, angles ``3 N + j`` (cached per N)."""
    if N not in _INDEX_MAPS:
        _INDEX_MAPS[N] = _make_index_maps(N)
    return _INDEX_MAPS[N]


def _make_index_maps(N: int):
    i = np.arange(1, N - 1)
    bt = np.concatenate(
        [3 * (i - 1)[:, None] + np.arange(3), 3 * i[:, None] + np.arange(3), 3 * (i + 1)[:, None] + np.arange(3),
         (3 * N + i - 1)[:, None], (3 * N + i)[:, None]],
        axis=1,
    )
    j = np.arange(N - 1)
    st = np.concatenate([3 * j[:, None] + np.arange(3), 3 * (j + 1)[:, None] + np.arange(3)], axis=1)
    return bt, st


def energy(ref: RodReference, dX: np.ndarray, th: np.ndarray) -> float:
    """Total elastic energy at displacement ``dX`` (N, 3) from the reference and twists ``th`` (N-1)."""
    eb = _bend_twist_energy(ref, dX, th, False)
    es = _stretch_energy(ref, dX, False)
    return float(np.sum(eb.v) + np.sum(es.v))


def gradient(ref: RodReference, dX: np.ndarray, th: np.ndarray) -> np.ndarray:
    """``dE/d(x, theta)`` as a full vector ``[x_0, ..., x_{N-1}, theta_0, ...]`` of length ``4N - 1``.

    Closed-form stencil gradients (:mod:`rodsim.rod.analytic`; compiled: :mod:`rodsim.kernels.rod`,
    ``RODSIM_KERNELS``); :func:`gradient_jet` is the jet reference they are tested against.
    """
    if kernels.compiled():
        from ..kernels import rod as K

        return K.gradient(np.ascontiguousarray(dX, dtype=float), np.ascontiguousarray(th, dtype=float),
                          *ref.kernel_args)
    N = dX.shape[0]
    bt, st = _index_maps(N)
    vb, vs = _stencil_vars(dX, th)
    g = np.bincount(bt.ravel(), weights=AN.bend_twist_grad(ref, vb).ravel(), minlength=4 * N - 1)
    g += np.bincount(st.ravel(), weights=AN.stretch_grad(ref, vs).ravel(), minlength=4 * N - 1)
    return g


def hessian_triplets(ref: RodReference, dX: np.ndarray, th: np.ndarray):
    """Gradient (full vector) and Hessian triplets ``(rows, cols, vals)`` in full indexing.

    The Hessian is the complex-step Jacobian of the closed-form gradient
    (exact to round-off); :func:`hessian_triplets_jet` is the jet reference.
    The triplet order depends only on ``N``, so a fixed slot map can scatter
    ``vals`` into a sparse matrix. Compiled (``RODSIM_KERNELS``): :func:`rodsim.kernels.rod.hessian`.
    """
    N = dX.shape[0]
    if kernels.compiled():
        from ..kernels import rod as K

        g, vals = K.hessian(np.ascontiguousarray(dX, dtype=float), np.ascontiguousarray(th, dtype=float),
                            *ref.kernel_args)
        rows, cols = triplet_index(N)
        return g, rows, cols, vals
    bt, st = _index_maps(N)
    vb, vs = _stencil_vars(dX, th)
    gb, Hb = AN.complex_step_hessian(AN.bend_twist_grad, ref, vb)
    gs, Hs = AN.complex_step_hessian(AN.stretch_grad, ref, vs)
    g = np.bincount(bt.ravel(), weights=gb.ravel(), minlength=4 * N - 1)
    g += np.bincount(st.ravel(), weights=gs.ravel(), minlength=4 * N - 1)
    rows, cols = triplet_index(N)
    return g, rows, cols, np.concatenate([Hb.ravel(), Hs.ravel()])


_TRIPLETS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def triplet_index(N: int):
    """``(rows, cols)`` of :func:`hessian_triplets`'s values in full indexing (cached per ``N``)."""
    if N not in _TRIPLETS:
        bt, st = _index_maps(N)
        rows = np.concatenate([np.repeat(bt, 11, axis=1).ravel(), np.repeat(st, 6, axis=1).ravel()])
        cols = np.concatenate([np.tile(bt, (1, 11)).ravel(), np.tile(st, (1, 6)).ravel()])
        _TRIPLETS[N] = (rows, cols)
    return _TRIPLETS[N]


def gradient_jet(ref: RodReference, dX: np.ndarray, th: np.ndarray) -> np.ndarray:
    """The jet reference for :func:`gradient` (same energy, first-order forward-mode derivatives)."""
    N = dX.shape[0]
    bt, st = _index_maps(N)
    eb = _bend_twist_energy(ref, dX, th, False)
    es = _stretch_energy(ref, dX, False)
    g = np.bincount(bt.ravel(), weights=eb.g.ravel(), minlength=4 * N - 1)
    g += np.bincount(st.ravel(), weights=es.g.ravel(), minlength=4 * N - 1)
    return g


def hessian_triplets_jet(ref: RodReference, dX: np.ndarray, th: np.ndarray):
    """The jet reference for :func:`hessian_triplets` (same triplet order)."""
    N = dX.shape[0]
    bt, st = _index_maps(N)
    eb = _bend_twist_energy(ref, dX, th, True)
    es = _stretch_energy(ref, dX, True)
    g = np.bincount(bt.ravel(), weights=eb.g.ravel(), minlength=4 * N - 1)
    g += np.bincount(st.ravel(), weights=es.g.ravel(), minlength=4 * N - 1)
    rows = np.concatenate([np.repeat(bt, 11, axis=1).ravel(), np.repeat(st, 6, axis=1).ravel()])
    cols = np.concatenate([np.tile(bt, (1, 11)).ravel(), np.tile(st, (1, 6)).ravel()])
    vals = np.concatenate([eb.H.ravel(), es.H.ravel()])
    return g, rows, cols, vals


def couple_gradient(tbar, e):
    """``G_j``: the spin of edge ``j``'s reference director per unit displacement of its end node.

    The reference director ``u_j`` is the parallel transport of ``ubar_j`` from ``tbar_j`` to
    the current tangent ``t_j`` (a function of ``t_j`` alone, not of its history), so a change
    ``dt`` of the tangent turns it about ``t_j`` by ``d psi = -(tbar x t) . dt / (1 + tbar . t)``
    (the holonomy of the transport; zero at the reference). A couple ``T_j`` about ``t_j`` (the
    viscous torque about the tangent, eq. RFT's companion) therefore does work ``T_j (d theta_j +
    d psi_j)`` on the rod's variables: on ``theta_j`` and, through ``psi_j``, on the edge's two
    nodes, ``+T_j G_j`` on node ``j + 1`` and ``-T_j G_j`` on node ``j`` with
    ``G_j = -(tbar_j x t_j) / ((1 + tbar_j . t_j) |e_j|)`` (``G_j`` is normal to ``t_j``, so
    ``dt = (I - t t) de / |e|`` needs no projection). Without these forces the steady state of
    the discrete rod converged to a continuum whose couples are not about the tangent alone:
    ``delta z(L)`` off by 0.5-5e-5 relative, in proportion to ``zeta_r`` (docs/stiff_limit.md).
    The same ``G_j`` gives the director's spin under a shape change, ``psi_dot_j = G_j . (xdot_{j+1} -
    xdot_j)`` (:func:`reference_spin`, eq. psi_dot of :mod:`rodsim.hydro.rft`), which the twist drag's rate
    includes: the couple's power ``T_j (thetadot_j + psi_dot_j)`` is then the work rate of its forces on
    ``theta_j`` and on the two nodes, and the DAE is the same in every gauge (:mod:`rodsim.rod.gauge`).

    ``tbar``: 3-tuple of arrays; ``e``: the current edge vectors, 3-tuple of arrays (real or
    complex, any leading shape broadcasting with ``tbar``) or :class:`rodsim.rod.jet.Jet`.
    Returns ``G`` as a 3-tuple.
    """
    n = J.sqrt(J.dot(e, e))
    inv = 1.0 / n
    t = tuple(e[m] * inv for m in range(3))
    c = J.cross(tbar, t)
    k = -1.0 / ((1.0 + J.dot(tbar, t)) * n)
    return tuple(c[m] * k for m in range(3))


def _current_edges(ref: RodReference, dX):
    """The current edge vectors as reference edge plus the change of displacement (3-tuple; no cancellation)."""
    e0 = np.diff(ref.x, axis=0)
    de = dX[..., 1:, :] - dX[..., :-1, :]
    return tuple(e0[:, m] + de[..., m] for m in range(3))


def rate_differences(Xd: np.ndarray, ghost_end: bool = False) -> np.ndarray:
    """``w_j = xdot_{j+1} - xdot_j`` (N-1, 3), the rates ``psi_dot`` reads (:func:`reference_spin`). ``ghost_end``:
    the last node is a drag-free ghost (the centred free end, :mod:`rodsim.rod.layout`), algebraic in the DAE, whose
    rate must not enter the residual: the last edge takes its neighbour's ``w``, i.e. the ghost's rate extrapolated
    linearly, ``xdot_{N-1} ~ 2 xdot_{N-2} - xdot_{N-3}`` (``O(h^2)`` on a smooth rod). (With the ghost's own rate, its
    balance gained a rank-one rate term ``zeta_r |e| G G^T`` of the size of the twist drag, a fast mode of the ghost
    that IDA could not control: measured, the held helix at P = 18069 failed its error test at ``h = 1.5e-9``
    after a far jump to 0.39 L, and at once with the ghost in the error test.) A leading batch axis on ``Xd``
    ((m, N, 3)) is allowed."""
    w = Xd[..., 1:, :] - Xd[..., :-1, :]
    if ghost_end and w.shape[-2] > 1:
        w[..., -1, :] = w[..., -2, :]
    return w


def reference_spin(ref: RodReference, dX: np.ndarray, Xd: np.ndarray, ghost_end: bool = False) -> np.ndarray:
    """``psi_dot_j = G_j . (xdot_{j+1} - xdot_j)`` (N-1,): the reference director's spin about ``t_j``
    (eq. ``psi_dot`` of :mod:`rodsim.hydro.rft`; ``G_j`` :func:`couple_gradient`) at displacement ``dX``
    and node rates ``Xd`` (N, 3); ``ghost_end``: :func:`rate_differences`. The material frame spins at
    ``Omega . t_j + thetadot_j + psi_dot_j``. Compiled (``RODSIM_KERNELS``): :func:`rodsim.kernels.couple.spin`."""
    if np.isrealobj(dX) and np.isrealobj(Xd) and kernels.compiled():
        from ..kernels import couple as K

        return K.spin(ref.kernel_args[0], ref.tbar, np.ascontiguousarray(dX, dtype=float),
                      np.ascontiguousarray(Xd, dtype=float), bool(ghost_end))
    G = couple_gradient(_cols(ref.tbar), _current_edges(ref, dX))
    w = rate_differences(Xd, ghost_end)
    return G[0] * w[:, 0] + G[1] * w[:, 1] + G[2] * w[:, 2]


#: the DAE's edge stencil: the drag jets' ``x_j, x_{j+1}, thetadot_j, Omega`` (:data:`rodsim.hydro.rft.N_EDGE`)
#: and the node rates ``xdot_j, xdot_{j+1}`` the reference spin adds (:func:`spin_jets`)
N_SPIN = 16


def spin_jets(ref: RodReference, dX: np.ndarray, Xd: np.ndarray, jets, ghost_end: bool = False) -> tuple:
    """Edge jets over ``x_j, x_{j+1}, s_j, Omega`` (10 columns, ``s_j`` the spin rate beyond ``Omega . t_j`` that
    the drag model takes) as jets over the DAE's edge stencil ``x_j, x_{j+1}, thetadot_j, Omega, xdot_j,
    xdot_{j+1}`` (:data:`N_SPIN` columns; ``ghost_end``: the last edge's two rate columns are those of nodes
    ``N-3, N-2``, :func:`rate_differences`), by the chain rule through ``s_j = thetadot_j + psi_dot_j``
    (:func:`reference_spin`): ``d/dxdot_{j+1} = G_j d/ds = -d/dxdot_j``, and ``d/dx_{j+1} += (dG_j/de)^T
    (xdot_{j+1} - xdot_j) d/ds = -d/dx_j``. Compiled (``RODSIM_KERNELS``): :func:`rodsim.kernels.couple.spin_jets`."""
    n = len(ref.x) - 1
    if (len(jets) == 4 and all(j.H is None and np.isrealobj(j.g) for j in jets) and np.isrealobj(dX)
            and kernels.compiled()):
        from ..kernels import couple as K

        f = np.ascontiguousarray
        Tg, Sg = K.spin_jets(ref.kernel_args[0], ref.tbar, f(dX, dtype=float), f(Xd, dtype=float),
                             f(jets[0].g, dtype=float), f(np.stack([j.g for j in jets[1:]]), dtype=float),
                             bool(ghost_end))
        return (J.Jet(jets[0].v, Tg),) + tuple(J.Jet(jets[1 + m].v, Sg[m]) for m in range(3))
    Gv, dpsi = spin_linearization(ref, dX, Xd, ghost_end)
    out = []
    for jt in jets:
        g = np.zeros((n, N_SPIN))
        g[:, :10] = jt.g
        s = jt.g[:, 6:7]
        g[:, 0:3] -= s * dpsi
        g[:, 3:6] += s * dpsi
        g[:, 10:13] = -s * Gv
        g[:, 13:16] = s * Gv
        out.append(J.Jet(jt.v, g))
    return tuple(out)


def spin_linearization(ref: RodReference, dX: np.ndarray, Xd: np.ndarray, ghost_end: bool = False):
    """``(G, D)`` (N-1, 3) each: ``psi_dot_j`` (:func:`reference_spin`) changes by ``G_j . dw_j + D_j . (dx_{j+1} -
    dx_j)``, ``dw`` the change of :func:`rate_differences`, ``D_j = (dG_j/de)^T w_j`` (forward-mode jets)."""
    w = rate_differences(Xd, ghost_end)
    v = J.seed(np.concatenate([_current_edges(ref, dX)[m][:, None] for m in range(3)], axis=1), 3, False)
    G = couple_gradient(_cols(ref.tbar), (v[0], v[1], v[2]))
    Gv = np.stack([G[m].v for m in range(3)], axis=1)
    return Gv, sum(G[m].g * w[:, m : m + 1] for m in range(3))


def couple_forces(ref: RodReference, dX: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Generalised forces (N, 3) on the nodes of couples ``T`` (N-1,) about the edge tangents
    (:func:`couple_gradient`) at displacement ``dX`` (N, 3) from the reference; a leading batch
    axis on ``dX`` and ``T`` ((m, N, 3), (m, N-1)) is allowed, and complex values (complex steps).
    Compiled (``RODSIM_KERNELS``; real, unbatched): :func:`rodsim.kernels.couple.forces`."""
    dX = np.asarray(dX)
    T = np.asarray(T)
    if dX.ndim == 2 and np.isrealobj(dX) and np.isrealobj(T) and kernels.compiled():
        from ..kernels import couple as K

        return K.forces(ref.kernel_args[0], ref.tbar, np.ascontiguousarray(dX, dtype=float),
                        np.ascontiguousarray(T, dtype=float))
    G = couple_gradient(_cols(ref.tbar), _current_edges(ref, dX))
    Q = np.zeros(np.broadcast_shapes(dX.shape, T.shape[:-1] + (T.shape[-1] + 1, 3)), dtype=np.result_type(dX, T))
    c = np.stack([T * G[m] for m in range(3)], axis=-1)
    Q[..., 1:, :] += c
    Q[..., :-1, :] -= c
    return Q


def couple_force_jets(ref: RodReference, dX: np.ndarray, T) -> tuple:
    """The couples' force on node ``j + 1`` of each edge, ``T_j G_j`` (:func:`couple_gradient`), as
    :class:`~rodsim.rod.jet.Jet` over the edge stencil's variables (``x_j, x_{j+1}, ...``: the drag jet
    ``T``'s, :data:`N_SPIN` of them in the DAE's Jacobian, :func:`spin_jets`) at displacement ``dX`` (N, 3); node ``j``
    takes the negative. A 3-tuple. Compiled (``RODSIM_KERNELS``): :func:`rodsim.kernels.couple.force_jets`."""
    if T.H is None and np.isrealobj(T.g) and kernels.compiled():
        from ..kernels import couple as K

        v, g = K.force_jets(ref.kernel_args[0], ref.tbar, np.ascontiguousarray(dX, dtype=float),
                            np.ascontiguousarray(T.v, dtype=float), np.ascontiguousarray(T.g, dtype=float))
        return tuple(J.Jet(np.ascontiguousarray(v[:, m]), g[m]) for m in range(3))
    n = len(ref.x) - 1
    e0 = np.diff(ref.x, axis=0)
    de = np.diff(dX, axis=0)
    k = T.g.shape[1]
    v = J.seed(np.concatenate([np.zeros((n, 3)), de + e0, np.zeros((n, k - 6))], axis=1), k, False)
    # e = x_{j+1} - x_j: seeded as (0, e) so that d/dx_{j+1} = +1; d/dx_j = -1 follows below
    G = couple_gradient(_cols(ref.tbar), (v[3], v[4], v[5]))
    out = []
    for m in range(3):
        g = G[m].g.copy()
        g[:, 0:3] = -g[:, 3:6]
        out.append(T * J.Jet(G[m].v, g))
    return tuple(out)


def forces(ref: RodReference, dX: np.ndarray, th: np.ndarray, T: np.ndarray):
    """The rod's part of one residual at displacement ``dX`` (N, 3) and twists ``th`` (N-1): the energy's
    gradient (:func:`gradient`, a full vector) and the nodal forces of the couples ``T`` (N-1,) about the edge
    tangents (:func:`couple_forces`, (N, 3)), ``(g, Q)``: one call per residual."""
    g = gradient(ref, dX, th)
    if np.isrealobj(dX) and np.isrealobj(T) and kernels.compiled():
        from ..kernels import couple as KC

        return g, KC.forces(ref.kernel_args[0], ref.tbar, np.ascontiguousarray(dX, dtype=float),
                            np.ascontiguousarray(T, dtype=float))
    return g, couple_forces(ref, dX, T)


def force_jets(ref: RodReference, dX: np.ndarray, th: np.ndarray, T):
    """The rod's part of one Jacobian: the Hessian values (:func:`hessian_triplets`' ``vals``, its triplet
    order) and the couples' force jets over the drag stencils' variables (:func:`couple_force_jets`, for the
    drag jet ``T``), ``(vals, Qb)``: one call per Jacobian."""
    vals = hessian_triplets(ref, dX, th)[3]
    if T.H is None and np.isrealobj(T.g) and kernels.compiled():
        from ..kernels import couple as KC

        v, g = KC.force_jets(ref.kernel_args[0], ref.tbar, np.ascontiguousarray(dX, dtype=float),
                             np.ascontiguousarray(T.v, dtype=float), np.ascontiguousarray(T.g, dtype=float))
        return vals, tuple(J.Jet(np.ascontiguousarray(v[:, m]), g[m]) for m in range(3))
    return vals, couple_force_jets(ref, dX, T)
