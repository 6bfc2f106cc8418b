"""The swimmer as an index-1 DAE in the body (filament) frame.

Units inside (``rodsim.scales``): length ``L``, torque ``M_s`` (``|M|``, or
``mu |omega| L^3`` in rotation mode), time ``mu L^3 / M_s``, so ``mu = 1``.
The unknowns are the shape, scaled by the first-order deformation size
``eps = P``, then the kinematic block (the "border"):

    y = [ (q_i, theta_{i-1}) for free nodes i = 2..N-1 ;  kinematics ]
    x_i = x_ref_i + eps q_i,  theta_j = eps thetahat_j

Nodes 0, 1 and the twist of edge 0 are clamped to the head; the last node is a
drag-free ghost beyond the free end (``SwimmerDAE.FREE_END``). The body frame
moves rigidly with the velocity ``V`` of its origin and the angular velocity
``Omega``; which of their components are unknowns and which balances close
them is the *motion* (``Swimmer.motion``; the balance rows: :class:`rodsim.balances.Balances`):

* ``axial`` (the paper's): kinematics ``[U, omega]``, ``V = U e_z``,
  ``Omega = omega e_z``; the ``U`` row is the z-force balance (eq. ForceBalance /
  ForceBalancezBio; ``U = 0`` when held), the ``omega`` row the z-torque
  balance: magnetic (eq. TorqueBalance) ``M + head torque + filament torque = 0``,
  motor (eq. TorqueBalancezBioFil) ``M + filament torque = 0``, rotation:
  ``omega`` given;
* ``free``, magnetic: ``[V (3), Omega (3), x, y]``, six balances (total force;
  total torque about the origin with ``M e``, ``e = (x, y, sqrt(1 - x^2 - y^2))``
  the lab torque direction seen in the body frame) and the orientation rows
  ``xdot + (Omega x e)_x = 0``, ``ydot + (Omega x e)_y = 0`` (``de/dt = -Omega x e``);
* ``free``, motor: ``[V (3), Omega (3), omega_rel]``, six balances (the motor
  torque is internal; the head spins at ``Omega + omega_rel e_z``) and the head's
  axial balance ``-8 pi a^3 (Omega_z + omega_rel) - M = 0``.

Free nodes and edges (every motion): ``-dE/dx_i + F_i^drag = 0`` (RFT on the
current shape with lab velocity ``xdot + V + Omega x x``), ``-dE/dtheta_j + T_j
= 0`` (viscous torque about the tangent, spin ``Omega . t_j + thetadot_j + psi_dot_j``, the last the
reference director's own, :mod:`rodsim.hydro.rft`).
Shape, twist and the orientation ``x, y`` are differential, ``V``, ``Omega``
(``U``, ``omega``) and ``omega_rel`` algebraic. Formulation and gauge:
``docs/free_motion.md``.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from . import assembly, kernels
from . import orientation as _chart
from .balances import Balances
from .hydro import head as _head
from .hydro import model_class
from .hydro.base import OPERATOR
from .hydro.rft import RFT
from .params import Numerics, Swimmer
from .rod import energy as rod_energy
from .rod.layout import layout
from .rod.reference import make_reference
from .scales import Scales

__all__ = ["SwimmerDAE", "State", "Reported"]


class State(NamedTuple):
    """One state, non-dimensional (``rodsim.scales``); vectors in the body frame."""

    X: np.ndarray  # (N, 3) positions
    dX: np.ndarray  # (N, 3) displacement from the reference
    th: np.ndarray  # (N-1,) twist angles
    U: float  # axial: U; free: U_mean = V . n
    w: float  # axial: omega; free: Omega . n
    Xd: np.ndarray  # (N, 3) co-moving shape rate
    thd: np.ndarray  # (N-1,) spin rate beyond Omega . t_j: thetadot_j + psi_dot_j (rod.energy.reference_spin)
    V: np.ndarray | None = None  # (3,) velocity of the body origin
    Omega: np.ndarray | None = None  # (3,) angular velocity
    e: np.ndarray | None = None  # (3,) magnetic free: the lab torque direction in the body frame
    n: np.ndarray | None = None  # (3,) rotation axis (unit, n_z >= 0)
    omega_rel: float = 0.0  # motor free: the head's spin relative to the filament about e_z
    ed: np.ndarray | None = None  # (2,) magnetic free: rates of (x, y)


class Reported(NamedTuple):
    """The reported points of one state (:meth:`SwimmerDAE.reported`), non-dimensional, ``(N, 3)`` each."""

    x: np.ndarray  # the points (:meth:`SwimmerDAE.points`)
    dr: np.ndarray  # their displacements from the reference (:meth:`SwimmerDAE.point_displacements_of`)
    x_ref: np.ndarray  # the reference helix's points


class SwimmerDAE:
    """Residual ``F(y, yp)`` and its sparse Jacobian ``dF/dy + cj dF/dyp``.

    Rod arrays (``ref.x``, :meth:`unpack`) start with the clamp's ghost node
    at ``s = -h/2`` and (``FREE_END = "centred"``, the default) end with a
    drag-free ghost node at ``s = L + h/2``; :meth:`points` gives the reported
    points (the clamp point ``s = 0``, the nodes inside, the free end ``s = L``),
    :attr:`s` their arclengths.

    ``FREE_END = "node"`` is the former layout (last node at ``s = L`` with the
    half cell ``[L - h/2, L]`` and the one-sided chord tangent), kept for the
    accuracy study (``scripts/accuracy_study.py``): its asymmetric end adds odd
    powers ``h^3, ...`` to the error expansion, which dominate delta U of stiff rods.
    """

    FREE_END = "centred"

    def points(self, X):
        """Reported points: the clamp point (fixed), nodes 1 .. N-2 and the free end ``s = L``.

        With the centred free end (:attr:`FREE_END`) the end point is the midpoint of
        the last edge, reported as ``r0(L)`` plus that midpoint's displacement.
        """
        if self.FREE_END == "node":
            return np.vstack([self.x_clamp, X[1:]])
        mid = 0.5 * (X[-2] + X[-1]) - self._mid_ref
        return np.vstack([self.x_clamp, X[1:-1], self.x_end + mid])

    def reported(self, st: State) -> Reported:
        """The reported points of the state ``st`` (:meth:`unpack`): positions, displacements, reference."""
        return Reported(self.points(st.X), self.point_displacements_of(st.dX), self.points(self.ref.x))

    def nodes_from_points(self, P):
        """Rod nodes ``(N, 3)`` from reported points ``P`` (inverse of :meth:`points`; ghost 0 from the reference)."""
        X = self.ref.x.copy()
        if self.FREE_END == "node":
            X[1:] = P[1:]
            return X
        X[1:-1] = P[1:-1]
        X[-1] = 2.0 * (P[-1] - self.x_end + self._mid_ref) - P[-2]
        return X

    def point_displacements(self, X):
        """Displacements of the reported points (:meth:`points`) from the reference, ``(N, 3)``."""
        return self.point_displacements_of(X - self.ref.x)

    def point_displacements_of(self, dX):
        """:meth:`point_displacements` from the node displacements ``dX`` themselves.

        Formed without ``x_ref + dX - x_ref``, whose cancellation would cost the
        digits of a deformation far below the helix's size (a stiff rod, ``P -> 0``).
        """
        if self.FREE_END == "node":
            return np.vstack([np.zeros(3), dX[1:]])
        return np.vstack([np.zeros(3), dX[1:-1], 0.5 * (dX[-2] + dX[-1])])

    def __init__(self, swimmer: Swimmer, numerics: Numerics, *, phase: float = 0.0, single_calls: bool = True):
        """``phase`` (rad, internal: the invariance tests) turns the reference helix about its axis,
        ``r0 -> R_z(phase) r0`` (the head is on the axis, so the swimmer is the same one, turned).
        ``single_calls=False``: the layered path (every other model's) even when the model is the DAE's own RFT
        (:meth:`_single_call`; the kernels' warm-up, :func:`rodsim.kernels.warmup.prepare`)."""
        self.swimmer = swimmer
        self.numerics = numerics
        N = self.N = numerics.nodes_for(swimmer)
        self.eps = swimmer.P
        self.mode = swimmer.mode
        self.held = swimmer.mode == "rotation" and swimmer.translation == "held"
        self.sign_M = math.copysign(1.0, swimmer.torque) if swimmer.mode != "rotation" else 0.0
        self.motion = getattr(swimmer, "motion", "axial")
        self.free = self.motion == "free"
        self._rigid = None
        self.nres = 0
        self.njac = 0
        # once per DAE (its set-up does not change): the last Jacobian (rodsim.kernels.assemble) and the
        # linear response at the rigid helix (rodsim.steady.relax), each with the state it is of
        self._jacobian_memo = self._linear_response_memo = None
        # set-up in one pass, data flowing one way: the unknowns and the Jacobian's layout (index data, no
        # units), then the units, the geometry (the layout and the rod's reference) and the drag model on it
        self._setup_unknowns(self.FREE_END != "node")
        jl = self.jacobian_layout = assembly.layout(self, self._border_entries(None)[:3])
        self._keep, self.nnz, self._slot_y, self._slot_yp, self._rate, self._slot_all = jl[3:9]
        self.sparsity, self.csr = jl.sparsity.copy(), jl.csr
        sc = self.scales = Scales.of(swimmer)
        self.zperp = swimmer.zeta_perp / swimmer.viscosity
        self.rho = swimmer.rho
        self.zr = swimmer.zeta_r / (swimmer.viscosity * sc.length**2)
        self.a = swimmer.head_radius / sc.length
        self.EI = sc.stiffness(swimmer.EI)
        self.omega_given = swimmer.rotation_rate * sc.time if swimmer.mode == "rotation" else 0.0
        units = {"U": sc.speed, "omega": sc.rate, "Vx": sc.speed, "Vy": sc.speed, "Vz": sc.speed,
                 "Omega_x": sc.rate, "Omega_y": sc.rate, "Omega_z": sc.rate, "ex": 1.0, "ey": 1.0,
                 "omega_rel": sc.rate}
        #: SI value of one unit of each kinematic unknown
        self.kin_units = np.array([units[k] for k in self.kin_names])
        self.bal = Balances(self.mode, self.held, self.sign_M, self.omega_given, self.a)
        ell = sc.length
        self.phase = float(phase)
        lay = layout(N, swimmer.R0 / ell, swimmer.wavelength / ell, swimmer.handedness, swimmer.pitch / ell,
                     swimmer.alpha, free_end=self.FREE_END, phase=self.phase)
        self.h, self.s, self.x_clamp, self.x_end, self._mid_ref = lay.h, lay.s, lay.x_clamp, lay.x_end, lay.mid_ref
        self.ref = make_reference(lay.x, lay.d1, self.EI, sc.stiffness(swimmer.GJ), swimmer.EA * ell / sc.torque,
                                  frames=(lay.tbar, lay.ubar))
        self.weights = lay.weights
        # the model of swimmer.hydrodynamics; the DAE's RFT is every model's local approximation
        local = RFT(self.zperp, self.rho, self.zr, self.weights, head_radius=self.a, motor=self.mode == "motor",
                    motor_torque=self.sign_M)
        self.hydro = model_class(swimmer.hydrodynamics).build(swimmer, sc, local)
        # while it is the model: single compiled calls
        self._own_rft = local if self.hydro is local and single_calls else None

    def _setup_unknowns(self, centred_end: bool):
        """Index maps of the shape unknowns and of the kinematic block (see the module docstring)."""
        N = self.N
        ns = 4 * (N - 2)  # per free node i >= 2: (q_i (3), theta_{i-1})
        if not self.free:
            names = ["U", "omega"]
        elif self.mode == "magnetic":
            names = ["Vx", "Vy", "Vz", "Omega_x", "Omega_y", "Omega_z", "ex", "ey"]
        else:
            names = ["Vx", "Vy", "Vz", "Omega_x", "Omega_y", "Omega_z", "omega_rel"]
        self.kin_names = tuple(names)
        self.n_border = len(names)
        self.n = ns + len(names)
        self.kin_idx = np.arange(ns, self.n)
        # columns of V_x .. Omega_z (-1: not an unknown, zero) and rows of the six balances (-1: none)
        if self.free:
            self.kin_cols = ns + np.arange(6)
            self.bal_rows = self.kin_cols.copy()
            self.iU = self.iW = None
        else:
            self.iU, self.iW = ns, ns + 1
            self.kin_cols = np.array([-1, -1, self.iU, -1, -1, self.iW])
            self.bal_rows = self.kin_cols.copy()
        # rows that receive the filament's drag totals (axial held / rotation: prescribed rows instead)
        drag = self.bal_rows.copy()
        if not self.free:
            if self.held:
                drag[2] = -1
            if self.mode == "rotation":
                drag[5] = -1
        self.drag_rows = drag
        self.ie = ns + np.array([6, 7]) if (self.free and self.mode == "magnetic") else None
        self.irel = ns + 6 if (self.free and self.mode == "motor") else None
        self.pos_idx = (4 * np.arange(N - 2)[:, None] + np.arange(3)).astype(np.int64)
        self.th_idx = 4 * np.arange(N - 2) + 3
        kin_alg = self.kin_idx if self.ie is None else self.kin_idx[:6]
        self.algebraic_idx = np.asarray(kin_alg, dtype=np.int64)
        # the shape unknowns of the nodes that carry drag (not the outer ghost)
        self.drag_pos_idx = self.pos_idx[:-1] if centred_end else self.pos_idx
        if centred_end:
            self.algebraic_idx = np.concatenate([self.pos_idx[-1], self.algebraic_idx])
        full2free = -np.ones(4 * N - 1, dtype=np.int64)
        full2free[6 : 3 * N] = self.pos_idx.ravel()
        full2free[3 * N + 1 :] = self.th_idx
        self._full2free = full2free

    # --- state ------------------------------------------------------------
    def _orientation(self, x, y):
        """``e = C (x, y, sqrt(1 - x^2 - y^2))`` in the chart ``C = ref.e_chart`` (:mod:`rodsim.orientation`);
        :class:`~rodsim.orientation.ChartError` (a ValueError) outside it (90 deg or more from its pole)."""
        return _chart.vector(x, y, self.ref.e_chart)

    def kinematics_of(self, kin):
        """``(V, Omega, e, n, omega_rel)`` (non-dimensional, body frame) from the kinematic block ``kin``.

        ``e``: magnetic free, the torque direction (else ``None``); ``n``: the rotation
        axis (unit, ``n_z >= 0``): ``e_z`` (axial), ``e`` (magnetic free),
        ``+-Omega/|Omega|`` (motor free).
        """
        kin = np.asarray(kin, float)
        if not self.free:
            return (np.array([0.0, 0.0, kin[0]]), np.array([0.0, 0.0, kin[1]]), None, np.array([0.0, 0.0, 1.0]),
                    0.0)
        V, Om = kin[:3].copy(), kin[3:6].copy()
        if self.mode == "magnetic":
            e = self._orientation(kin[6], kin[7])
            return V, Om, e, e, 0.0
        nrm = float(np.linalg.norm(Om))
        n = Om / nrm * (1.0 if Om[2] >= 0 else -1.0) if nrm > 0 else np.array([0.0, 0.0, 1.0])
        return V, Om, None, n, float(kin[6])

    def unpack(self, y, yp=None) -> State:
        """Positions, displacements, twists, kinematics and rates (non-dimensional) from ``y``, ``yp``.

        ``U``, ``w``: axial, the unknowns ``U``, ``omega``; free, ``V . n`` and ``Omega . n``.
        """
        N, eps = self.N, self.eps
        dX = np.zeros((N, 3))
        dX[2:] = eps * y[self.pos_idx]
        th = np.zeros(N - 1)
        th[1:] = eps * y[self.th_idx]
        Xd = np.zeros((N, 3))
        thd = np.zeros(N - 1)
        ed = None
        if yp is not None:
            Xd[2:] = eps * yp[self.pos_idx]
            thd[1:] = eps * yp[self.th_idx]
            # the material frame's spin beyond Omega . t: thetadot + the reference director's own (eq. psi_dot)
            thd += rod_energy.reference_spin(self.ref, dX, Xd, self.FREE_END != "node")
            if self.ie is not None:
                ed = np.asarray(yp[self.ie], float)
        V, Om, e, n, wrel = self.kinematics_of(y[self.kin_idx])
        if self.free:
            U, w = float(V @ n), float(Om @ n)
        else:
            U, w = float(y[self.iU]), float(y[self.iW])
        return State(self.ref.x + dX, dX, th, U, w, Xd, thd, V, Om, e, n, wrel, ed)

    def pack(self, X, th, U, w):
        """Axial motion: the unknowns from positions, twists, ``U`` and ``omega`` (free: :meth:`pack_state`)."""
        if self.free:
            raise ValueError("pack(X, th, U, w) is the axial layout; use pack_state(X, th, kin) in free motion")
        return self.pack_state(X, th, np.array([U, w]))

    def pack_state(self, X, th, kin):
        """The unknowns from positions ``X``, twists ``th`` and the kinematic block ``kin`` (non-dimensional)."""
        y = np.zeros(self.n)
        y[self.pos_idx] = (X[2:] - self.ref.x[2:]) / self.eps
        y[self.th_idx] = th[1:] / self.eps
        y[self.kin_idx] = kin
        return y

    # --- residual ---------------------------------------------------------
    def _single_call(self, y, yp) -> bool:
        """Whether the residual and the Jacobian at ``(y, yp)`` are one compiled call each
        (:mod:`rodsim.kernels.residual`, :mod:`rodsim.kernels.assemble`): the DAE's own RFT is its model, the
        state is real and the kernels are compiled; else the layered path (:meth:`hydro`, the rod's energy)."""
        return self.hydro is self._own_rft and np.isrealobj(y) and np.isrealobj(yp) and kernels.compiled()

    def residual(self, y, yp, out=None, drive=1.0):
        self.nres += 1
        r = np.empty(self.n) if out is None else out
        if self._single_call(y, yp):
            from .kernels.residual import rft_residual  # the rows below in one call, the same digits
            st, Ft, Tt = rft_residual(self, y, yp, r, self.kinematics_of(y[self.kin_idx]))
        else:
            st, N = self.unpack(y, yp), self.N
            Fn, T, Ft, Tt = self.hydro.loads(st.X, st.Xd, st.thd, st.V, st.Omega)
            g, Q = rod_energy.forces(self.ref, st.dX, st.th, T)  # elastic forces; the couples on the nodes
            r[self.pos_idx] = (Fn + Q - g[: 3 * N].reshape(N, 3))[2:]
            r[self.th_idx] = (T - g[3 * N :])[1:]
        if not self.free:
            r[self.iU], r[self.iW] = self.bal.axial(Ft[2], Tt[2], st.U, st.w, drive)
            return r
        r[self.bal_rows] = self.bal.free(Ft, Tt, st, drive)
        if self.ie is not None:
            # de/dt = -Omega x e (the lab torque direction seen from the turning body), rows x and y of its chart
            C = self.ref.e_chart
            if C is None:
                r[self.ie] = st.ed + np.cross(st.Omega, st.e)[:2]
            else:
                r[self.ie] = st.ed + np.cross(C.T @ st.Omega, C.T @ st.e)[:2]
        else:
            r[self.irel] = _head.head_torque(st.Omega[2] + st.omega_rel, self.a) - drive * self.sign_M
        return r

    # --- Jacobian ---------------------------------------------------------
    def _border_entries(self, st: State | None):
        """``(rows, cols, is_rate, values)`` of the kinematic rows beyond the filament's drag.

        The head's drag (its constant 6x6), the applied torque ``M e`` (its
        derivative at ``drive = 1``: the Jacobian does not follow the switch-on
        ramp, which only slows IDA's Newton during it), the orientation rows and
        the motor's head row. ``st = None``: the pattern only (made before the units; its values are not read).
        """
        rows, cols, rate, vals = [], [], [], []

        def add(r, c, v, is_rate=False):
            rows.append(r)
            cols.append(c)
            vals.append(v)
            rate.append(is_rate)

        if not self.free:
            dU = dW = 0.0
            if st is not None:
                dU = 1.0 if self.held else -_head.DRAG_FORCE * self.a
                if self.mode == "magnetic":
                    dW = -_head.DRAG_TORQUE * self.a**3
                elif self.mode == "motor":
                    dW = 0.0
                else:
                    dW = 1.0
            add(self.iU, self.iU, dU)
            add(self.iW, self.iW, dW)
            return rows, cols, rate, vals
        Rh = np.zeros((6, 6)) if st is None else _head.head_resistance(self.a)  # the pattern needs no values
        kc = self.kin_cols
        for k in range(6):
            for m in range(6):
                add(kc[k], kc[m], -Rh[k, m])
        if self.ie is not None:
            ix, iy = self.ie
            C = None if st is None else self.ref.e_chart
            if st is None:
                x = yv = ez = 0.0
                Om = np.zeros(3)
            elif C is None:
                x, yv, ez = st.e
                Om = st.Omega
            else:  # the chart's own components (rodsim.orientation)
                x, yv, ez = C.T @ st.e
                Om = C.T @ st.Omega
            # torque rows: d(sign(M) e)/d(x, y), e = C (x, y, e_z), e_z = sqrt(1 - x^2 - y^2)
            dex = np.array([1.0, 0.0, -x / ez if ez else 0.0]) * self.sign_M
            dey = np.array([0.0, 1.0, -yv / ez if ez else 0.0]) * self.sign_M
            if C is not None:
                dex, dey = C @ dex, C @ dey
            for c in range(3):
                add(kc[3 + c], ix, dex[c])
                add(kc[3 + c], iy, dey[c])
            # x row: xdot + Omega'_y e_z - Omega'_z y;  y row: ydot + Omega'_z x - Omega'_x e_z  (Omega' = C^T Omega)
            q = (1.0 / ez) if ez else 0.0
            # d(row)/d(Omega): the chart's components of Omega, Omega'_k = C[:, k] . Omega
            cx = np.array([0.0, ez, -yv]) if C is None else C @ np.array([0.0, ez, -yv])
            cy = np.array([-ez, 0.0, x]) if C is None else C @ np.array([-ez, 0.0, x])
            add(ix, ix, 1.0, True)
            add(ix, kc[4], cx[1])
            add(ix, kc[5], cx[2])
            add(ix, ix, -Om[1] * x * q)
            add(ix, iy, -Om[1] * yv * q - Om[2])
            add(iy, iy, 1.0, True)
            add(iy, kc[5], cy[2])
            add(iy, kc[3], cy[0])
            add(iy, ix, Om[2] + Om[0] * x * q)
            add(iy, iy, Om[0] * yv * q)
            # zero in the body frame's chart (C = I); in the pattern for every chart
            add(ix, kc[3], cx[0])
            add(iy, kc[4], cy[1])
        else:
            d = 0.0 if st is None else -_head.DRAG_TORQUE * self.a**3
            add(kc[5], self.irel, d)
            add(self.irel, kc[5], d)
            add(self.irel, self.irel, d)
        return rows, cols, rate, vals

    def _values(self, y, yp, parts=False):
        """Jacobian entries' values at ``(y, yp)`` in the order of the pattern (:func:`rodsim.assembly.values`)."""
        st = self.unpack(y, yp)
        return assembly.values(self, st, self._border_entries(st)[3], parts)

    def jacobian_data(self, y, yp):
        """``(dF/dy, dF/dyp)`` as CSC data arrays on :attr:`sparsity`."""
        self.njac += 1
        size = 2 * self.nnz + 1
        if self._single_call(y, yp):  # the same sums in the same order, without forming the values
            from .kernels.assemble import rft_jacobian_slots
            kin = self.kinematics_of(y[self.kin_idx])  # and the kinematic rows' entries at it, as data
            J = rft_jacobian_slots(self, y, yp, kin, self._border_entries(SimpleNamespace(e=kin[2], Omega=kin[1]))[3])
        else:  # the layered values at the unpacked state, summed into the slots
            st, compiled = self.unpack(y, yp), kernels.compiled()
            vals = assembly.values(self, st, self._border_entries(st)[3], parts=compiled)
            if compiled:
                from .kernels.scatter import scatter_parts
                J = scatter_parts(self._slot_all, size, vals)
            else:
                J = np.bincount(self._slot_all, weights=vals, minlength=size)
        return J[: self.nnz], J[self.nnz : 2 * self.nnz]

    def matrix(self, data):
        m = self.sparsity.copy()
        m.data = np.asarray(data, dtype=float).copy()
        return m

    # --- nonlocal hydrodynamics (issue 13): the exact Jacobian as a linear operator ------------------
    def jacobian_operator(self, y, yp, product: str = "auto"):
        """The exact ``(dF/dy, dF/dyp)`` at ``(y, yp)`` as :class:`rodsim.jacobian.JacobianOperator`
        (products, dense pencil), from the model's :meth:`~rodsim.hydro.base.HydroModel.linearize`
        (``product`` is passed on); for a model with ``jacobian = OPERATOR``, whose sparse
        :meth:`jacobian_data` is then its local approximation."""
        from .jacobian import JacobianOperator

        return JacobianOperator(self, y, yp, product)

    # --- rigid reference --------------------------------------------------
    def resistance(self, X=None) -> np.ndarray:
        """``R`` (6, 6), non-dimensional: the fluid's force and torque about the origin on the
        swimmer (filament and co-rotating head) moving rigidly with ``(V, Omega)`` are ``-R (V, Omega)``.

        ``X``: the shape (default the reference); the model's own resistance
        (:meth:`rodsim.hydro.base.HydroModel.resistance`, its ``R_swimmer``).
        """
        return self.hydro.resistance(self.ref.x if X is None else X)[1]

    def rigid_free(self) -> dict:
        """Free motion: the rigid reference shape's steady motion on this discretisation (non-dimensional).

        Magnetic: the torque direction ``e`` is the eigenvector of the rotation-torque
        block ``N`` of the mobility ``R^{-1}`` nearest the helix axis (``e_z > 0``),
        ``(V, Omega) = sign(M) R^{-1} (0, e)``, ``Omega = sign(M) n e`` exactly
        (``docs/free_motion.md``). Motor: ``(R - 8 pi a^3 e_6 e_6^T)(V, Omega) = (0,
        sign(M) e_z)`` and ``omega_rel`` from the head's axial balance.

        Returns ``V``, ``Omega``, ``e`` (magnetic) or ``None``, ``n`` (rotation axis),
        ``omega_rel``, ``kin`` (the kinematic block of the unknowns), ``nutation_rate``
        (magnetic: the rigid wobble pair is ``+-i`` this) and ``eigenvalues`` of ``N``.
        """
        if self._rigid is not None:
            return self._rigid
        if not self.free:
            raise ValueError("rigid_free() is the free motion's reference; axial: rigid_kinematics()")
        R = self.resistance()
        Mob = np.linalg.inv(R)
        sM = self.sign_M
        out = {}
        if self.mode == "magnetic":
            N = 0.5 * (Mob[3:, 3:] + Mob[3:, 3:].T)
            lam, vec = np.linalg.eigh(N)
            k = int(np.argmax(np.abs(vec[2])))
            e = vec[:, k] * (1.0 if vec[2, k] >= 0 else -1.0)
            V = sM * (Mob[:3, 3:] @ e)
            Om = sM * lam[k] * e
            i, j = [m for m in range(3) if m != k]
            out = dict(V=V, Omega=Om, e=e, n=e, omega_rel=0.0, kin=np.concatenate([V, Om, e[:2]]),
                       eigenvalues=lam, branch=k,
                       nutation_rate=math.sqrt(abs((lam[k] - lam[i]) * (lam[k] - lam[j]))))
        else:
            Rm = R.copy()
            Rm[5, 5] -= _head.DRAG_TORQUE * self.a**3
            Y = np.linalg.solve(Rm, np.array([0.0, 0.0, 0.0, 0.0, 0.0, sM]))
            V, Om = Y[:3], Y[3:]
            wrel = -sM / (_head.DRAG_TORQUE * self.a**3) - Om[2]
            n = Om / np.linalg.norm(Om) * (1.0 if Om[2] >= 0 else -1.0)
            out = dict(V=V, Omega=Om, e=None, n=n, omega_rel=float(wrel), kin=np.concatenate([V, Om, [wrel]]),
                       eigenvalues=None, branch=None, nutation_rate=math.nan)
        self._rigid = out
        return out

    def rigid_kinematics(self):
        """``(U0, omega0)`` of the undeformed discrete helix moving rigidly (non-dimensional).

        Free motion: ``U_mean = V . n`` and ``Omega . n`` of :meth:`rigid_free`.
        """
        if self.free:
            rg = self.rigid_free()
            return float(rg["V"] @ rg["n"]), float(rg["Omega"] @ rg["n"])
        X = self.ref.x
        Z = np.zeros_like(X)
        zt = np.zeros(self.N - 1)

        def rows(U, w):
            _, _, Ft, Tt = self.hydro.loads(X, Z, zt, (0.0, 0.0, U), (0.0, 0.0, w))
            return np.array(self.bal.axial(Ft[2], Tt[2], U, w))

        r0 = rows(0.0, 0.0)
        A = np.column_stack([rows(1.0, 0.0) - r0, rows(0.0, 1.0) - r0])
        U0, w0 = np.linalg.solve(A, -r0)
        return float(U0), float(w0)

    def initial_state(self, scale: float = 1.0) -> np.ndarray:
        """The rigid reference helix moving with its rigid kinematics, velocities times ``scale`` (the ramp).

        The orientation ``x, y`` (magnetic free) is the rigid steady one, not scaled:
        starting from ``e = e_z`` instead would excite the slowly decaying wobble
        with the rigid tilt (docs/free_motion.md).
        """
        if not self.free:
            U0, w0 = self.rigid_kinematics()
            kin = np.array([U0 * scale, w0 * scale])
        else:
            kin = self.rigid_free()["kin"].copy()
            kin[:6] *= scale
            if self.irel is not None:
                kin[6] *= scale
        return self.pack_state(self.ref.x, np.zeros(self.N - 1), kin)

    def rotation_rate(self, y) -> float:
        """``|Omega . n|``, the rotation rate about the rotation axis (axial: ``|omega|``), non-dimensional."""
        return abs(self.unpack(y).w)

    def wobble_rate(self, y) -> float | None:
        """Magnetic free: the rigid wobble frequency ``lambda0`` of the shape in ``y`` (non-dimensional), else None.

        ``lambda0 = sqrt|(n_k - n_i)(n_k - n_j)|`` from the eigenvalues of the
        rotation-torque mobility block of this shape's :meth:`resistance`, ``k``
        the branch nearest the current ``e`` (docs/free_motion.md, section 6):
        where the stability check looks for the wobble pair.
        """
        if self.ie is None:
            return None
        st = self.unpack(y)
        Mob = np.linalg.inv(self.resistance(st.X))
        lam, vec = np.linalg.eigh(0.5 * (Mob[3:, 3:] + Mob[3:, 3:].T))
        k = int(np.argmax(np.abs(vec.T @ st.e)))
        i, j = [m for m in range(3) if m != k]
        return math.sqrt(abs((lam[k] - lam[i]) * (lam[k] - lam[j])))

    def consistent_rates(self, y, drive=1.0):
        """Rates ``yp`` and algebraic unknowns (``V``, ``Omega`` / ``U``, ``omega``) consistent with the shape in ``y``.

        The residual is linear in the rates and in the algebraic unknowns at a
        fixed shape (and orientation), so one linear solve gives them exactly: sparse, or GMRES on the
        exact operator of a model with ``jacobian = OPERATOR`` (:func:`rodsim.steady.krylov.consistent_rates`).
        """
        if self.hydro.jacobian == OPERATOR:
            from .steady.krylov import consistent_rates

            return consistent_rates(self, y, drive=drive)
        from scipy.sparse.linalg import spsolve

        yp = np.zeros(self.n)
        Jy, Jyp = self.jacobian_data(y, yp)
        alg = np.zeros(self.n)
        alg[self.algebraic_idx] = 1.0
        K = self.matrix(Jyp) @ sp.diags(1.0 - alg) + self.matrix(Jy) @ sp.diags(alg)
        r = self.residual(y, yp, drive=drive)
        d = spsolve(sp.csc_matrix(K), -r)
        y = y.copy()
        d_alg = d[self.algebraic_idx]
        if not np.all(np.isfinite(d_alg)):
            # keep the shape finite (the outer ghost is algebraic too); the kinematics take the failure
            d_alg = np.where(np.isin(self.algebraic_idx, self.kin_idx), d_alg, 0.0)
        y[self.algebraic_idx] += d_alg
        yp = d * (1.0 - alg)
        return y, yp
