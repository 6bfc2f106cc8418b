"""The discrete rod's layout: where the nodes sit, which points are reported, which cells drag.

Non-dimensional (lengths in units of ``L``). Clamp: the clamped edge (nodes 0 and 1, and its
twist) is centred on ``s = 0``, node ``k`` at ``s_k = (k - 1/2) h``: node 0 is a ghost inside the
head. Clamping an edge ``[0, h]`` instead makes the rod behave as if clamped at ``s = h/2``, and end
deflections converge at first order. Free end, likewise centred (``free_end = "centred"``): ``h = L/(N
- 2)``, the last edge ``[L - h/2, L + h/2]`` is centred on ``s = L`` and its outer node ``N-1`` is a
ghost without drag (algebraic: its balance has no rate), so every drag cell is a full midpoint cell
``[(k-1) h, k h]`` and the scheme is symmetric at both ends: the error expansion has even powers of
``h`` only (``h^2, h^4, ...``), which Richardson extrapolation (:mod:`rodsim.steady.extrapolate`)
needs. A last node at ``s = L`` with the half cell ``[L - h/2, L]`` (``free_end = "node"``, the former
layout) adds ``h^3`` terms.

The reported points are the clamp point ``s = 0``, the nodes inside and the free end ``s = L``.
Drag weights ``(wt_m, wt_p, wl_m, wl_p, edge_mask)`` (as :mod:`rodsim.hydro.rft`): the ghost
carries none, node 1's Voronoi cell is ``[0, h]``, only the half ``s > 0`` of the clamped edge (and,
centred, the half ``s < L`` of the last edge) spins in the fluid.

One layout for the DAE (:class:`rodsim.swimmer.SwimmerDAE`) and for the theory's discrete
resistance (:func:`rodsim.theory.resistance.discrete_resistance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..helix import bishop_frames, centreline, frenet_frame

__all__ = ["Layout", "layout"]


@dataclass(frozen=True)
class Layout:
    """Nodes and weights of the discrete rod (non-dimensional; see the module docstring).

    ``x`` (N, 3) the reference nodes, ``s`` the reported points' arclengths, ``x_clamp`` (1, 3) the
    clamp point, ``x_end`` (3,) the free end ``r0(L)``, ``mid_ref`` (3,) the reference midpoint of
    the last edge, ``d1`` (3,) the material director at the clamp, ``weights`` the drag weights, ``tbar``,
    ``ubar`` (N-1, 3) the reference polyline's tangents and space-parallel directors (Bishop frames from
    ``d1``: :func:`rodsim.helix.bishop_frames`, the rod's reference frames, :mod:`rodsim.rod.reference`).
    """

    N: int
    h: float
    centred_end: bool
    x: np.ndarray
    s: np.ndarray
    x_clamp: np.ndarray
    x_end: np.ndarray
    mid_ref: np.ndarray
    d1: np.ndarray
    weights: tuple
    tbar: np.ndarray | None = None
    ubar: np.ndarray | None = None


def layout(N: int, R0: float, Lam: float, handedness: int, pitch: float, alpha: float, *,
           free_end: str = "centred", phase: float = 0.0) -> Layout:
    """The layout of ``N`` nodes on the helix of radius ``R0``, contour wavelength ``Lam``, pitch
    ``pitch`` (lengths over ``L``), angle ``alpha`` and ``handedness``; ``phase`` (rad) turns the
    helix about its axis, ``r0 -> R_z(phase) r0``."""
    geo = (R0, Lam, handedness, pitch)
    centred_end = free_end != "node"
    h = 1.0 / (N - 2.0) if centred_end else 1.0 / (N - 1.5)
    s_rod = (np.arange(N) - 0.5) * h
    if not centred_end:
        s_rod[-1] = 1.0
    # the helix's points (nodes, clamp, free end) and the clamp's director, then turned by the phase
    x, x_clamp, x_end = centreline(s_rod, *geo), centreline(np.zeros(1), *geo), centreline(np.ones(1), *geo)
    d1, _, _ = frenet_frame(np.zeros(1), alpha, Lam, handedness)
    if phase != 0.0:
        c, sn = math.cos(phase), math.sin(phase)
        RzT = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]]).T
        x, x_clamp, x_end, d1 = x @ RzT, x_clamp @ RzT, x_end @ RzT, d1 @ RzT
    s = np.concatenate([[0.0], s_rod[1:-1], [1.0]]) if centred_end else np.concatenate([[0.0], s_rod[1:]])
    wt_m, wt_p = np.ones(N), np.ones(N)
    wt_m[0], wt_p[-1] = 0.0, 0.0
    wl_m, wl_p = wt_m.copy(), wt_p.copy()
    wl_p[0] = 0.0
    edge_mask = np.ones(N - 1)
    edge_mask[0] = 0.5
    if centred_end:
        wl_m[-1] = 0.0
        edge_mask[-1] = 0.5
    tbar, ubar = bishop_frames(x, d1[0])
    return Layout(N=N, h=h, centred_end=centred_end, x=x, s=s, x_clamp=x_clamp, x_end=x_end[0],
                  mid_ref=0.5 * (x[-2] + x[-1]), d1=d1[0], weights=(wt_m, wt_p, wl_m, wl_p, edge_mask), tbar=tbar,
                  ubar=ubar)
