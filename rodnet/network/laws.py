"""Angle laws of flexible joints: the moment a joint transmits as a function of its angle."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from rodnet.errors import NetworkError
from rodnet.params import Expr, ExprLike, as_expr

__all__ = ["AngleLaw", "register_angle_law"]

_LAWS: dict[str, tuple[Any, tuple[str, ...]]] = {}


def register_angle_law(name: str, coefficients: tuple[str, ...]):
    """Decorator: make ``fn(delta, **coefficients) -> moment`` a flexible-joint law named ``name``.

    ``fn`` is a JAX function of the joint angle ``delta`` (rad, relative to the joint's
    rest configuration given by the attach angles) and of the named ``coefficients``
    (float64 scalars, each stored as an :class:`Expr`, so a stiffness can be a
    continuation parameter). It returns the moment ``tau = dE/d delta`` the joint
    transmits about the shared normal (``E`` the joint's energy). Registered laws
    are JSON-describable as ``{"law": name, <coefficient>: value, ...}``.
    """

    def wrap(fn):
        _LAWS[name] = (fn, tuple(coefficients))
        return fn

    return wrap


@register_angle_law("linear", ("k", "rest"))
def _linear_law(delta, k, rest):
    """Linear torsional spring: ``tau = k (delta - rest)``."""
    return k * (delta - rest)


@register_angle_law("cubic", ("k", "k3", "rest"))
def _cubic_law(delta, k, k3, rest):
    """Hardening/softening spring: ``tau = k (delta - rest) + k3 (delta - rest)^3``."""
    d = delta - rest
    return k * d + k3 * d**3


@dataclasses.dataclass(frozen=True)
class AngleLaw:
    """A registered joint law (see :func:`register_angle_law`) with its coefficients.

    ``AngleLaw("linear", k=50.0)`` -- missing coefficients default to 0; every
    coefficient is an :class:`Expr` (a number or a parameter name).
    """

    name: str
    coefficients: tuple[tuple[str, Expr], ...]

    def __init__(self, name: str, **coefficients: ExprLike):
        if name not in _LAWS:
            raise NetworkError(f"unknown angle law {name!r}; registered laws: {', '.join(sorted(_LAWS))}")
        known = _LAWS[name][1]
        extra = sorted(set(coefficients) - set(known))
        if extra:
            raise NetworkError(f"angle law {name!r} has coefficients {list(known)}, not {extra}")
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "coefficients",
                           tuple((c, as_expr(coefficients.get(c, 0.0))) for c in known))

    def __call__(self, delta, p):
        fn = _LAWS[self.name][0]
        return fn(delta, **{c: e(p) for c, e in self.coefficients})

    def to_json(self) -> dict:
        return {"law": self.name, **{c: e.to_json() for c, e in self.coefficients}}

    @staticmethod
    def from_json(obj: Mapping) -> "AngleLaw":
        obj = dict(obj)
        name = obj.pop("law", None)
        return AngleLaw(name, **obj)
