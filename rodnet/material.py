r"""Rigidity ratios of a strip with a rectangular cross section.

Normalising moments by the torsional rigidity ``GJ`` leaves two numbers per
strip (paper eq. ``coefficients``):

.. math::

    a = \frac{EI_1}{GJ} = \frac{1+\nu}{6\lambda}, \qquad
    b = \frac{EI_2}{GJ} = \frac{1+\nu}{6\lambda}\Big(\frac{w}{t}\Big)^2,

with ``EI_1 = E w t^3/12`` (bending about the width direction ``d1``),
``EI_2 = E w^3 t/12`` (bending about the thickness direction ``d2``) and
``GJ = \lambda G w t^3``, ``G = E/(2(1+\nu))``, ``\nu = 0.33``. Timoshenko's torsion
factor, truncated to the first ten terms as in the paper:

.. math::

    \lambda(r) = \frac13\Big(1 - \frac{192}{\pi^5}\frac1r
        \sum_{k=1}^{10}\frac{\tanh(\pi(2k-1)r/2)}{(2k-1)^5}\Big), \qquad r = w/t.

Two ways to give a strip's rigidities (both may depend on continuation
parameters through :class:`rodnet.params.Expr`):

* :class:`AspectRatio` ``(w_over_t)`` -> ``(a, b)`` by the formulas above
  (traceable, so ``w_over_t`` can be a continued parameter);
* :class:`Rigidities` ``(a, b)`` given directly.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from rodnet.errors import MaterialError
from rodnet.params import Expr, ExprLike, as_expr

__all__ = [
    "NU",
    "LAMBDA_TERMS",
    "timoshenko_lambda",
    "rigidity_ratios",
    "AspectRatio",
    "Rigidities",
    "Material",
    "material_from_json",
    "scene_material",
]

NU = 0.33
"""Poisson's ratio used throughout (paper section 3)."""

LAMBDA_TERMS = 10
"""Number of terms kept in Timoshenko's series (paper: k = 1..10)."""


def _check_aspect(w_over_t) -> None:
    if isinstance(w_over_t, jax.core.Tracer):
        return
    try:
        r = np.asarray(w_over_t, dtype=np.float64)
    except (TypeError, ValueError):
        raise MaterialError(f"w/t must be a positive finite number, got {w_over_t!r}") from None
    if not np.all(np.isfinite(r)) or not np.all(r > 0):
        raise MaterialError(f"w/t must be a positive finite number, got {w_over_t!r}")


def timoshenko_lambda(w_over_t, terms: int = LAMBDA_TERMS):
    """Timoshenko's torsion factor ``lambda(w/t)`` (``GJ = lambda G w t^3``).

    Args:
        w_over_t: width over thickness ``r > 0``; a Python/NumPy number
            (checked: ``ValueError`` for ``r <= 0`` or non-finite) or a JAX
            array/tracer (unchecked, differentiable).
        terms: number of series terms (default 10, the paper's choice).

    Returns:
        ``lambda``: a Python float for a Python/NumPy scalar input, else a
        float64 JAX array of the input's shape.
    """
    _check_aspect(w_over_t)
    concrete = not isinstance(w_over_t, (jax.Array, jax.core.Tracer))
    xp = np if concrete else jnp
    r = xp.asarray(w_over_t, dtype=xp.float64)
    k = xp.arange(1, terms + 1, dtype=xp.float64)
    odd = 2.0 * k - 1.0
    series = xp.sum(xp.tanh(xp.pi * odd * r[..., None] / 2.0) / odd**5, axis=-1)
    lam = (1.0 - 192.0 / xp.pi**5 / r * series) / 3.0
    if concrete and lam.ndim == 0:
        return float(lam)
    return lam


