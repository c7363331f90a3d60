r"""Directional derivatives of a function by central differences of the function itself.

For a smooth ``f`` of a pytree ``x`` and a tangent ``dx`` (same structure), with
``s = max|dx|`` (over every leaf), ``d = dx / s`` and the step
``h = step * max(1, max|x_i|)`` (the largest entry of ``x`` that ``dx`` moves):

    f'(x) dx  ~=  s (f(x + h d) - f(x - h d)) / (2 h),

with error ``(s h^2 / 6) |f'''(x)[d, d, d]|`` (truncation) plus about
``s eps |f(x)| / h`` (rounding, ``eps = 2.2e-16``): with the default ``step = 1e-5``
both are near ``1e-10`` of the derivative's scale.

Why: when ``f`` is itself a derivative (the Jacobian ``F_u`` of a shooting residual,
forward mode through the unrolled Runge-Kutta tableau), its exact directional
derivative is a nested forward-mode program several times larger than ``f``, and
XLA compiles it for a minute or more. The difference needs only ``f`` again,
evaluated at the two points in one ``vmap``-ped call: the compiled program grows by
one batched copy of ``f``.

:func:`differenced` wraps ``f`` in a :func:`jax.custom_jvp` whose tangent rule is the
difference above, so that any forward-mode derivative *through* ``f`` (``jax.jvp``,
``jax.jacfwd``) uses it. The rule is not linear in the tangent in JAX's sense (it
evaluates ``f`` at points that depend on it), so reverse mode (``jax.grad``) through
a differenced function is refused by JAX; forward mode is what the callers use.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["SECOND_DERIVATIVE_STEP", "differenced", "difference_step"]

#: relative step ``h / max(1, max|x|)`` of the central differences
SECOND_DERIVATIVE_STEP = 1e-5


def _inexact(leaf) -> bool:
    return jnp.issubdtype(jnp.result_type(leaf), jnp.inexact)


def difference_step(x, dx, step: float = SECOND_DERIVATIVE_STEP):
    """``(h, s)``: the step ``h = step * max(1, max|x_i|)`` over the entries that ``dx`` moves,
    and ``s = max|dx|`` (``s = 0`` for a zero tangent); traced scalars."""
    pairs = [(a, t) for a, t in zip(jax.tree.leaves(x), jax.tree.leaves(dx)) if _inexact(a)]
    size = jnp.asarray(1.0)
    s = jnp.asarray(0.0)
    for a, t in pairs:
        a, t = jnp.asarray(a), jnp.asarray(t)
        if a.size:
            size = jnp.maximum(size, jnp.max(jnp.where(t != 0, jnp.abs(a), 0.0)))
            s = jnp.maximum(s, jnp.max(jnp.abs(t)))
    return step * size, s


def differenced(fun, step: float = SECOND_DERIVATIVE_STEP):
    """``fun`` (of one pytree argument) with forward-mode derivatives by central differences.

    Returns ``g`` with ``g(x) = fun(x)`` and ``jax.jvp(g, (x,), (dx,))[1] =
    s (fun(x + h d) - fun(x - h d)) / 2h`` (module docstring; the two evaluations in one
    ``vmap``-ped call of ``fun``). Leaves of ``x`` that are not floating point carry no tangent.
    """

    @jax.custom_jvp
    def g(x):
        return fun(x)

    @g.defjvp
    def g_jvp(primals, tangents):
        (x,), (dx,) = primals, tangents
        h, s = difference_step(x, dx, step)
        inv = 1.0 / jnp.where(s > 0, s, 1.0)

        def shifted(a, t):
            if not _inexact(a):
                return jnp.stack([a, a])
            d = jnp.asarray(t) * inv
            return jnp.stack([a + h * d, a - h * d])

        both = jax.vmap(fun)(jax.tree.map(shifted, x, dx))
        y = fun(x)
        return y, (both[0] - both[1]) * (s / (2.0 * h))

    return g
