"""Exact first order of the section "General Model" by quadrature, for any reference shape.

The reference centreline ``r0(s)`` and tangent ``d3(s)``, ``s in [0, L]``, are
callables (or samples, see :class:`Curve`); the ``s = 0`` end is clamped
(``Phi = Delta r0 = 0``), ``s = L`` is free. Nothing is truncated in ``R0/L``: every
integral (``Fintegral``, ``Mintegral``, ``deltaphi_int_M_formula``, ``perttangent``,
``deform_int_deltad3``, ``perturbofresistance matrices``) is evaluated by
composite Gauss-Legendre quadrature, the nested (cumulative) integrals with the
exact integral of the per-panel interpolating polynomial, so the error decays
like ``h^order`` in the panel width ``h``.

The motion is ``U e_z``, ``omega e_z`` (the model's constraint), so the
kinematics use the zz projections of the resistance matrices; the full 3x3
matrices are returned too. SI throughout.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.polynomial import legendre as _leg

__all__ = [
    "PanelGrid",
    "Curve",
    "Physics",
    "FirstOrder",
    "first_order",
    "helix_curve",
    "first_order_helix",
    "resistance_matrices",
]


# --- quadrature -----------------------------------------------------------------------------
#: per order: Gauss-Legendre nodes and weights, and the reference panel's cumulative-integral rows
#: times the inverse Vandermonde matrix (pure functions of the order, formed once a process; read-only)
_RULES: dict = {}


def _int_rows(x, q: int):
    """``int_{-1}^{x} P_k`` for the Legendre polynomials ``k < q`` at the points ``x``, ``(len(x), q)``."""
    out = np.empty((len(x), q))
    for k in range(q):
        c = np.zeros(q)
        c[k] = 1.0
        out[:, k] = _leg.legval(x, _leg.legint(c, lbnd=-1))
    return out


def _rule(order: int):
    """``(x, w, Vinv, R Vinv)`` of :data:`_RULES` for ``order``."""
    got = _RULES.get(order)
    if got is None:
        x, w = _leg.leggauss(order)
        Vinv = np.linalg.inv(_leg.legvander(x, order - 1))
        got = (x, w, Vinv, _int_rows(x, order) @ Vinv)
        for a in got:
            a.flags.writeable = False
        _RULES[order] = got
    return got


class PanelGrid:
    """Composite Gauss-Legendre grid on ``[0, L]``: ``panels`` equal panels of ``order`` nodes.

    ``cumint(f)`` is ``int_0^{s_i} f`` at the nodes, ``integral(f)`` is ``int_0^L f``,
    ``cumint_at(f, t)`` and ``interp_at(f, t)`` evaluate the per-panel interpolant's
    integral and value at arbitrary ``t``. ``f`` has the nodes on axis 0.
    """

    def __init__(self, L: float, panels: int, order: int = 8):
        if panels < 1 or order < 2:
            raise ValueError("panels >= 1 and order >= 2 required")
        self.L, self.panels, self.order = float(L), int(panels), int(order)
        x, w, self._Vinv, RV = _rule(self.order)
        self.h = self.L / self.panels
        edges = np.linspace(0.0, self.L, self.panels + 1)
        self.edges = edges
        self.s = (edges[:-1, None] + 0.5 * (x[None, :] + 1.0) * self.h).ravel()
        self.w = np.tile(0.5 * self.h * w, self.panels)
        self._x = x
        self._S = RV * (0.5 * self.h)

    def _panels(self, f):
        f = np.asarray(f)
        return f.reshape((self.panels, self.order) + f.shape[1:])

    def integral(self, f):
        return np.tensordot(self.w, np.asarray(f), axes=(0, 0))

    def _offsets(self, fp):
        tot = np.tensordot(0.5 * self.h * _rule(self.order)[1], fp, axes=(0, 1))  # (P, ...)
        off = np.cumsum(tot, axis=0) - tot
        return off

    def cumint(self, f):
        fp = self._panels(f)
        within = np.einsum("ij,pj...->pi...", self._S, fp)
        off = self._offsets(fp)
        return (within + off[:, None]).reshape(np.asarray(f).shape)

    def cumint_tail(self, f):
        """``int_{s_i}^L f`` at the nodes."""
        return self.integral(f)[None] - self.cumint(f)

    def _locate(self, t):
        t = np.asarray(t, dtype=float)
        p = np.clip(np.floor(t / self.h).astype(int), 0, self.panels - 1)
        x = 2.0 * (t - self.edges[p]) / self.h - 1.0
        return p, x

    def cumint_at(self, f, t):
        fp = self._panels(f)
        p, x = self._locate(np.atleast_1d(t))
        W = _int_rows(x, self.order) @ self._Vinv * (0.5 * self.h)  # (m, q)
        off = self._offsets(fp)
        return off[p] + np.einsum("mj,mj...->m...", W, fp[p])

    def interp_at(self, f, t):
        fp = self._panels(f)
        p, x = self._locate(np.atleast_1d(t))
        W = _leg.legvander(x, self.order - 1) @ self._Vinv
        return np.einsum("mj,mj...->m...", W, fp[p])


# --- geometry and physics -------------------------------------------------------------------
@dataclass(frozen=True)
class Curve:
    """Reference shape: ``r0(s)`` and unit tangent ``d3(s)`` as callables of an array ``s`` -> ``(len(s), 3)``.

    :meth:`from_samples` builds one from samples ``(s_k, r_k)`` (cubic splines; the
    tangent from the spline derivative, normalised, unless ``d3_k`` is given).
    """

    r0: Callable[[np.ndarray], np.ndarray]
    d3: Callable[[np.ndarray], np.ndarray]
    L: float

    @classmethod
    def from_samples(cls, s, r, d3=None) -> "Curve":
        from scipy.interpolate import CubicSpline

        s = np.asarray(s, float)
        r = np.asarray(r, float)
        sp = CubicSpline(s, r, axis=0)
        if d3 is None:
            def t(x):
                v = sp(x, 1)
                return v / np.linalg.norm(v, axis=-1, keepdims=True)
        else:
            spd = CubicSpline(s, np.asarray(d3, float), axis=0)

            def t(x):
                v = spd(x)
                return v / np.linalg.norm(v, axis=-1, keepdims=True)
        return cls(r0=sp, d3=t, L=float(s[-1] - s[0]) if s[0] == 0 else float(s[-1]))


def helix_curve(alpha: float, Lam: float, L: float, h: int = 1) -> Curve:
    """The reference helix, eq. ``centreline``, and its tangent ``d3``."""
    R0 = Lam * math.sin(alpha) / (2 * math.pi)
    P0 = Lam * math.cos(alpha)
    k = 2 * math.pi / Lam
    sa, ca = math.sin(alpha), math.cos(alpha)

    def r0(s):
        s = np.asarray(s, float)
        return np.stack([R0 * np.cos(k * s), h * R0 * np.sin(k * s), P0 * s / Lam], axis=-1)

    def d3(s):
        s = np.asarray(s, float)
        return np.stack([-sa * np.sin(k * s), h * sa * np.cos(k * s), ca + 0 * s], axis=-1)

    return Curve(r0=r0, d3=d3, L=float(L))


@dataclass(frozen=True)
class Physics:
    """Drag, stiffness, head and actuation (SI). ``mode`` in ``magnetic | motor | rotation``.

    ``M``: driving torque (magnetic, motor); ``omega``: prescribed rate and
    ``translation`` (``free | held``) in rotation mode.
    """

    zeta_perp: float
    rho: float
    zeta_r: float
    EI: float
    GJ: float
    mu: float
    a: float
    mode: str = "magnetic"
    M: float = 0.0
    omega: float = 0.0
    translation: str = "free"

    @classmethod
    def from_swimmer(cls, sw) -> "Physics":
        return cls(zeta_perp=sw.zeta_perp, rho=sw.rho, zeta_r=sw.zeta_r, EI=sw.EI, GJ=sw.GJ,
                   mu=sw.viscosity, a=sw.head_radius, mode=sw.mode, M=sw.torque,
                   omega=sw.rotation_rate, translation=sw.translation)


def _eps(v):
    """``E(v)`` with ``E(v) @ w = v x w``; ``v`` of shape ``(..., 3)``."""
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def _outer(a, b):
    return a[..., :, None] * b[..., None, :]


def resistance_matrices(grid: PanelGrid, r, t, zeta_perp, rho, zeta_r):
    """Filament resistance matrices, eqs. ``Aresmatrfil``-``Dresmatrfil``, by quadrature.

    ``C`` is computed as ``-E(r) - (1-rho)(d3 x r) d3`` (the printed ``+E(r)`` of
    ``Cresmatrfil`` contradicts its own ``C = B^T``; the zz entry is unaffected).
    """
    I = np.eye(3)
    txr = np.cross(t, r)
    Er = _eps(r)
    tt = _outer(t, t)
    Af = zeta_perp * grid.integral(-I + (1 - rho) * tt)
    Bf = zeta_perp * grid.integral(Er - (1 - rho) * _outer(t, txr))
    Cf = zeta_perp * grid.integral(-Er - (1 - rho) * _outer(txr, t))
    rr = np.einsum("ni,ni->n", r, r)
    Df = (zeta_perp * grid.integral(_outer(r, r) - rr[:, None, None] * I + (1 - rho) * _outer(txr, txr))
          - zeta_r * grid.integral(tt))
    return Af, Bf, Cf, Df


@dataclass
class FirstOrder:
    """The exact first order on a grid (all SI). Arrays over nodes have the nodes on axis 0.

    ``A, B, D``: zz entries used for the kinematics (head included as the mode
    requires: ``D`` is ``D`` for magnetic/rotation and ``D_fil`` for motor);
    ``dA, dB, dD`` their perturbations; ``*_mat``: full 3x3 filament matrices.
    """

    grid: PanelGrid
    s: np.ndarray
    r0: np.ndarray
    d3: np.ndarray
    U0: float
    omega0: float
    f: np.ndarray
    N: np.ndarray
    F: np.ndarray
    M: np.ndarray
    dphi: np.ndarray
    dd3: np.ndarray
    dr: np.ndarray
    A: float
    B: float
    D: float
    dA: float
    dB: float
    dD: float
    dU: float
    domega: float
    J: tuple
    mats: dict = field(default_factory=dict)
    dmats: dict = field(default_factory=dict)

    def shape_at(self, s):
        """``delta r`` at arbitrary arclengths: ``int_0^s delta d3`` of the per-panel interpolant."""
        return self.grid.cumint_at(self.dd3, np.asarray(s, float))

    @property
    def dr_L(self):
        return self.grid.integral(self.dd3)


def _kinematics(A, B, D, phys: Physics):
    """Rigid ``(U0, omega0)`` from the zz balances."""
    if phys.mode == "rotation":
        w = phys.omega
        U = 0.0 if phys.translation == "held" else -B * w / A
        return U, w
    det = A * D - B * B
    return phys.M * B / det, -phys.M * A / det


def _perturbed(A, B, D, dA, dB, dD, U0, w0, phys: Physics):
    """``(delta U, delta omega)``: eqs. ``pertUOmegaartificialgeneral`` / ``pertUbio``, zz; rotation: force balance."""
    if phys.mode == "rotation":
        if phys.translation == "held":
            return 0.0, 0.0
        return -(dA * U0 + dB * w0) / A, 0.0
    # [A B; B D] (dU, dw) = -[dA dB; dB dD] (U0, w0)
    rhs1 = -(dA * U0 + dB * w0)
    rhs2 = -(dB * U0 + dD * w0)
    det = A * D - B * B
    return (D * rhs1 - B * rhs2) / det, (A * rhs2 - B * rhs1) / det


def first_order(curve: Curve, phys: Physics, *, panels: int = 64, order: int = 8,
                kinematics: tuple[float, float] | None = None) -> FirstOrder:
    """Exact first order for a clamped reference shape ``curve`` (section "General Model").

    Parameters
    ----------
    curve : Curve
        ``r0(s)``, ``d3(s)`` on ``[0, L]``; ``s = 0`` clamped to the head.
    phys : Physics
    panels, order : int
        Gauss-Legendre panels on ``[0, L]`` and nodes per panel (resolution).
    kinematics : (U0, omega0), optional
        Impose the leading-order kinematics instead of solving the zz balances.
    """
    g = PanelGrid(curve.L, panels, order)
    s = g.s
    r = np.asarray(curve.r0(s), float)
    t = np.asarray(curve.d3(s), float)
    zp, rho, zr = phys.zeta_perp, phys.rho, phys.zeta_r
    Af, Bf, Cf, Df = resistance_matrices(g, r, t, zp, rho, zr)
    six = 6 * math.pi * phys.mu * phys.a
    eight = 8 * math.pi * phys.mu * phys.a**3
    A = Af[2, 2] - six
    B = Bf[2, 2]
    D = Df[2, 2] - (0.0 if phys.mode == "motor" else eight)
    U0, w0 = _kinematics(A, B, D, phys) if kinematics is None else kinematics
    ez = np.array([0.0, 0.0, 1.0])
    # load (eq. RFT) and viscous torque on the reference shape
    V = U0 * ez[None, :] + w0 * np.cross(ez[None, :], r)
    tV = np.einsum("ni,ni->n", t, V)
    f = -zp * (V - (1 - rho) * tV[:, None] * t)
    N = -zr * (w0 * t[:, 2])[:, None] * t
    # eqs. Fintegral, Mintegral
    F = g.cumint_tail(f)
    M = g.cumint_tail(np.cross(r, f) + N) - np.cross(r, F)
    # eq. deltaphi_int_M_formula with GJ != EI: kappa = M/EI + (1/GJ - 1/EI)(M.d3)d3
    Md3 = np.einsum("ni,ni->n", M, t)
    kappa = M / phys.EI + (1 / phys.GJ - 1 / phys.EI) * Md3[:, None] * t
    dphi = g.cumint(kappa)
    dd3 = np.cross(dphi, t)  # eq. perttangent (Phi = 0)
    dr = g.cumint(dd3)  # eq. deform_int_deltad3 (Delta r0 = 0)
    # eqs. perturbofresistance matrices
    I = np.eye(3)
    txr = np.cross(t, r)
    dtxr = np.cross(dd3, r) + np.cross(t, dr)
    sym_t = _outer(t, dd3) + _outer(dd3, t)
    dAm = zp * (1 - rho) * g.integral(sym_t)
    dBm = zp * g.integral(_eps(dr) - (1 - rho) * (_outer(dd3, txr) + _outer(t, dtxr)))
    dCm = zp * g.integral(-_eps(dr) - (1 - rho) * (_outer(dtxr, t) + _outer(txr, dd3)))
    rdr = np.einsum("ni,ni->n", r, dr)
    dDm = (zp * g.integral(_outer(r, dr) + _outer(dr, r) - 2 * rdr[:, None, None] * I
                           + (1 - rho) * (_outer(dtxr, txr) + _outer(txr, dtxr)))
           - zr * g.integral(sym_t))
    dA, dB, dD = dAm[2, 2], dBm[2, 2], dDm[2, 2]
    dU, dw = _perturbed(A, B, D, dA, dB, dD, U0, w0, phys)
    J = (g.integral(dd3[:, 2]), g.integral(dtxr[:, 2]), g.integral(s * dr[:, 2]), g.integral(rdr))
    return FirstOrder(grid=g, s=s, r0=r, d3=t, U0=float(U0), omega0=float(w0), f=f, N=N, F=F, M=M,
                      dphi=dphi, dd3=dd3, dr=dr, A=float(A), B=float(B), D=float(D), dA=float(dA),
                      dB=float(dB), dD=float(dD), dU=float(dU), domega=float(dw),
                      J=tuple(float(j) for j in J),
                      mats=dict(A_fil=Af, B_fil=Bf, C_fil=Cf, D_fil=Df),
                      dmats=dict(dA=dAm, dB=dBm, dC=dCm, dD=dDm))


def first_order_helix(sw, *, panels_per_turn: int = 4, order: int = 8, alpha: float | None = None,
                      kinematics=None) -> FirstOrder:
    """:func:`first_order` on the swimmer's reference helix (eq. ``centreline``); ``alpha`` (rad) overrides."""
    a = sw.alpha if alpha is None else float(alpha)
    curve = helix_curve(a, sw.wavelength, sw.L, sw.handedness)
    panels = max(1, int(math.ceil(sw.turns * panels_per_turn)))
    return first_order(curve, Physics.from_swimmer(sw), panels=panels, order=order, kinematics=kinematics)


@functools.lru_cache(maxsize=1)
def axial_first_order(sw, panels_per_turn: int = 4, order: int = 8) -> FirstOrder:
    """:func:`first_order_helix` of ``sw``, the previous call's when it was for the same arguments.

    The theory's summary and first-order shape of one swimmer (a branch case asks for both) share one
    quadrature (~5 ms); both only read it. ``sw`` is a frozen (hashable) :class:`rodsim.params.Swimmer`.
    """
    return first_order_helix(sw, panels_per_turn=panels_per_turn, order=order)