def rigidity_ratios(w_over_t=None, *, a=None, b=None, nu: float = NU):
    """The rigidity ratios ``(a, b) = (EI_1/GJ, EI_2/GJ)``.

    Either ``rigidity_ratios(w_over_t)`` (paper eq. coefficients) or
    ``rigidity_ratios(a=..., b=...)`` (returned unchanged after checking they
    are positive and finite). Floats in, floats out; JAX arrays in, JAX arrays out.

    Raises:
        ValueError: for ``w/t <= 0`` or non-finite, for non-positive or
            non-finite ``a``/``b``, or for a mixture of both forms.
    """
    if w_over_t is not None:
        if a is not None or b is not None:
            raise MaterialError("give either w_over_t or (a, b), not both")
        lam = timoshenko_lambda(w_over_t)
        a_ = (1.0 + nu) / (6.0 * lam)
        return a_, a_ * w_over_t**2
    if a is None or b is None:
        raise MaterialError("give w_over_t, or both a and b")
    for name, v in (("a", a), ("b", b)):
        if not isinstance(v, (jax.Array, jax.core.Tracer)):
            fv = float(v)
            if not math.isfinite(fv) or fv <= 0:
                raise MaterialError(f"rigidity ratio {name} must be a positive finite number, got {v!r}")
    if isinstance(a, (jax.Array, jax.core.Tracer)) or isinstance(b, (jax.Array, jax.core.Tracer)):
        return a, b
    return float(a), float(b)


@dataclasses.dataclass(frozen=True)
class AspectRatio:
    """Rigidities from the aspect ratio ``w/t`` (an :class:`Expr`, e.g. the parameter ``"w_over_t"``)."""

    w_over_t: Expr

    def __init__(self, w_over_t: ExprLike):
        object.__setattr__(self, "w_over_t", as_expr(w_over_t))

    def check(self, params: Mapping[str, float]) -> None:
        """``ValueError`` unless the default value of ``w/t`` is positive and finite."""
        _check_aspect(self.w_over_t.default(params))

    def __call__(self, p: Mapping[str, Any]):
        """``(a, b)`` as float64 JAX scalars (traced through ``p``)."""
        return rigidity_ratios(self.w_over_t(p))

    def to_json(self) -> dict:
        return {"kind": "aspect_ratio", "w_over_t": self.w_over_t.to_json()}


@dataclasses.dataclass(frozen=True)
class Rigidities:
    """Rigidity ratios ``a = EI_1/GJ`` and ``b = EI_2/GJ`` given directly (each an :class:`Expr`)."""

    a: Expr
    b: Expr

    def __init__(self, a: ExprLike, b: ExprLike):
        object.__setattr__(self, "a", as_expr(a))
        object.__setattr__(self, "b", as_expr(b))

    def check(self, params: Mapping[str, float]) -> None:
        rigidity_ratios(a=self.a.default(params), b=self.b.default(params))

    def __call__(self, p: Mapping[str, Any]):
        return self.a(p), self.b(p)

    def to_json(self) -> dict:
        return {"kind": "rigidities", "a": self.a.to_json(), "b": self.b.to_json()}


Material = AspectRatio | Rigidities


def material_from_json(obj: Mapping) -> Material:
    kind = obj.get("kind")
    if kind == "aspect_ratio":
        return AspectRatio(as_expr(obj["w_over_t"]))
    if kind == "rigidities":
        return Rigidities(as_expr(obj["a"]), as_expr(obj["b"]))
    raise MaterialError(f"unknown material kind {kind!r}")


def scene_material(w_over_t=None, *, a=None, b=None) -> tuple[Material, dict[str, float]]:
    """The strips' material of a scene and the parameter values it reads.

    ``a`` and ``b`` given (both or neither): ``Rigidities("a", "b")`` and
    ``{"a": a, "b": b}``; otherwise ``AspectRatio("w_over_t")`` and
    ``{"w_over_t": w_over_t}``. Raises ``ValueError`` for one of ``a, b`` alone and
    for values :func:`rigidity_ratios` refuses (w/t <= 0, non-finite).
    """
    if (a is None) != (b is None):
        raise MaterialError("give both a and b, or neither")
    if a is not None:
        a, b = rigidity_ratios(a=a, b=b)
        return Rigidities("a", "b"), {"a": a, "b": b}
    rigidity_ratios(w_over_t)  # ValueError for w/t <= 0 or non-finite
    return AspectRatio("w_over_t"), {"w_over_t": float(w_over_t)}
