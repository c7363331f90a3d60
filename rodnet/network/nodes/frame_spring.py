"""The frame-spring node: a free rigid node tied to a fixed frame by a conservative rotational spring."""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import jax
import jax.numpy as jnp

from rodnet.network.kind import ChartedEulerFrame, EndData, NodeKind, freeze_loads, loads_json, register_node_kind, \
    rigid_rows, unit_quaternion
from rodnet.params import Expr, as_expr
from rodnet.rotations import quat_conj, quat_mul

__all__ = ["FrameSpring"]


@register_node_kind
@dataclasses.dataclass(frozen=True)
class FrameSpring(ChartedEulerFrame, NodeKind):
    r"""A free rigid node tied to a fixed ``target`` frame by a rotational spring of ``stiffness`` ``k``.

    As :class:`FreeRigid` (own unknowns the Euler angles ``(psi, theta, phi)``, ``7n+3``
    conditions), plus the moment ``M_s = 2 k w v`` on the node, ``(w, v) = q_target (x)
    q_node^*`` (the rotation from the node to the target, in space): the restoring
    moment of the potential ``V = 2 k (1 - w^2) = k (1 - cos alpha)`` (``alpha`` the
    angle between the frames), so it is conservative: ``k sin(alpha)`` about the
    rotation axis. ``k -> infinity`` prescribes the frame, ``k = 0`` is the free node:
    continuing ``k`` (an ``Expr``) to 0 releases a node whose frame was prescribed
    (:class:`PrescribedFrame`) without the folds of a dead-moment release. Optional
    dead ``force`` (3 ``Expr``). The stability test has no rule for this kind.
    """

    kind: ClassVar[str] = "frame_spring"
    target: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    stiffness: Expr = Expr()
    force: tuple[Expr, Expr, Expr] | None = None
    chart: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "target", unit_quaternion(self.target))
        object.__setattr__(self, "chart", unit_quaternion(self.chart))
        object.__setattr__(self, "stiffness", as_expr(self.stiffness))
        freeze_loads(self, ("force",))

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends + 3

    def spring_moment(self, q_node, p) -> jax.Array:
        """``2 k w v`` for ``(w, v) = q_target (x) q_node^*`` (Cartesian, on the node)."""
        r = quat_mul(jnp.asarray(self.target), quat_conj(q_node))
        return 2.0 * self.stiffness(p) * r[0] * r[1:]

    def residual(self, ends: EndData, own, p):
        q_node = self.frame(own)
        return jnp.concatenate(rigid_rows(ends, q_node, p, self.force, extra_moment=self.spring_moment(q_node, p)))

    def to_json(self) -> dict:
        out: dict[str, Any] = {"kind": self.kind, "target": list(self.target), "stiffness": self.stiffness.to_json()}
        if self.chart != (1.0, 0.0, 0.0, 0.0):
            out["chart"] = list(self.chart)
        return loads_json(self, out, ("force",))
