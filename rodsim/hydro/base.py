"""The interface of a hydrodynamic model, with its capabilities declared on it (PyElastica's ``NoForces`` shape).

One small base class, every model a subclass: :class:`rodsim.hydro.rft.RFT` (Lighthill's local
drag), :class:`rodsim.hydro.mobility.MobilityModel` (any drag given by a nodal mobility with a
Faxen-coupled head) and its discretisation :class:`rodsim.hydro.sbt.SBT` (regularized Stokeslet
segments). The DAE (:mod:`rodsim.swimmer`) and the steady engine (:mod:`rodsim.steady`) talk to a
model through this interface only; nothing asks which model it is.

Variables (non-dimensional, :mod:`rodsim.scales`): node positions ``X`` (N, 3), their co-moving
rates ``Xd`` (N, 3), the spin rates ``thd`` (N-1,) of the material frames about the edge tangents
beyond ``Omega . t`` (the DAE's ``thetadot + psi_dot``, eq. psi_dot of :mod:`rodsim.hydro.rft`), and the rigid motion of the body frame: the
velocity ``V`` of its origin and the angular velocity ``Omega`` (3-vectors, body frame).

What every model supplies

* :meth:`HydroModel.loads` - the fluid's nodal forces, torques about the edge tangents and the
  filament's totals (beyond the isolated head's Stokes drag, which the balances add:
  :mod:`rodsim.hydro.head`);
* :meth:`HydroModel.jets` - the same loads as first-order jets over each stencil's local
  variables: the DAE's sparse Jacobian (exact for a local model, the preconditioner otherwise).

Declared capabilities (class attributes; the engine reads them, it never probes for methods)

=====================  ==========================================================================
``jacobian``           :data:`SPARSE`: the jets are the exact Jacobian (direct, banded linear
                       algebra everywhere); :data:`OPERATOR`: the exact Jacobian is the dense
                       operator of :meth:`linearize`, the jets its local approximation (Krylov
                       solves preconditioned by the jets' banded LU: Newton-Krylov, IDA's GMRES,
                       the dense stability pencil)
``error_expansion``    ``"even"``: the discretisation error expands in ``h^2, h^4, ...``
                       (Richardson extrapolation); ``"irregular"``: no clean power of ``h`` (the
                       finest level with a geometric-tail bound, :mod:`rodsim.steady.extrapolate`)
``lagging``            the model can be held at one shape (:meth:`freeze`, :meth:`lag_token`,
                       :meth:`lagged`): the lagged-mobility transient and Newton's cheap phase
``coarse_transient``   its residual is expensive enough that the transient runs at half the base
                       resolution and Newton finishes at the base (``rodsim.solve``)
=====================  ==========================================================================

Operators a model supplies (defaults here are those of a local model with an isolated head)

* :meth:`linearize` - the exact derivative of :meth:`loads` as a :class:`Linearization`
  (needed when ``jacobian = OPERATOR``);
* :meth:`resistance` - the rigid 6x6 resistance of the filament and of the whole swimmer, the
  one implementation behind ``--json``'s ``resistance``, the free motion's rigid reference and the
  theory's discrete resistance;
* :meth:`head_rate` - the head's steady rotation rate (head coupling: a motor-driven head's torque
  balance, with whatever flow the filament makes at the head);
* :meth:`freeze`, :meth:`lag_token`, :meth:`lagged` - holding the model at one shape (no-ops
  unless ``lagging``).

A new model (a wall, image systems, another discretisation of slender-body theory) is a subclass
that sets these attributes and overrides these methods; it adds no branch anywhere.
"""

from __future__ import annotations

import contextlib

import numpy as np

from . import head as _head

__all__ = ["HydroModel", "Linearization", "SPARSE", "OPERATOR", "EVEN", "IRREGULAR"]

#: ``HydroModel.jacobian``: the jets are the exact, sparse Jacobian
SPARSE = "sparse"
#: ``HydroModel.jacobian``: the exact Jacobian is the operator of :meth:`HydroModel.linearize`
OPERATOR = "operator"
#: ``HydroModel.error_expansion``: even powers of the node spacing
EVEN = "even"
#: ``HydroModel.error_expansion``: no clean power of the node spacing
IRREGULAR = "irregular"


