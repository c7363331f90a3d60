r"""Differentiable equilibria and special points, by the implicit function theorem.

An equilibrium ``u*(p)`` of ``F(u, p) = 0`` is a function of the parameters
wherever ``F_u`` is nonsingular. Differentiating ``F(u*(p), p) = 0``:

    F_u du* + F_p dp = 0      =>      du* = -F_u^{-1} (F_p dp).

:func:`equilibrium` computes ``u*`` with the compiled Newton solve of
:mod:`continuation.newton` (never differentiated through: its iterations carry
no derivative) and gives the result a ``jax.custom_jvp`` whose tangent rule is
the line above: one solve with the (structured) ``F_u`` at the converged point and
one forward-mode derivative of the residual in ``p``. The rule is linear in the
tangent ``dp``, so JAX transposes it for reverse mode as well (``jax.grad``:
``pbar = -F_p^T F_u^{-T} ubar``); forward mode (``jax.jvp``, ``jax.jacfwd``) needs no
reverse pass through the residual, which is the cheap choice for the few
design parameters of a strip network.

A *special point* is an equilibrium of a larger system. Folds and branch points
held by a symmetry are the regular solutions ``w* = (u, [delta], lam)`` of the
minimally augmented system of :func:`continuation.locus.augmented_problem`, so the
same rule differentiates them: :func:`special_point` returns ``w*(p)`` and its
last entry ``lam*(p)`` -- e.g. the angle ``gamma`` at B1 as a function of ``w/t``.
The bordering vectors (``locus_b``, ``locus_c``, ``locus_u0``) enter as data with
zero tangents: the singular point does not depend on them (``g = 0`` exactly
when ``F_u`` is singular, whatever borders keep the bordered matrix regular).

Every leaf of ``p`` (all parameters and data, float64) is differentiable. The
initial guess ``u_guess`` only selects which solution Newton finds and carries
no derivative. An unconverged solve is reported by ``converged`` (the caller
decides); its derivative is meaningless.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero

from .kernels import jacobian_kernel
from .locus import _augmented_start, augmented_problem, locus_data
from .newton import newton_kernel
from .problem import Problem

__all__ = ["Equilibrium", "equilibrium", "special_point", "special_point_inputs"]


class Equilibrium(NamedTuple):
    """Result of :func:`equilibrium` / :func:`special_point`.

    Attributes:
        u: ``(n,)`` float64, the converged unknowns; differentiable in ``p``.
        residual_norm: ``max|F(u, p)|`` (float64, zero derivative).
        iterations: Newton updates taken (float64, zero derivative).
        converged: ``1.0`` if ``residual_norm <= tol`` else ``0.0`` (float64, zero derivative).
    """

    u: jax.Array
    residual_norm: jax.Array
    iterations: jax.Array
    converged: jax.Array


def _implicit_solve(problem: Problem, tol: float, max_iter: int):
    """The ``custom_jvp`` solve ``(u_guess, p) -> (u*, stats)`` of ``problem``, cached on it."""
    key = ("implicit", float(tol), int(max_iter))
    cached = problem._kernels.get(key)
    if cached is not None:
        return cached
    kernel = newton_kernel(problem)
    tol_a = np.float64(tol)
    iters_a = np.int32(max_iter)

    # F_u and F_p dp compiled apart (F_u once per problem, shared by every caller of
    # ``jacobian_kernel``): under ``jax.jacfwd`` only the F_p dp kernel is batched.
    jac = jacobian_kernel(problem)

    def f_dp_kernel(names):
        """``F_p dp`` over the parameters ``names`` only (those with a nonzero tangent), compiled
        once per set of names: forward mode through the residual at fixed ``u`` (no reverse pass)."""
        k = ("implicit_fp", names)
        fp = problem._kernels.get(k)
        if fp is None:
            def f_dp(u, p, dp):
                sub = {n: p[n] for n in names}
                return jax.jvp(lambda q: problem.residual(u, {**p, **q}), (sub,), (dp,))[1]

            fp = problem._kernels[k] = jax.jit(f_dp)
        return fp

    # symbolic zeros: the tangent rule sees which parameters actually move (a design moves a
    # few; the rest of p, e.g. the bordering vectors of a special point, never enter F_p dp)
    @jax.custom_jvp
    def solve(u_guess, p):
        r = kernel(u_guess, p, jnp.asarray(tol_a), jnp.asarray(iters_a))
        stats = jnp.stack([r.residual_norm, r.iterations.astype(jnp.float64), r.converged.astype(jnp.float64)])
        return r.u, stats

    @functools.partial(solve.defjvp, symbolic_zeros=True)
    def solve_jvp(primals, tangents):
        u_guess, p = primals
        _, dp = tangents  # the guess carries no derivative
        u, stats = solve(u_guess, p)
        moving = {k: v for k, v in dp.items() if not isinstance(v, SymbolicZero)}
        if moving:
            names = tuple(sorted(moving))
            du = -jnp.linalg.solve(jac(u, p), f_dp_kernel(names)(u, p, {n: moving[n] for n in names}))
        else:
            du = jnp.zeros_like(u)
        return (u, stats), (du, jnp.zeros_like(stats))

    problem._kernels[key] = solve
    return solve


def equilibrium(problem: Problem, u_guess, p: dict, *, tol: float = 1e-11, max_iter: int = 30) -> Equilibrium:
    """The equilibrium ``u*(p)`` of ``problem`` near ``u_guess``, differentiable in ``p``.

    Args:
        problem: the :class:`Problem`.
        u_guess: ``(n,)`` float64 start of Newton's method (no derivative).
        p: the residual's input dict (``problem.inputs(...)``: every parameter and
            data array, float64); any leaf may be traced by ``jax.jvp``,
            ``jax.jacfwd`` or ``jax.grad``.
        tol: Newton's threshold on ``max|F|``.
        max_iter: Newton's iteration limit.

    Returns:
        :class:`Equilibrium`; ``u`` has the derivative ``-F_u^{-1} F_p``.
    """
    u, stats = _implicit_solve(problem, tol, max_iter)(jnp.asarray(u_guess, dtype=jnp.float64), p)
    return Equilibrium(u, stats[0], stats[1], stats[2])


def special_point_inputs(problem: Problem, param: str, kind: str, u, params: dict, multiplicity: int = 1, *,
                         second_derivatives: str = "forward"):
    """What :func:`special_point` needs, from a located special point of ``problem``.

    Args:
        problem: the base problem.
        param: the parameter in which the point is a fold or branch point (its
            value becomes the last unknown of the augmented system).
        kind: ``"fold"`` or ``"bp"`` (a branch point that a symmetry keeps generic).
        u: ``(n,)`` the base unknowns at (or near) the point.
        params: parameter values there (``{name: float}``, ``param`` included).
        multiplicity: 2 for a double branch point held by a symmetry.
        second_derivatives: how the augmented system differentiates ``F_u``
            (:func:`continuation.locus.augmented_problem`): ``"differences"`` (central
            differences of ``F_u``; forward mode only) or ``"forward"`` (nested forward
            mode, exact; reverse mode too).

    Returns:
        ``(augmented, w_guess, p)``: the augmented :class:`Problem`, its start
        ``(u, [delta = 0], lam)`` and its input dict (parameters and bordering data).
    """
    aug = augmented_problem(problem, param, kind, multiplicity, second_derivatives=second_derivatives)
    m = int(multiplicity)
    data = locus_data(problem, u, params, m, param=param)  # a double point: kernel bases aligned
    w_guess = _augmented_start(u, params, param, kind, m)
    return aug, jnp.asarray(w_guess), aug.inputs(aug.param_values(params), data)


def special_point(augmented: Problem, w_guess, p: dict, *, tol: float = 1e-11, max_iter: int = 30) -> Equilibrium:
    """A fold or symmetric branch point as a differentiable function of the other parameters.

    ``augmented`` is :func:`continuation.locus.augmented_problem` of the base
    problem (see :func:`special_point_inputs`); the result's ``u`` is
    ``w* = (u, [delta], lam)`` with ``lam = u[-1]`` the located value of the
    point's parameter, differentiable in every entry of ``p`` (e.g.
    ``d gamma_B1 / d (w/t)``) by the implicit function theorem on the augmented
    system, which is regular at a fold or at a transversal symmetric branch point.

    The derivative needs ``F_u`` differentiated (in the Jacobian of the augmented system and
    in ``F_p dp``): by nested forward mode with the default ``second_derivatives="forward"``
    of :func:`special_point_inputs` (exact; ``jax.grad`` too); with ``"differences"`` by
    central differences of ``F_u``, so the derivative carries their relative error (about
    ``1e-10``) and only forward mode (``jax.jvp``, ``jax.jacfwd``) is available.
    """
    return equilibrium(augmented, w_guess, p, tol=tol, max_iter=max_iter)
