r"""A phase condition: continuation along a branch of solutions that form a continuous family.

Where the solutions at fixed parameters are not isolated but form a one-parameter
family (a group orbit: rotated or shifted copies of one state, all of the same
residual), ``F_u`` has a kernel ``r`` along the whole branch, every corrector step is
singular and plain continuation stalls. The extended system

    F(u, p) + sigma l = 0,    r . (u - u_ref) = 0,

in ``w = (u, sigma)`` picks one member of the family and is regular: ``l`` and ``r``
are the left and right singular vectors of the smallest singular value of ``F_u`` at a
reference solution ``u_ref``. On an exact family the multiplier ``sigma`` is zero, so
every point of the extended branch solves the original problem; ``sigma`` is recorded
as the measure ``phase_sigma`` to show it.

:func:`phase_fixed` builds the extended :class:`Problem` once; :func:`phase_data` gives
``l, r, u_ref`` at a solution as the problem's data, so a new reference reuses the
compiled kernels::

    X = phase_fixed(problem)
    branch = trace(X, np.concatenate([u, [0.0]]), "lam", params=values,
                   data=phase_data(problem, u, values))
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .kernels import jacobian_kernel
from .problem import Problem, as_param_dict

__all__ = ["phase_fixed", "phase_data"]


def phase_fixed(problem: Problem) -> Problem:
    """``problem`` with a phase condition: unknowns ``w = (u, sigma)``, ``n + 1`` of them.

    Its residual is ``(F(u, p) + sigma l, r . (u - u_ref))`` and its Jacobian
    ``[[F_u, l], [r^T, 0]]`` (from ``problem``'s own ``F_u``), with ``l, r, u_ref`` the data
    ``phase_l``, ``phase_r``, ``phase_u0`` (float64 ``(n,)``; zeros until
    :func:`phase_data` gives them). Parameters, units and measures are ``problem``'s (each
    measure read at ``u = w[:n]``), plus the measure ``phase_sigma``; the description is
    ``problem``'s with ``"phase_condition": True``.
    """
    n = problem.n_unknowns

    def residual(w, p):
        u, s = w[:n], w[n]
        F = problem.residual(u, p)
        return jnp.concatenate([F + s * p["phase_l"], jnp.reshape(p["phase_r"] @ (u - p["phase_u0"]), (1,))])

    def jacobian(w, p):
        J = problem.jac_u(w[:n], p)
        top = jnp.concatenate([J, p["phase_l"][:, None]], axis=1)
        bottom = jnp.concatenate([p["phase_r"], jnp.zeros(1)])[None, :]
        return jnp.concatenate([top, bottom], axis=0)

    measures = {k: (lambda m: lambda w, p: m(w[:n], p))(m) for k, m in problem.measures.items()}
    measures["phase_sigma"] = lambda w, p: w[n]
    zero = np.zeros(n)
    return Problem(residual=residual, n_unknowns=n + 1, params=dict(problem.params), measures=measures,
                   units=dict(problem.units), jacobian=jacobian,
                   description={**dict(problem.description), "phase_condition": True},
                   data={"phase_l": zero, "phase_r": zero, "phase_u0": zero})


def phase_data(problem: Problem, u, params) -> dict[str, np.ndarray]:
    """``{"phase_l", "phase_r", "phase_u0"}`` (float64 ``(n,)``) for :func:`phase_fixed`: the left
    and right singular vectors of the smallest singular value of ``F_u`` at the solution ``u``
    of ``problem`` at ``params``, and ``u`` itself."""
    J = np.asarray(jacobian_kernel(problem)(np.asarray(u), as_param_dict(problem.param_values(params))))
    U, s, Vt = np.linalg.svd(J)
    return {"phase_l": U[:, -1], "phase_r": Vt[-1], "phase_u0": np.asarray(u, dtype=np.float64)}
