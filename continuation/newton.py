"""Newton's method for ``F(u, p) = 0`` at fixed parameters, compiled once per problem.

The whole iteration runs inside :func:`jax.lax.while_loop`::

    u_{k+1} = u_k - F_u(u_k, p)^{-1} F(u_k, p)

until ``max|F| <= tol`` (converged), ``max_iter`` iterations, or a non-finite
iterate. Parameters are a traced dict of float64 scalars, so a new parameter
value reuses the compiled code; ``tol`` and ``max_iter`` are traced too.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .errors import ProblemError
from .problem import Problem

__all__ = ["NewtonResult", "newton", "newton_kernel"]


class NewtonResult(NamedTuple):
    """Result of :func:`newton`.

    Attributes:
        u: ``(n,)`` float64, the last iterate.
        residual_norm: ``max|F(u, p)|``.
        iterations: number of Newton updates taken.
        converged: whether ``residual_norm <= tol``.
    """

    u: jax.Array
    residual_norm: jax.Array
    iterations: jax.Array
    converged: jax.Array


def _newton_loop(problem: Problem, u0, p, tol, max_iter):
    def resid_norm(u):
        return jnp.max(jnp.abs(problem.residual(u, p)))

    def cond(state):
        u, r, k = state
        return (r > tol) & (k < max_iter) & jnp.isfinite(r)

    def body(state):
        u, _, k = state
        f = problem.residual(u, p)
        du = jnp.linalg.solve(problem.jac_u(u, p), f)
        u = u - du
        return u, resid_norm(u), k + 1

    u, r, k = jax.lax.while_loop(cond, body, (u0, resid_norm(u0), jnp.asarray(0)))
    return NewtonResult(u, r, k, r <= tol)


def newton_kernel(problem: Problem):
    """The compiled Newton solve of ``problem``: ``(u0, p, tol, max_iter) -> NewtonResult``."""
    kernel = problem._kernels.get("newton")
    if kernel is None:
        kernel = jax.jit(lambda u0, p, tol, max_iter: _newton_loop(problem, u0, p, tol, max_iter))
        problem._kernels["newton"] = kernel
    return kernel


def newton(problem: Problem, u0, params=None, *, tol: float = 1e-10, max_iter: int = 30) -> NewtonResult:
    """Solve ``F(u, p) = 0`` from ``u0`` with the parameters ``params``.

    Args:
        problem: the :class:`Problem`.
        u0: initial guess, shape ``(n,)``.
        params: parameter values overriding ``problem.params`` (names checked).
        tol: convergence threshold on ``max|F|``.
        max_iter: iteration limit.
    """
    p = problem.inputs(problem.param_values(params))
    u0 = jnp.asarray(np.asarray(u0, dtype=np.float64))
    if u0.shape != (problem.n_unknowns,):
        raise ProblemError(f"u0 has shape {u0.shape}, the problem has {problem.n_unknowns} unknowns")
    return newton_kernel(problem)(u0, p, jnp.asarray(np.float64(tol)), jnp.asarray(np.int32(max_iter)))
