"""The sliding clamp: a fixed frame, a position free along one axis under an axial force."""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from rodnet.errors import NetworkError
from rodnet.network.kind import EndData, NodeKind, register_node_kind, unit_quaternion, unit_vector
from rodnet.params import Expr, as_expr
from rodnet.rotations import rotate_about_d2

__all__ = ["SlidingClamp"]


@register_node_kind
@dataclasses.dataclass(frozen=True)
class SlidingClamp(NodeKind):
    """A clamp that slides along a fixed ``axis``: the frame is fixed, the position is
    fixed across the axis and free along it, under an applied axial ``force``.

    ``axis`` (3 floats, normalised on construction), ``position`` (a point of the
    line the node slides on), ``frame`` (unit quaternion) and ``force`` (an
    ``Expr``: the applied force is ``force * axis``). No own unknowns; conditions
    (``7n``), in this order: orientation ``q_j - frame (x) about_d2(beta_j)``
    (``4n``), ``X_j - X_1`` for ``j = 2..n``, the two components of
    ``X_1 - position`` across the axis (2) and the axial force balance
    ``axis . sum_j sigma_j N_j + force = 0`` (1). A compressive load on a strip
    whose ``1`` end sits here and that points along ``+axis`` is ``force < 0``.
    """

    kind: ClassVar[str] = "sliding_clamp"
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    force: Expr = Expr()

    def __post_init__(self):
        object.__setattr__(self, "axis", unit_vector(self.axis, "a sliding axis"))
        pos = tuple(float(v) for v in self.position)
        if len(pos) != 3 or not all(math.isfinite(v) for v in pos):
            raise NetworkError(f"a sliding clamp position has 3 finite entries, got {self.position!r}")
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "frame", unit_quaternion(self.frame))
        object.__setattr__(self, "force", as_expr(self.force))

    @property
    def across(self) -> np.ndarray:
        """Two unit vectors ``(2, 3)`` orthogonal to the axis and to each other."""
        ax = np.asarray(self.axis)
        helper = np.eye(3)[int(np.argmin(np.abs(ax)))]
        e1 = np.cross(ax, helper)
        e1 /= np.linalg.norm(e1)
        return np.stack([e1, np.cross(ax, e1)])

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends

    def residual(self, ends: EndData, own, p):
        q_node = jnp.asarray(self.frame)
        target = rotate_about_d2(jnp.broadcast_to(q_node, ends.q.shape), ends.angle)
        axis = jnp.asarray(self.axis)
        fsum = jnp.sum(ends.sign[:, None] * ends.force, axis=0)
        return jnp.concatenate([
            (ends.q - target).reshape(-1),
            (ends.x[1:] - ends.x[:1]).reshape(-1),
            jnp.asarray(self.across) @ (ends.x[0] - jnp.asarray(self.position)),
            (axis @ fsum + self.force(p))[None],
        ])

    def stability_constraints(self, ends, theta, X, p):
        """``theta = 0``, ``X_j = X_1``, ``X_1`` fixed across the axis; the axial force has the
        potential ``-f axis . X_1``."""
        k1, i1 = ends[0]
        cons = [theta(k, i) for k, i in ends]
        cons += [X(k, i) - X(k1, i1) for k, i in ends[1:]]
        cons.append(jnp.asarray(self.across) @ X(k1, i1))
        potential = -self.force(p) * jnp.dot(jnp.asarray(self.axis), X(k1, i1))
        return cons, potential

    def to_json(self) -> dict:
        return {"kind": self.kind, "axis": list(self.axis), "position": list(self.position),
                "frame": list(self.frame), "force": self.force.to_json()}
