"""Parameter expressions: a number, or an affine function of one named parameter.

Network data (strip-end angles, rigidities, loads, ...) may depend on the
continuation parameters ``p`` (a dict ``{name: float64 scalar}``). To keep
parameters *traced* (never static Python values, so that changing one never
recompiles), such data are stored as an :class:`Expr`

    value(p) = offset + coef * p[param]          (param is None: value = offset)

which is a frozen, hashable, JSON-able record evaluated inside the traced
residual.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, Union

import jax.numpy as jnp

from rodnet.errors import MissingParameterError, ParameterError, ParameterTypeError

__all__ = ["Expr", "as_expr", "ExprLike"]


@dataclasses.dataclass(frozen=True)
class Expr:
    """``offset + coef * p[param]``; a constant when ``param`` is ``None``.

    Attributes:
        offset: constant part (float).
        coef: multiplier of the parameter (float, ignored when ``param`` is None).
        param: name of the parameter in ``p`` or ``None``.
    """

    offset: float = 0.0
    coef: float = 0.0
    param: str | None = None

    def __post_init__(self):
        for name in ("offset", "coef"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                raise ParameterError(f"Expr.{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.param is not None and (not isinstance(self.param, str) or not self.param.isidentifier()):
            raise ParameterError(f"Expr.param must be an identifier or None, got {self.param!r}")

    @property
    def is_constant(self) -> bool:
        return self.param is None or self.coef == 0.0

    def __call__(self, p: Mapping[str, Any]):
        """The value, a float64 scalar (a JAX array when it depends on ``p``)."""
        if self.param is None:
            return jnp.asarray(self.offset, dtype=jnp.float64)
        if self.param not in p:
            raise MissingParameterError(f"parameter {self.param!r} is needed but not among {sorted(p)}")
        return self.offset + self.coef * jnp.asarray(p[self.param], dtype=jnp.float64)

    def default(self, params: Mapping[str, float]) -> float:
        """The value as a Python float for default parameter values ``params``."""
        if self.param is None:
            return self.offset
        return self.offset + self.coef * float(params[self.param])

    def to_json(self) -> Any:
        if self.param is None:
            return self.offset
        if self.offset == 0.0 and self.coef == 1.0:
            return self.param
        return {"offset": self.offset, "coef": self.coef, "param": self.param}

    @staticmethod
    def from_json(obj: Any) -> "Expr":
        return as_expr(obj)


ExprLike = Union[Expr, float, int, str, Mapping]


def as_expr(x: ExprLike) -> Expr:
    """A number -> constant; a string -> that parameter; a mapping -> ``Expr(**mapping)``."""
    if isinstance(x, Expr):
        return x
    if isinstance(x, bool):
        raise ParameterTypeError("a boolean is not a parameter expression")
    if isinstance(x, (int, float)):
        return Expr(offset=float(x))
    if isinstance(x, str):
        return Expr(coef=1.0, param=x)
    if isinstance(x, Mapping):
        return Expr(**dict(x))
    raise ParameterTypeError(f"cannot make a parameter expression from {x!r}")