class HydroModel:
    """A hydrodynamic model (see the module docstring for the capabilities and operators).

    Attributes every model has (defaults: no head): ``a`` the head radius (its centre is
    :func:`rodsim.hydro.head.centre`), ``motor`` whether the head turns at its own rate (a motor-driven body),
    ``motor_torque`` the torque the motor applies to the head (non-dimensional).
    """

    jacobian = SPARSE
    error_expansion = EVEN
    lagging = False
    coarse_transient = False

    a = 0.0
    motor = False
    motor_torque = 0.0

    @classmethod
    def mobility_size(cls, swimmer, N: int) -> int:
        """The unknowns ``n_M`` of the dense mobility this model solves on a rod of ``N`` nodes (before it is
        built: the resource preflight, :mod:`rodsim.preflight`); 0 for a local model (none)."""
        return 0

    # --- what every model supplies ----------------------------------------------------------
    def loads(self, X, Xd, thd, V, Omega):
        """``(F (N, 3), T (N-1,), F_total (3,), T_total (3,))``: nodal forces, torques about the
        edge tangents, and the filament's total force and torque about the body origin
        (``sum x_i x F_i + sum T_j t_j``), plus any change the filament makes to the head's drag."""
        raise NotImplementedError

    def jets(self, X, Xd, thd, V, Omega):
        """``((F, Tq) per node, (T, Tt) per edge)`` as :class:`rodsim.rod.jet.Jet`.

        ``F``, ``Tq = x_i x F_i`` and ``Tt = T_j t_j`` are 3-tuples of Jets. Node jets are over
        the :data:`rodsim.hydro.rft.N_NODE` local variables ``x_{i-1}, x_i, x_{i+1}, xdot_i, V,
        Omega``, edge jets over the :data:`rodsim.hydro.rft.N_EDGE` variables ``x_j, x_{j+1},
        s_j, Omega`` (edge ``j`` spins at ``Omega . t_j + s_j``; the DAE's ``s_j = thetadot_j + psi_dot_j``,
        eq. psi_dot of :mod:`rodsim.hydro.rft`, and :func:`rodsim.rod.energy.spin_jets` takes the jets on
        to its stencil).
        """
        raise NotImplementedError

    # --- operators ---------------------------------------------------------------------------
    def linearize(self, X, Xd, thd, V, Omega, product: str = "auto") -> "Linearization":
        """The exact derivative of :meth:`loads` at this state (a :class:`Linearization`).

        A model with ``jacobian = SPARSE`` has it in :meth:`jets` and need not supply this.
        """
        raise NotImplementedError(f"{type(self).__name__} has a sparse Jacobian: its jets are exact")

    def resistance(self, X):
        """``(R_filament, R_swimmer)`` (6, 6), non-dimensional, about the origin.

        For a rigid motion ``(U, Omega)`` (a material point at ``x`` moving at ``U + Omega x x``)
        the fluid's force and torque are ``-R (U, Omega)``: ``R_filament`` on the filament alone,
        ``R_swimmer`` on filament and co-rotating head (the head's 6x6 is
        :func:`rodsim.hydro.head.head_resistance`). Both include the spin drag about the edge
        tangents. Default: the columns of :meth:`loads` at zero shape rates, the frame moving
        with each unit rigid motion.
        """
        X = np.asarray(X, dtype=float)
        Z = np.zeros_like(X)
        zt = np.zeros(len(X) - 1)
        R = np.empty((6, 6))
        for k in range(6):
            Y = np.zeros(6)
            Y[k] = 1.0
            _, _, Ft, Tt = self.loads(X, Z, zt, Y[:3], Y[3:])
            R[:, k] = -np.concatenate([Ft, Tt])
        return R, R + _head.head_resistance(self.a)

    def head_rate(self, X, U: float, omega: float) -> float:
        """The head's steady rotation rate about z at the rigid motion ``U e_z``, ``omega e_z`` of
        shape ``X``: ``omega`` for a co-rotating head; a motor's head turns where its Stokes drag
        balances the motor's counter-torque (eq. TorqueBalancezBioHead), with no flow from the
        filament in this default."""
        if not self.motor:
            return float(omega)
        return _head.motor_head_rate(self.motor_torque, 1.0, self.a)  # mu = 1

    # --- lagging (no-ops unless ``lagging``) -------------------------------------------------
    def freeze(self, X=None) -> None:
        """Hold the model at shape ``X`` until released (``X = None``)."""

    def lag_token(self, X):
        """What :meth:`lagged` needs to hold the model at shape ``X`` later (the model is left as it was)."""
        return None

    def lagged(self, token):
        """Context manager: the model held at the shape of ``token`` (:meth:`lag_token`) inside it."""
        return contextlib.nullcontext()


class Linearization:
    """``d(loads)`` of a model at one state, applied to batches of directions.

    :meth:`apply` maps ``(dX (m, N, 3), dXd (m, N, 3), dthd (m, N-1), dV (m, 3), dOmega (m, 3))``
    to ``(dF (m, N, 3), dT (m, N-1), dF_total (m, 3), dT_total (m, 3))``; :meth:`apply_z` is the
    adapter for the z-only kinematics; :meth:`matrices_z` gives the derivative as dense matrices
    (the stability pencil).
    """

    def apply(self, dX, dXd, dthd, dV, dOmega, dMx=None):
        raise NotImplementedError

    def apply_z(self, dX, dXd, dthd, dU, domega, dMx=None):
        """:meth:`apply` for ``dV = dU e_z``, ``dOmega = domega e_z``: ``(dF, dT, dFz, dTz)``."""
        dU, domega = np.atleast_1d(np.asarray(dU, float)), np.atleast_1d(np.asarray(domega, float))
        z = np.array([0.0, 0.0, 1.0])
        dF, dT, dFt, dTt = self.apply(dX, dXd, dthd, dU[:, None] * z, domega[:, None] * z, dMx)
        return dF, dT, dFt[:, 2], dTt[:, 2]

    def matrices_z(self) -> dict:
        """The derivative for the z-only kinematics as dense matrices (keys as
        :meth:`rodsim.hydro.mobility.MobilityLinearization.matrices_z`)."""
        raise NotImplementedError

