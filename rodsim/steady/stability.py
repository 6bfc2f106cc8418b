"""Linear stability of a steady state: the rightmost eigenvalue of the DAE pencil, and the one rule.

A perturbation ``v exp(lambda t)`` of the steady state ``y`` of ``F(y, yp) =
0`` satisfies ``(dF/dy + lambda dF/dyp) v = 0``. The algebraic rows (the
kinematics) give infinite eigenvalues, which are dropped.

Two ways to find the rightmost eigenvalue:

* dense QZ (:func:`scipy.linalg.eigvals` of the pencil): every eigenvalue,
  ``O(n^3)``, about 1 s at 201 nodes;
* sparse shift-invert (the default): the ``k`` eigenvalues nearest each shift
  ``sigma``, from the standard problem ``-(A + sigma B)^{-1} B v = v / (lambda
  - sigma)`` by ARPACK. The shifts are ``0`` (static loss of stability),
  ``i omega`` (a mode fixed in the lab frame appears at frequency ``omega`` in
  the co-rotating frame: the whirling instability) and, in magnetic free
  motion, ``i lambda0`` (the wobble pair: the precession of the torque
  direction about its steady value, ``lambda0`` the rigid body's nutation rate
  of the current shape, ``SwimmerDAE.wobble_rate``; docs/free_motion.md); the
  conjugate shifts are implied because the pencil is real.
  ``tests/test_stability.py`` checks the sparse rightmost eigenvalue against
  dense QZ on both sides of the loss of stability.

**The rule** (:func:`assess`). Each eigenvalue that decides the verdict (the
rightmost, and in magnetic free motion the wobble pair's) is refined by a
two-sided Rayleigh quotient and given an error bound :func:`eigen_error`:
``|d lambda| <= |u^H r| / |u^H B v| + ROUNDOFF eps (|u|^T (|A| + |lambda| |B|) |v|) / |u^H B v|``
(the refinement's own correction plus the componentwise condition number
times the round-off of the Jacobian's entries; ``u``, ``v`` the left and right
eigenvectors). (A rightmost eigenvalue with ``|Re lambda| >= RESOLVE_BAND |lambda|`` outside magnetic free motion
is resolved as ARPACK gives it: the measured error bounds are below ``1.6e-5 |lambda|``; its
``error`` is then ``None``.) Then

* ``stable``: ``Re lambda < -error`` for the rightmost eigenvalue (and the old
  margin ``Re lambda < STABLE_MARGIN |lambda|``);
* ``unstable``: ``Re lambda > error`` and ``Re lambda >= STABLE_MARGIN |lambda|``;
* ``neutral``: otherwise - the real part is within its error of zero, so neither
  decay nor growth is resolved (the wobble pair of a very stiff free swimmer:
  ``Re/Im ~ 1e-8``). A neutral steady state is not reported steady
  (``rodsim.status``: its stability could not be decided); the message gives
  ``Re lambda`` and the error.

When ARPACK fails for every shift, :func:`assess` falls back to dense QZ up to
:data:`DENSE_MAX` unknowns; beyond that the verdict is ``undecided``, and a
state whose stability is undecided is not reported steady.

**The stability stage** of a level (:func:`verdict`): a steady state keeps its status only when
:func:`assess` calls it stable (``numerics.check_stability``); the outcome is a :class:`Verdict`.

**Which levels are checked** (:func:`refined_unchecked`, ``numerics.stability_levels``): ``"all"``, every
level; ``"auto"``, the refined levels only when refinement could overturn the base level's verdict, i.e.
when the base level's :func:`base_margin` ``min (-(Re lambda + error) / |lambda|)`` over the deciding
eigenvalues is at most :data:`AUTO_MARGIN`. Otherwise a refined level records :func:`not_checked`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .. import deadline as _deadline
from ..hydro.base import OPERATOR, SPARSE
from ..status import NEUTRAL, NOT_CHECKED, NOT_STEADY, STABLE, STEADY, UNDECIDED, UNSTABLE, message

__all__ = ["growth_rate", "pencil", "is_stable", "assess", "assess_rebased", "Stability", "Verdict", "verdict", "STABLE_MARGIN",
           "DENSE_MAX", "eigen_error", "shifts", "ROUNDOFF", "AUTO_MARGIN", "base_margin", "refined_unchecked",
           "not_checked"]

#: ``Re lambda`` below this fraction of ``|lambda|`` counts as decaying (round-off of a neutral mode)
STABLE_MARGIN = 1e-9
#: dense QZ is the fallback up to this many unknowns (about 10 s at 2000 on one core)
DENSE_MAX = 2000
#: ARPACK's relative tolerance on the shift-inverted eigenvalues (they converge well below it here)
ARPACK_TOL = 1e-10


#: relative round-off assumed for each Jacobian entry, in units of eps_mach (eigen_error)
ROUNDOFF = 10.0
#: shift-invert keeps the Ritz values 1/(lambda - sigma) above this fraction of the largest
RITZ_FLOOR = 1e-6
#: column ordering of the complex LUs: the unknowns are already ordered node by node with the kinematic
#: border last (the bordered-banded structure of rodsim.linalg), so the natural order fills least. COLAMD
#: was pathological on one free-motion pencil (abf, 770 nodes, shift i omega: 490 ms against 12 ms, solves
#: 21 ms against 0.5 ms, the same fill)
PERMC = "NATURAL"


def is_stable(lam: complex) -> bool:
    """The one stability rule: ``Re lambda < STABLE_MARGIN |lambda|`` for the rightmost eigenvalue."""
    return bool(lam.real < STABLE_MARGIN * abs(lam))


#: a nonlocal model's pencil reuses an exact operator formed at a state this close (relative, max norm):
#: Newton-Krylov's last one, formed an update or two before convergence (eigenvalues move by as much)
OPERATOR_REUSE = 1e-6


def pencil(dae, y, operator=None):
    """``(A, B) = (dF/dy, dF/dyp)`` at ``y`` with zero rates: CSC matrices for an exact sparse Jacobian.

    For a model whose exact Jacobian is an operator (``HydroModel.jacobian = OPERATOR``, nonlocal
    drag, issue 13) the pencil is dense: the exact Jacobian operator's
    (:meth:`rodsim.swimmer.SwimmerDAE.jacobian_operator`) dense arrays; ``operator``
    (Newton-Krylov's last) is used when it was formed within :data:`OPERATOR_REUSE` of ``y``.
    """
    return PENCIL[dae.hydro.jacobian](dae, np.asarray(y, dtype=float), operator)


def _sparse_pencil(dae, y, operator):
    Jy, Jyp = dae.jacobian_data(y, np.zeros(dae.n))
    return dae.matrix(Jy).tocsc(), dae.matrix(Jyp).tocsc()


def _dense_pencil(dae, y, operator):
    zero = np.zeros(dae.n)
    if (operator is None or not np.array_equal(operator.yp, zero) or float(np.max(np.abs(operator.y - y)))
            > OPERATOR_REUSE * max(1.0, float(np.max(np.abs(y))))):
        operator = dae.jacobian_operator(y, zero)
    return operator.dense()


#: the pencil for each kind of Jacobian (:attr:`rodsim.hydro.base.HydroModel.jacobian`)
PENCIL = {SPARSE: _sparse_pencil, OPERATOR: _dense_pencil}


def _array(M):
    return M.toarray() if hasattr(M, "toarray") else np.asarray(M)


def _dense(A, B):
    import scipy.linalg as sla

    lam = _deadline.timed("qz", A.shape[0], sla.eigvals, _array(A), -_array(B), what="the dense QZ")
    return lam[np.isfinite(lam)]


#: where a deadline that runs out during the shift-invert products says it stopped
_SEARCH = "during the eigenvalue search"


def _shift_invert(A, B, sigma, k):
    from scipy.sparse.linalg import LinearOperator, eigs, splu

    dtype = complex if np.iscomplexobj(sigma) and sigma.imag != 0.0 else float
    if isinstance(A, np.ndarray):  # a dense pencil (nonlocal drag): dense LU
        import scipy.linalg as sla

        lud = _deadline.timed("lu_complex" if dtype is complex else "lu", A.shape[0], sla.lu_factor, A + sigma * B if
                              dtype is complex else A + sigma.real * B, check_finite=False, what="a shift-invert LU")

        def Bv(v):  # real B on a complex vector without a complex copy of B
            return B @ v if dtype is float else B @ v.real + 1j * (B @ v.imag)

        def dense_product(v):  # ARPACK's iterations: the deadline checked before each product
            _deadline.check(_SEARCH)
            return -sla.lu_solve(lud, Bv(v), check_finite=False)

        op = LinearOperator(A.shape, matvec=dense_product, dtype=dtype)
        v0 = np.random.default_rng(0).standard_normal(A.shape[0]).astype(dtype)
        mu = eigs(op, k=k, which="LM", return_eigenvectors=False, tol=1e-10, maxiter=5000, v0=v0)
        mu = mu[np.abs(mu) > 1e-12 * np.max(np.abs(mu))]
        return sigma + 1.0 / mu
    K = _shifted(A, B, sigma if dtype is complex else float(np.real(sigma)))
    lu = splu(K, permc_spec=PERMC)
    Bt = B.astype(dtype, copy=False)

    def product(v):  # ARPACK's iterations: the deadline checked before each product
        _deadline.check(_SEARCH)
        return -lu.solve(Bt @ v)

    op = LinearOperator(A.shape, matvec=product, dtype=dtype)
    # a fixed start vector: ARPACK's random one makes the last digits differ run to run
    v0 = np.random.default_rng(0).standard_normal(A.shape[0]).astype(dtype)
    mu = eigs(op, k=k, which="LM", return_eigenvectors=False, tol=ARPACK_TOL, maxiter=5000, v0=v0)
    # Ritz values far below the largest are round-off of the solves with A + sigma B (noise
    # ~ cond eps max|mu|: at a shift next to an eigenvalue they came out with positive real parts)
    mu = mu[np.abs(mu) > RITZ_FLOOR * np.max(np.abs(mu))]
    return sigma + 1.0 / mu


def _shifted(A, B, sigma):
    """``(A + sigma B).astype(dtype).tocsc()`` for CSC ``A``, ``B``, the same matrix bit for bit, without SciPy's
    general sparse sum when the two share one canonical pattern (the pencil's do: the DAE's fixed sparsity).

    SciPy adds two canonical matrices entry by entry (``a + sigma b``, the scalar product formed first) and
    keeps only the nonzero sums; here the same products and sums on the shared pattern, then the zeros
    dropped. ~1 ms less per shift at 770 nodes (three copies of the pattern fewer).
    """
    from scipy.sparse import csc_matrix

    if not (A.format == "csc" and B.format == "csc" and A.has_canonical_format and B.has_canonical_format
            and A.shape == B.shape and np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices)):
        return (A + sigma * B).astype(complex if np.iscomplexobj(sigma) else float).tocsc()
    K = csc_matrix((A.data + B.data * sigma, A.indices.copy(), A.indptr.copy()), shape=A.shape)
    K.eliminate_zeros()
    return K


#: the wobble shift sits this far (relative) from the rigid lambda0: in the stiff limit the pair tends to
#: i lambda0 itself, and a shift on an eigenvalue makes A + sigma B singular to round-off (measured: spurious
#: Ritz values with positive real parts at E x 1e4, backward errors 1e-9 .. 1e-7)
WOBBLE_OFFSET = 1e-3
#: a refined eigenvalue has converged when a further refinement moves it by less than this (relative)
REFINE_TOL = 1e-6
#: a rightmost eigenvalue with |Re| above this fraction of |lambda| is resolved without refinement (its
#: error bound measured at most 1.6e-5 |lambda| over presets, modes and stiffness: a 60x margin); below it,
#: and always for the wobble pair, the verdict uses the refined value and its error bound
RESOLVE_BAND = 1e-3


def shifts(dae, y, rates=None) -> list:
    """The shift-invert shifts: ``0``, ``i omega`` (``omega`` the rotation rate) and, magnetic free,
    ``i lambda0 (1 + WOBBLE_OFFSET)`` (``lambda0``: ``SwimmerDAE.wobble_rate``); ``rates``: ``(omega,
    lambda0)`` of ``y`` when already known."""
    w, lam0 = (dae.rotation_rate(y), dae.wobble_rate(y)) if rates is None else rates
    out = [0.0] + ([1j * w] if w > 0 else [])
    if lam0:
        out.append(1j * lam0 * (1.0 + WOBBLE_OFFSET))
    return out


def eigen_error(A, B, lam: complex, iterations: int = 3):
    """``(lambda', error)``: the eigenvalue nearest ``lam`` of the pencil ``(A, B)``, refined, and a bound on its error.

    Right and left eigenvectors ``v``, ``u`` by inverse iteration with ``A + lam B``
    (and its conjugate transpose); ``lambda' = lam - u^H (A + lam B) v / (u^H B v)``
    (the two-sided Rayleigh quotient). ``error`` is the size of that correction
    (what the eigen-solver left) plus ``ROUNDOFF eps`` times the componentwise
    condition ``|u|^T (|A| + |lambda| |B|) |v| / |u^H B v|`` (what round-off in the
    Jacobian's entries can move the eigenvalue by, to first order). Non-dimensional.
    """

    lam = complex(lam)
    K = _complex(A + lam * B)
    try:
        lu = _lu(K)
    except (RuntimeError, ValueError):  # exactly singular at lam: step off by a relative 1e-12
        lam = lam * (1 + 1e-12) + 1e-300
        K = _complex(A + lam * B)
        lu = _lu(K)
    Bc = B.astype(complex)
    rng = np.random.default_rng(1)
    v = rng.standard_normal(A.shape[0]) + 0j
    u = v.copy()
    for _ in range(iterations):
        v = lu.solve(Bc @ v)
        v /= np.linalg.norm(v)
        u = lu.solve(Bc.conj().T @ u, trans="H")
        u /= np.linalg.norm(u)
    den = np.vdot(u, Bc @ v)
    if den == 0 or not np.isfinite(den):
        return lam, float("inf")
    corr = -np.vdot(u, K @ v) / den
    cond = float(np.abs(u) @ (abs(A) @ np.abs(v) + abs(lam) * (abs(B) @ np.abs(v)))) / abs(den)
    return lam + corr, float(abs(corr) + ROUNDOFF * np.finfo(float).eps * cond)


def _complex(M):
    """``M`` as a complex CSC matrix, or a complex array for a dense (nonlocal) pencil."""
    return M.astype(complex) if isinstance(M, np.ndarray) else M.astype(complex).tocsc()


class _DenseLU:
    """``splu``'s ``solve(b, trans)`` for a dense matrix (a nonlocal model's pencil)."""

    def __init__(self, K):
        import scipy.linalg as sla

        self._lu = _deadline.timed("lu_complex" if np.iscomplexobj(K) else "lu", len(K), sla.lu_factor, K,
                                   check_finite=False)
        if not np.all(np.isfinite(self._lu[0])) or np.any(np.diag(self._lu[0]) == 0):
            raise ValueError("singular")

    def solve(self, b, trans="N"):
        import scipy.linalg as sla

        return sla.lu_solve(self._lu, b, trans={"N": 0, "T": 1, "H": 2}[trans], check_finite=False)


def _lu(K):
    from scipy.sparse.linalg import splu

    return _DenseLU(K) if isinstance(K, np.ndarray) else splu(K, permc_spec=PERMC)


def refined(A, B, lam: complex, rounds: int = 4):
    """:func:`eigen_error` repeated (Rayleigh-quotient iteration) until it moves ``lam`` by less than ``REFINE_TOL``.

    Returns ``(lambda, error, converged)``: a Ritz value that is not an eigenvalue of
    the pencil (ARPACK on an ill-conditioned shift) moves to the eigenvalue nearest it.
    """
    lam = complex(lam)
    err = float("inf")
    for _ in range(rounds):
        new, err = eigen_error(A, B, lam)
        moved = abs(new - lam)
        lam = complex(new)
        if moved <= REFINE_TOL * max(abs(lam), 1e-300):
            return lam, err, True
    return lam, err, False


def _confirmed_rightmost(A, B, lam, rounds: int = 6):
    """``(lambda, error)``: the rightmost of the candidates ``lam``, refined until it stays the rightmost.

    The rightmost Ritz value is refined (:func:`refined`); candidates within ``REFINE_TOL`` of the
    refined value or of its conjugate (the same eigenvalue found from another shift; the pencil is
    real) are that eigenvalue. When the refinement moves it left of another candidate, that one is
    refined next, and so on. A candidate whose refinement does not converge keeps its value with an
    infinite error (the verdict is then not resolved).
    """
    cands = [complex(x) for x in lam]
    done = {}
    for _ in range(rounds):
        i = int(np.argmax([c.real if k not in done or done[k][1] else -np.inf for k, c in enumerate(cands)]))
        if i in done:
            return cands[i], done[i][0]
        lr, err, ok = refined(A, B, cands[i])
        if ok:
            cands[i] = lr
            tol = REFINE_TOL * abs(lr)
            for k, c in enumerate(cands):
                if k != i and (abs(c - lr) <= tol or abs(c - lr.conjugate()) <= tol):
                    cands[k] = lr
                    done[k] = (err, False)  # the same eigenvalue: not a candidate of its own
        done[i] = (err if ok else float("inf"), True)
    i = int(np.argmax([c.real for c in cands]))
    return cands[i], done.get(i, (float("inf"), True))[0]


def _candidates(dae, y, A, B, dense_max, k, rates=None):
    if dae.n <= dense_max:
        lam = _dense(A, B)
    else:
        lam = []
        for sigma in shifts(dae, y, rates):
            try:
                lam.extend(_shift_invert(A, B, sigma, k))
            except Exception:  # noqa: BLE001 - ARPACK may fail to converge; assess() falls back
                continue
        lam = np.array(lam)
    return lam[np.isfinite(lam)] if len(lam) else lam


def growth_rate(dae, y, dense_max: int = 0, k: int = 6, *, all_eigenvalues: bool = False, refine: bool = True,
                operator=None):
    """Rightmost finite eigenvalue ``lambda`` (non-dimensional) of the DAE linearised at ``y``.

    Parameters
    ----------
    dae : :class:`rodsim.swimmer.SwimmerDAE`.
    y : steady state (scaled unknowns).
    dense_max : use dense QZ when ``dae.n <= dense_max`` (0: always sparse).
    k : eigenvalues per shift in the sparse method (:func:`shifts`).
    all_eigenvalues : return every eigenvalue found (array), not only the rightmost (unrefined).
    refine : sparse method: refine the rightmost eigenvalue (:func:`refined`) and confirm that it
        stays the rightmost. ARPACK's value from a shift very near it (``i omega`` and a mode at
        nearly ``omega``) can carry round-off of ``cond(A + sigma B) eps`` (measured: 1.7e-5
        against dense QZ on a Salmonella case with ``cond ~ 1e12``); the two-sided Rayleigh
        quotient with a fresh factorisation brings it to the round-off floor (there: 1.5e-7).

    Returns
    -------
    complex or None (when ARPACK converged for no shift).
    """
    A, B = pencil(dae, y, operator)
    lam = _candidates(dae, y, A, B, dense_max, k)
    if len(lam) == 0:
        return None
    if all_eigenvalues:
        return lam
    if refine and dae.n > dense_max:
        return _confirmed_rightmost(A, B, lam)[0]
    return complex(lam[np.argmax(lam.real)])


@dataclass(frozen=True)
class Stability:
    """Verdict on a steady state: ``verdict`` in ``stable | unstable | neutral | undecided``
    (:data:`rodsim.status.VERDICTS`).

    ``growth_rate`` [1/s] and ``growth_frequency`` [rad/s] of the rightmost
    eigenvalue (co-moving frame; ``None`` when undecided), ``error`` [1/s] the
    bound on its error (:func:`eigen_error`), ``method`` (``sparse``, ``dense``),
    ``message``, ``wall_time_s``. Magnetic free motion: ``wobble_growth_rate``,
    ``wobble_frequency``, ``wobble_error`` of the wobble pair (the eigenvalue
    nearest ``i lambda0``), ``wobble_rigid`` [rad/s] the rigid ``lambda0`` of the
    steady shape.
    """

    verdict: str
    growth_rate: float | None
    growth_frequency: float | None
    method: str
    message: str
    wall_time_s: float
    error: float | None = None
    wobble_growth_rate: float | None = None
    wobble_frequency: float | None = None
    wobble_error: float | None = None
    wobble_rigid: float | None = None

    @property
    def stable(self) -> bool | None:
        """``True`` / ``False`` for stable / unstable; ``None`` when neutral within error or undecided."""
        return None if self.verdict in (UNDECIDED, NEUTRAL) else self.verdict == STABLE

    def to_dict(self) -> dict:
        d = {"stable": self.stable, "verdict": self.verdict, "growth_rate": self.growth_rate,
             "growth_frequency": self.growth_frequency, "error": self.error, "method": self.method,
             "message": self.message, "wall_time_s": self.wall_time_s}
        if self.wobble_rigid is not None:
            d.update(wobble_growth_rate=self.wobble_growth_rate, wobble_frequency=self.wobble_frequency,
                     wobble_error=self.wobble_error, wobble_rigid=self.wobble_rigid)
        return d


def _verdict(cands) -> str:
    """The rule over ``(lambda, error)`` pairs (non-dimensional): stable / unstable / neutral."""
    if any(lam.real > err and not is_stable(lam) for lam, err in cands):
        return UNSTABLE
    if all(lam.real < -err and is_stable(lam) for lam, err in cands):
        return STABLE
    return NEUTRAL


_GROWTH_RATE = growth_rate  # the search itself (a patched module attribute takes the generic path)


def assess(dae, y, *, dense_max: int = DENSE_MAX, growth=None, operator=None, rates=None) -> Stability:
    """The stability verdict of the steady state ``y`` (SI rates); never raises.

    Sparse shift-invert first; when it finds nothing (ARPACK failed for every
    shift, or raised), dense QZ if ``dae.n <= dense_max``; otherwise
    ``undecided`` with the reason. ``growth`` is the eigenvalue search
    (default :func:`growth_rate`, looked up when called so that its failure
    can be injected in tests). The rightmost eigenvalue (and in magnetic free
    motion the wobble pair's, refined from the shift ``i lambda0``) is judged
    against its error bound by the rule of the module docstring. ``operator``: a nonlocal
    model's exact Jacobian operator near ``y`` (:func:`pencil`). ``rates``: ``(omega, lambda0)`` of ``y``
    (:class:`rodsim.steady.fields.View`) when the caller has them, else asked of the DAE here.
    """
    growth = growth_rate if growth is None else growth
    t0 = time.perf_counter()
    rate = dae.scales.rate
    lam, method, why, ritz, AB = None, "sparse", "", None, None
    try:
        if growth is _GROWTH_RATE:  # every Ritz value: a spurious rightmost one is replaced below
            # the rates once: the shifts and the wobble pair's search below
            if rates is None:
                rates = (dae.rotation_rate(y), dae.wobble_rate(y))
            AB = pencil(dae, y, operator)
            ritz = _candidates(dae, y, *AB, 0, 6, rates)
            ritz = ritz if len(ritz) else None
            lam = None if ritz is None else complex(ritz[np.argmax(ritz.real)])
        else:
            lam = growth(dae, y) if operator is None else growth(dae, y, operator=operator)
        if lam is None:
            why = "ARPACK did not converge for any shift"
    except Exception as e:  # noqa: BLE001 - the verdict records it
        why = f"sparse eigenvalue search raised {type(e).__name__}: {e}"
    if lam is None and dae.n <= dense_max:
        method = "dense"
        try:
            lam = growth(dae, y, dense_max=dae.n) if operator is None else growth(dae, y, dense_max=dae.n,
                                                                                 operator=operator)
        except Exception as e:  # noqa: BLE001
            why += f"; dense QZ raised {type(e).__name__}: {e}"
    if lam is None:
        msg = f"stability undecided: {why}" + ("" if dae.n <= dense_max else
                                                 f" (dense QZ not tried: {dae.n} unknowns > {dense_max})")
        return Stability(UNDECIDED, None, None, method, msg, time.perf_counter() - t0)
    wob = lam0 = None
    try:
        A, B = AB if AB is not None else pencil(dae, y, operator)
        lam0 = dae.wobble_rate(y) if rates is None else rates[1]
        err = None
        if abs(lam.real) >= RESOLVE_BAND * abs(lam) and not lam0:
            pass  # resolved as it stands (RESOLVE_BAND): the old rule, no refinement
        elif ritz is not None and method == "sparse":
            lam, err = _confirmed_rightmost(A, B, ritz)
        else:
            lam, err, _ = refined(A, B, lam)
        cands = [(lam, 0.0 if err is None else err)]
        if lam0:
            # the wobble pair: the Ritz value nearest i lambda0 (the search included that shift), refined
            # unless it is the rightmost one just refined (the usual case: the pair decays slowest)
            near = ritz if ritz is not None else _shift_invert(A, B, 1j * lam0 * (1.0 + WOBBLE_OFFSET), 2)
            near = np.where(near.imag < 0, near.conjugate(), near)
            lw = complex(near[np.argmin(np.abs(near - 1j * lam0))])
            if abs(lw - complex(lam.real, abs(lam.imag))) <= 1e-6 * abs(lw):
                lw, ew = complex(lam.real, abs(lam.imag)), err
            else:
                lw, ew, _ = refined(A, B, lw)
            if lw.imag < 0:
                lw = lw.conjugate()
            wob = (lw, ew)
            cands.append(wob)
    except Exception as e:  # noqa: BLE001 - without an error bound the verdict cannot be resolved
        wall = time.perf_counter() - t0
        return Stability(UNDECIDED, float(lam.real * rate), float(abs(lam.imag) * rate), method,
                         f"stability undecided: the eigenvalue's error bound failed ({type(e).__name__}: {e})", wall)
    word = _verdict(cands)
    wall = time.perf_counter() - t0
    g, f = lam.real * rate, abs(lam.imag) * rate
    ge = None if err is None else err * rate
    if word == NEUTRAL:
        lw, ew = max(cands, key=lambda c: c[0].real + c[1])
        msg = (f"neutral within error: eigenvalue {lw.real * rate:.4g} +- {ew * rate:.2g} 1/s at frequency "
               f"{abs(lw.imag) * rate:.4g} rad/s: its real part is not resolved against round-off, so neither "
               f"decay nor growth is shown ({method}")
    else:
        pm = "" if ge is None else f" +- {ge:.2g}"
        msg = f"{word}: rightmost eigenvalue {g:.4g}{pm} 1/s, frequency {f:.4g} rad/s ({method}"
    if wob is not None and word != NEUTRAL:
        msg += f"; wobble pair {wob[0].real * rate:.4g} +- {wob[1] * rate:.2g} 1/s at {wob[0].imag * rate:.4g} rad/s"
    msg += f"; sparse search failed: {why})" if why else ")"
    extra = {}
    if wob is not None:
        extra = dict(wobble_growth_rate=float(wob[0].real * rate), wobble_frequency=float(wob[0].imag * rate),
                     wobble_error=float(wob[1] * rate), wobble_rigid=float(lam0 * rate))
    return Stability(word, float(g), float(f), method, msg, wall, error=None if ge is None else float(ge),
                     **extra)


@dataclass(frozen=True)
class Verdict:
    """Outcome of the stability stage (:func:`verdict`): the level's ``status`` and ``message`` after the
    check, and the :class:`Stability` as a dict (empty when not checked)."""

    status: str
    message: str
    stability: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == STEADY


def assess_rebased(dae, y, **kw) -> Stability:
    """:func:`assess` of the steady state ``y`` in frames re-based at it (:func:`rodsim.rod.gauge.rebase`, the twist
    angles converted by :func:`rodsim.rod.gauge.convert_twist`), where the reference director's spin ``psi_dot``
    (eq. psi_dot of :mod:`rodsim.hydro.rft`) vanishes to first order: the eigenvalue of the DAE with the spin,
    whatever its gauge. Against :func:`assess` in the DAE's own gauge it checks the gauge invariance (equal but
    for the ghost edge's ``O(h^2)`` rate, docs/attractor.md 2.9). ``dae.ref`` is restored."""
    from ..rod import gauge

    own = dae.ref
    dae.ref = gauge.rebase(own, dae.unpack(y).X)
    try:
        return assess(dae, gauge.convert_twist(dae, y, own, dae.ref), **kw)
    finally:
        dae.ref = own


def verdict(dae, y, numerics, deadline: float, status: str, before: str, operator=None, rates=None) -> Verdict:
    """The stability stage: a steady state (``status``, ``before`` its message) checked by :func:`assess`.

    Not checked when the state is not steady or ``numerics.check_stability`` is off; past
    ``deadline`` the state is ``not_steady`` (the check was not made); an unstable, undecided or
    neutral state is ``not_steady`` with the reason. ``operator``: a nonlocal model's exact
    Jacobian operator near ``y`` (:func:`pencil`); ``rates``: ``(omega, lambda0)`` of ``y`` (:func:`assess`).
    """
    if status != STEADY or not numerics.check_stability:
        return Verdict(status, before)
    if time.perf_counter() > deadline:
        return Verdict(NOT_STEADY, message("late_stability", wall_time_max=numerics.wall_time_max))
    st = assess(dae, y, rates=rates) if operator is None else assess(dae, y, operator=operator, rates=rates)
    if st.verdict == UNSTABLE:
        return Verdict(NOT_STEADY, message("unstable", growth_rate=st.growth_rate,
                                           growth_frequency=st.growth_frequency, before=before), st.to_dict())
    if st.verdict == UNDECIDED:
        return Verdict(NOT_STEADY, message("undecided", why=st.message, before=before), st.to_dict())
    if st.verdict == NEUTRAL:
        return Verdict(NOT_STEADY, message("neutral", why=st.message, before=before), st.to_dict())
    return Verdict(status, before, st.to_dict())


#: ``numerics.stability_levels = "auto"``: a base level whose deciding eigenvalues all lie further than this
#: fraction of ``|lambda|`` left of the imaginary axis (error bound included) leaves its refined levels
#: unchecked. Measured (``scripts/stability_levels.py``: the main job with every level checked, and the four
#: presets; 339 cases, 677 refined levels): refinement moved the rightmost eigenvalue's real part by at most
#: 0.0365 |lambda_0| (abf under slender-body theory, 45 deg, 98 -> 386 nodes; median 0.0091, 99th percentile
#: 0.020); this margin is 11x that (docs/reliability.md, "Which levels are checked for stability").
AUTO_MARGIN = 0.4


def base_margin(st: dict) -> float | None:
    """``min (-(Re lambda + error) / |lambda|)`` over a level's deciding eigenvalues (the rightmost, and in
    magnetic free motion the wobble pair) from its stability record ``st`` (:meth:`Stability.to_dict`, SI);
    ``None`` unless the verdict is ``stable`` (an unstable, neutral or undecided level is not steady)."""
    if not st or st.get("verdict") != STABLE or st.get("growth_rate") is None:
        return None
    pairs = [(st["growth_rate"], st.get("growth_frequency") or 0.0, st.get("error") or 0.0)]
    if st.get("wobble_growth_rate") is not None:
        pairs.append((st["wobble_growth_rate"], st.get("wobble_frequency") or 0.0, st.get("wobble_error") or 0.0))
    out = []
    for g, f, e in pairs:
        size = float(np.hypot(g, f))
        if not size > 0.0 or not np.isfinite(size) or not np.isfinite(e):
            return None
        out.append(-(g + e) / size)
    return float(min(out))


def refined_unchecked(numerics, base_stability: dict) -> str:
    """Why the refined levels are not checked for stability, or ``""`` when they are.

    ``numerics.stability_levels = "all"`` (or ``check_stability`` off): ``""``. ``"auto"``: the reason
    when the base level's :func:`base_margin` exceeds :data:`AUTO_MARGIN`, else ``""``.
    """
    if not numerics.check_stability or numerics.stability_levels != "auto":
        return ""
    m = base_margin(base_stability)
    if m is None or m <= AUTO_MARGIN:
        return ""
    return (f"not checked: the base level's margin -(Re lambda + error)/|lambda| = {m:.3g} > {AUTO_MARGIN:g} "
            f"(numerics.stability_levels = auto; the base level is stable)")


def not_checked(reason: str) -> dict:
    """The stability record of a level left unchecked (:func:`refined_unchecked`): ``stable`` null,
    ``verdict`` :data:`rodsim.status.NOT_CHECKED`, ``message`` the reason."""
    return {"stable": None, "verdict": NOT_CHECKED, "growth_rate": None, "growth_frequency": None, "error": None,
            "method": None, "message": reason, "wall_time_s": 0.0}
