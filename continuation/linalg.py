"""Dense linear algebra shared by the corrector and the test functions.

Everything here works on one LU factorisation ``P A = L U`` (LAPACK ``getrf``
through :func:`jax.scipy.linalg.lu_factor`):

* ``det_sign_logabs``: ``sign(det A)`` and ``log|det A|`` from the diagonal of
  ``U`` and the parity of the row permutation — the branch-point test function
  without overflow;
* ``eigs_nearest_zero``: the ``k`` eigenvalues of ``A`` closest to zero by
  shift-invert subspace iteration with ``A^{-1}`` applied through the same LU
  (cost ``O(iters * k * n^2)``, against ``O(n^3)`` for a full eigensolve), with a
  Rayleigh-Ritz step on the converged block.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.scipy.linalg import lu_factor, lu_solve

__all__ = ["lu_factor", "lu_solve", "det_sign_logabs", "eigs_nearest_zero", "smallest_singular_triplets"]


def det_sign_logabs(lu: jax.Array, piv: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(sign(det A), log|det A|)`` from ``lu_factor(A)``.

    ``det A = (-1)^{#swaps} prod_i U_ii``; ``piv[i] != i`` marks a row swap.
    A zero pivot gives sign 0 and ``log|det| = -inf``.
    """
    diag = jnp.diag(lu)
    swaps = jnp.sum(piv != jnp.arange(piv.shape[0], dtype=piv.dtype))
    parity = 1.0 - 2.0 * (swaps % 2)
    sign = parity * jnp.prod(jnp.sign(diag))
    return sign, jnp.sum(jnp.log(jnp.abs(diag)))


def eigs_nearest_zero(lu: jax.Array, piv: jax.Array, a: jax.Array, x0: jax.Array, iters: int = 12):
    """Eigenvalues of ``A`` nearest zero, by subspace iteration on ``A^{-1}``.

    Args:
        lu, piv: ``lu_factor(A)``, ``A`` of shape ``(n, n)``.
        a: ``A`` itself, ``(n, n)`` (for the Rayleigh-Ritz projection).
        x0: start block ``(n, p)``; a previous point's Ritz vectors make a warm start.
        iters: number of block inverse iterations.

    Returns:
        ``(lam, q, y, resid)``: ``lam`` complex ``(p,)`` Ritz values of ``A``
        sorted by modulus, ``q`` ``(n, p)`` an orthonormal basis of the
        converged subspace (real; the next point's warm start), ``y`` ``(n, p)``
        complex unit Ritz vectors in the order of ``lam``, ``resid`` ``(p,)``
        residual norms ``|A y - lam y|`` (accuracy indicator).

    The dominant eigenvalues of ``A^{-1}`` are the reciprocals of those of
    ``A`` nearest zero; the block converges like ``|lam_i / lam_{p+1}|^iters``.
    """

    def body(_, q):
        z = lu_solve((lu, piv), q)
        q, _ = jnp.linalg.qr(z)
        return q

    q, _ = jnp.linalg.qr(x0)
    q = jax.lax.fori_loop(0, iters, body, q)
    # Rayleigh-Ritz on A itself: small (p, p) eigenproblem q^T A q.
    h = q.T @ (a @ q)
    lam, w = jnp.linalg.eig(h)
    order = jnp.argsort(jnp.abs(lam))
    lam = lam[order]
    w = w[:, order]
    y = q.astype(lam.dtype) @ w
    y = y / jnp.linalg.norm(y, axis=0, keepdims=True)
    resid = jnp.linalg.norm(a.astype(lam.dtype) @ y - y * lam[None, :], axis=0)
    return lam, q, y, resid


def smallest_singular_triplets(lu: jax.Array, piv: jax.Array, x0: jax.Array, iters: int = 8):
    """The ``p`` smallest singular triplets of ``A`` through its LU.

    Subspace iteration with ``(A^T A)^{-1} = A^{-1} A^{-T}`` (two solves with the
    same factors per vector and iteration), then an SVD of the thin
    ``W = A^{-1} Q``: for ``A = U S V^T``, ``A^{-1} = V S^{-1} U^T``, so
    ``W = U_w S_w V_w^T`` gives ``sigma = 1 / S_w``, right singular vectors
    ``v = U_w`` and left singular vectors ``u = Q V_w``. Singular vectors of a
    real matrix are real, so they can be followed from point to point even
    where the eigenvalues of a non-normal ``A`` form complex pairs.

    Args:
        x0: ``(n, p)`` start block (warm start: the previous ``u`` basis).

    Returns:
        ``(sigma (p,), u (n, p), v (n, p))``, ``sigma`` ascending.
    """

    def body(_, q):
        z = lu_solve((lu, piv), lu_solve((lu, piv), q, trans=1))
        q, _ = jnp.linalg.qr(z)
        return q

    q, _ = jnp.linalg.qr(x0)
    q = jax.lax.fori_loop(0, iters, body, q)
    w = lu_solve((lu, piv), q)
    uw, sw, vwt = jnp.linalg.svd(w, full_matrices=False)
    sigma = 1.0 / sw  # ascending, as sw is descending
    return sigma, q @ vwt.T, uw
