"""Newton-Krylov for a fixed point ``P(x) = x`` of a map whose slowest multipliers lie near one (docs/attractor.md 2.10).

Newton on ``G(x) = P(x) - x`` does not care how slowly iterating ``P`` converges: its steps are solved by GMRES,
whose products ``(M - I) v`` (``M = dP/dx``) cost one evaluation of ``P`` each, by a one-sided difference. The
Krylov space found on the way holds estimates of ``M``'s dominant eigenvalues (the Ritz values), the fixed point's
multipliers, as accurate as the differences. Pure over arrays; :mod:`rodsim.dynamics.orbit` applies it to the Poincare return map of the rod.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .acceptance import CYCLE_TOL, TAIL_TOL

__all__ = ["FixedPoint", "fixed_point", "FD_STEP", "KRYLOV_TOL", "KRYLOV_MAX", "NEWTON_MAX"]

#: the difference step of ``M v``: the largest shape change of ``x + h v`` over the orbit's amplitude. Measured (abf
#: 1.2 P_c, 50 nodes, ``rtol`` 1e-8, docs/attractor.md 2.10), the slow multiplier read from the Krylov space against
#: the plain cycles' 0.998: 0.928 at 1e-5, 1.006 at 1e-4 (the products carry the restarts' scatter over the step),
#: 0.99787 at 1e-3
FD_STEP = 1e-3
#: GMRES stops at this residual over ``|G|`` (the products carry ``~noise / FD_STEP`` = 1e-3 of relative error)
KRYLOV_TOL = 0.03
#: the Krylov space's largest dimension per Newton step (one evaluation of the map per dimension)
KRYLOV_MAX = 40
NEWTON_MAX = 8


@dataclass
class FixedPoint:
    """What :func:`fixed_point` found: ``x``, ``residual`` ``|P(x) - x|``, ``step`` the last Newton step (both in
    the ``size`` norm over the amplitude), ``distance`` the estimated distance to the fixed point (the residual over
    the smallest ``|1 - mu|`` of the Ritz values ``multipliers``), ``history`` per step ``(iteration, residual,
    step, krylov dimension)``."""

    converged: bool
    message: str
    x: np.ndarray
    residual: float
    step: float
    distance: float
    multipliers: np.ndarray
    iterations: int
    history: list


def fixed_point(P, x0, *, size, amplitude, tol: float = CYCLE_TOL, newton_max: int = NEWTON_MAX,
                krylov_max: int = KRYLOV_MAX, fd_step: float = FD_STEP, step_max: float = math.inf,
                trust: float = math.inf, on_accept=None, on_step=None, errors: tuple = ()) -> FixedPoint:
    """``P(x) = x`` by Newton-Krylov with backtracking; the products ``(M - I) v`` by one-sided differences.

    Parameters
    ----------
    P : the map (arrays to arrays of the same size).
    size, amplitude : ``size(v)`` the norm of a change, ``amplitude(x)`` the scale it is measured against.
    tol : converged when the last Newton step is below ``tol`` and the estimated distance to the fixed point
        (the residual over the smallest ``|1 - mu|`` of the Ritz values) below :data:`TAIL_TOL`: the test plain
        cycles pass (:func:`~rodsim.dynamics.acceptance.orbit_accepted`), with the Krylov space's multipliers
        for the measured one. (A residual below ``tol`` alone is not enough where ``mu`` is near one: measured on
        abf 1.2 P_c, 50 nodes, a residual of 5.4e-6 at 2.5e-3 from the orbit.)
    fd_step : the difference step's ``size`` over the amplitude (:data:`FD_STEP`), and at most ``step_max``.
    trust : a Newton step's ``size`` over the amplitude is at most this (the step is shortened to it first).
    errors : exception types of a failed evaluation of ``P``: a difference is retried with a step 4x shorter (twice),
        a Newton step is halved as if the residual had grown; anything else propagates.
    on_accept : optional ``on_accept(x)`` when an iterate is taken (before the next products from it).
    on_step : optional ``on_step(iteration, residual, step, krylov_dim)``.
    """
    x = np.array(x0, float)
    y = P(x)
    if on_accept is not None:
        on_accept(x)
    G = y - x
    hist = []
    ritz = np.array([])
    step = distance = math.inf
    res = size(G) / amplitude(x)
    for it in range(1, newton_max + 1):
        h = min(fd_step * amplitude(x), step_max)
        y0, x_base = y, x

        def matvec(v):
            sn = size(v)
            eps = h / sn if sn > 0 else h
            for k in range(3):
                try:
                    return (P(x_base + eps * v) - y0) / eps - v
                except errors:
                    if k == 2:
                        raise
                    eps *= 0.25

        s, ritz, m = _gmres(matvec, -G, KRYLOV_TOL, krylov_max)
        # backtracking on |G|: the full step unless it makes the residual grow
        sz = size(s) / amplitude(x)
        lam = min(1.0, trust / sz) if sz > 0 else 1.0
        for k in range(4):
            xn = x + lam * s
            try:
                yn = P(xn)
            except errors:
                if k == 3:
                    raise
                lam *= 0.5
                continue
            Gn = yn - xn
            if np.linalg.norm(Gn) < np.linalg.norm(G) or lam < 0.2:
                break
            lam *= 0.5
        step = size(lam * s) / amplitude(x)
        x, y, G = xn, yn, Gn
        if on_accept is not None:
            on_accept(x)
        res = size(G) / amplitude(x)
        gap = float(np.min(np.abs(1.0 - ritz))) if ritz.size else 1.0
        distance = res / max(gap, 1e-300)
        hist.append((it, res, step, m))
        if on_step is not None:
            on_step(it, res, step, m)
        if step < tol and distance < TAIL_TOL:
            msg = (f"Newton-Krylov: |P(x) - x| {res:.2g} of the amplitude, last step {step:.2g}, "
                   f"estimated distance {distance:.2g} (multiplier nearest one {_nearest_one(ritz):.6g}) after {it} "
                   f"Newton steps")
            return FixedPoint(True, msg, x, res, step, distance, ritz, it, hist)
    msg = (f"Newton-Krylov did not converge in {newton_max} steps (|P(x) - x| {res:.2g}, last step {step:.2g}, "
           f"estimated distance {distance:.2g})")
    return FixedPoint(False, msg, x, res, step, distance, ritz, newton_max, hist)


def _nearest_one(ritz) -> complex:
    if not ritz.size:
        return complex(math.nan)
    return complex(ritz[int(np.argmin(np.abs(1.0 - ritz)))])


def _gmres(matvec, b, rel_tol: float, m_max: int):
    """GMRES from zero for ``A s = b`` (``A`` by ``matvec``): ``(s, Ritz values of A + I, dimension)``.

    Arnoldi with modified Gram-Schmidt, reorthogonalised once; the Ritz values are the eigenvalues of the square
    Hessenberg block plus one (``A = M - I``), largest modulus first. Not scipy's ``gmres`` (nor
    :func:`rodsim.steady.krylov.solve`, which wraps it): that keeps its Hessenberg matrix, so no Ritz values.
    """
    beta = float(np.linalg.norm(b))
    n = b.size
    if beta == 0.0:  # already solved: no space to build
        return np.zeros(n), np.array([]), 0
    V = np.zeros((m_max + 1, n))
    H = np.zeros((m_max + 1, m_max))
    V[0] = b / beta
    m = 0
    s = np.zeros(n)
    for j in range(m_max):
        w = matvec(V[j])
        for _ in range(2):
            for i in range(j + 1):
                c = float(V[i] @ w)
                H[i, j] += c
                w -= c * V[i]
        H[j + 1, j] = float(np.linalg.norm(w))
        m = j + 1
        e1 = np.zeros(m + 1)
        e1[0] = beta
        yk = np.linalg.lstsq(H[:m + 1, :m], e1, rcond=None)[0]
        r = float(np.linalg.norm(e1 - H[:m + 1, :m] @ yk))
        s = V[:m].T @ yk
        if r <= rel_tol * beta or H[j + 1, j] <= 1e-14 * beta:
            break
        V[j + 1] = w / H[j + 1, j]
    ritz = np.linalg.eigvals(H[:m, :m]) + 1.0
    return s, ritz[np.argsort(-np.abs(ritz))], m
