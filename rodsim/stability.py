"""Linear stability of a steady state: the rightmost eigenvalue of the DAE pencil.

A perturbation ``v exp(lambda t)`` of the steady state ``y`` of ``F(y, yp) =
0`` satisfies ``(dF/dy + lambda dF/dyp) v = 0``. The algebraic rows (``U``,
``omega``) give infinite eigenvalues, which are dropped. The steady state is
what time stepping settles on only when every finite ``lambda`` has
``Re lambda < 0``.

Two ways:

* dense QZ (:func:`scipy.linalg.eigvals` of the pencil): every eigenvalue,
  ``O(n^3)``, about 1 s at the default 201 nodes;
* sparse shift-invert (default in :func:`rodsim.solve.run`): the ``k``
  eigenvalues nearest each shift ``sigma``, from the standard problem
  ``-(A + sigma B)^{-1} B v = v / (lambda - sigma)`` by ARPACK. The shifts
  are ``0`` (static loss of stability) and ``i omega`` (a mode fixed in the
  lab frame appears at frequency ``omega`` in the co-rotating frame: the
  whirling instability); the conjugate shift is implied because the pencil is
  real. ``tests/test_stability.py`` checks the sparse rightmost eigenvalue
  against dense QZ on both sides of the loss of stability.
"""

from __future__ import annotations

import numpy as np

__all__ = ["growth_rate", "pencil"]


def pencil(dae, y):
    """``(A, B) = (dF/dy, dF/dyp)`` at ``y`` with zero rates, as CSC matrices."""
    Jy, Jyp = dae.jacobian_data(y, np.zeros(dae.n))
    return dae.matrix(Jy).tocsc(), dae.matrix(Jyp).tocsc()


def _dense(A, B):
    import scipy.linalg as sla

    lam = sla.eigvals(A.toarray(), -B.toarray())
    return lam[np.isfinite(lam)]


def _shift_invert(A, B, sigma, k):
    from scipy.sparse.linalg import LinearOperator, eigs, splu

    dtype = complex if np.iscomplexobj(sigma) and sigma.imag != 0.0 else float
    K = (A + sigma * B).astype(dtype).tocsc()
    lu = splu(K)
    Bt = B.astype(dtype)
    op = LinearOperator(A.shape, matvec=lambda v: -lu.solve(Bt @ v), dtype=dtype)
    # a fixed start vector: ARPACK's random one makes the last digits differ run to run
    v0 = np.random.default_rng(0).standard_normal(A.shape[0]).astype(dtype)
    mu = eigs(op, k=k, which="LM", return_eigenvectors=False, tol=1e-10, maxiter=5000, v0=v0)
    mu = mu[np.abs(mu) > 1e-12 * np.max(np.abs(mu))]
    return sigma + 1.0 / mu


def growth_rate(dae, y, dense_max: int = 0, k: int = 6):
    """Rightmost finite eigenvalue ``lambda`` (non-dimensional) of the DAE linearised at ``y``.

    Parameters
    ----------
    dae : :class:`rodsim.swimmer.SwimmerDAE`.
    y : steady state (scaled unknowns).
    dense_max : use dense QZ when ``dae.n <= dense_max`` (0: always sparse).
    k : eigenvalues per shift in the sparse method.

    Returns
    -------
    complex or None (when ARPACK converged for no shift).
    """
    A, B = pencil(dae, y)
    if dae.n <= dense_max:
        lam = _dense(A, B)
    else:
        w = abs(float(y[dae.iW]))
        lam = []
        for sigma in (0.0, 1j * w) if w > 0 else (0.0,):
            try:
                lam.extend(_shift_invert(A, B, sigma, k))
            except Exception:  # noqa: BLE001 - ARPACK may fail to converge; report what we have
                continue
        lam = np.array(lam)
    lam = lam[np.isfinite(lam)] if len(lam) else lam
    if len(lam) == 0:
        return None
    return complex(lam[np.argmax(lam.real)])
