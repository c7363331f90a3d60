"""The clamp: a node fixed in space, optionally moved by a prescribed motion."""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import jax.numpy as jnp

from rodnet.errors import NetworkError
from rodnet.network.kind import EndData, NodeKind, register_node_kind, unit_quaternion, vec3
from rodnet.params import Expr
from rodnet.rotations import rotate_about_d2

__all__ = ["Clamped"]


@register_node_kind
@dataclasses.dataclass(frozen=True)
class Clamped(NodeKind):
    """A node fixed in space: ``position`` (3 floats) and node ``frame`` (unit quaternion),
    optionally moved by a prescribed ``motion`` (3 ``Expr``, Cartesian): the node sits at
    ``position + motion(p)`` (a boundary displacement as a continuation parameter).

    Conditions per attached end ``j`` (7): ``X_j - position - motion`` and
    ``q_j - frame (x) about_d2(beta_j)``. (A load applied at a clamp is taken by the
    support and changes no equilibrium, so a clamp carries none.)
    """

    kind: ClassVar[str] = "clamped"
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    motion: tuple[Expr, Expr, Expr] | None = None

    def __post_init__(self):
        pos = tuple(float(v) for v in self.position)
        if len(pos) != 3 or not all(math.isfinite(v) for v in pos):
            raise NetworkError(f"a clamped position has 3 finite entries, got {self.position!r}")
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "frame", unit_quaternion(self.frame))
        if self.motion is not None:
            object.__setattr__(self, "motion", vec3(self.motion, "a clamp motion"))

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends

    def location(self, p):
        """``position + motion(p)``, float64 ``(3,)``."""
        x = jnp.asarray(self.position)
        if self.motion is not None:
            x = x + jnp.stack([e(p) for e in self.motion])
        return x

    def residual(self, ends: EndData, own, p):
        q_node = jnp.asarray(self.frame)
        target = rotate_about_d2(jnp.broadcast_to(q_node, ends.q.shape), ends.angle)
        dx = ends.x - self.location(p)
        return jnp.concatenate([dx, ends.q - target], axis=1).reshape(-1)

    def stability_constraints(self, ends, theta, X, p):
        """Every end keeps its frame and position: ``theta = 0``, ``X = const``."""
        cons = []
        for k, i in ends:
            cons += [theta(k, i), X(k, i)]
        return cons, 0.0

    def to_json(self) -> dict:
        out = {"kind": self.kind, "position": list(self.position), "frame": list(self.frame)}
        if self.motion is not None:
            out["motion"] = [e.to_json() for e in self.motion]
        return out
