"""The prescribed-frame node: free to move, its frame turned from a reference by a prescribed angle."""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import jax
import jax.numpy as jnp

from rodnet.network.kind import EndData, NodeKind, freeze_loads, loads_json, register_node_kind, rigid_rows, \
    unit_quaternion, unit_vector
from rodnet.params import Expr, as_expr
from rodnet.rotations import quat_mul

__all__ = ["PrescribedFrame"]


@register_node_kind
@dataclasses.dataclass(frozen=True)
class PrescribedFrame(NodeKind):
    r"""A node free to move whose frame is prescribed: ``q_node = q_axis(angle) (x) reference``.

    The frame is the ``reference`` frame (a unit quaternion) turned in space about the
    fixed unit ``axis`` by ``angle`` (an ``Expr``, rad, e.g. a continuation parameter);
    the position is free. The moment that holds the frame, ``M`` (Cartesian, applied
    on the node), is the node's own unknowns ``(Mx, My, Mz)`` -- the Lagrange
    multipliers of the three rotation constraints, in place of :class:`FreeRigid`'s
    Euler angles, so the count is :class:`FreeRigid`'s, ``7n + 3``, and no Euler angle
    can lock however far the frame turns. ``M . axis`` is the moment work-conjugate
    to ``angle``. Releasing the node: a :class:`FreeRigid` node with the dead moment
    ``M* release`` (``release`` from 1 to 0) and Euler angles of the same frame.

    Optional dead ``force`` (3 ``Expr``). Conditions, in this order: force balance (3),
    moment balance ``sum sigma_j M_j + M = 0`` (3), ``X_j - X_1`` (``j = 2..n``),
    ``q_j - q_node (x) about_d2(beta_j)`` (``4n``). The stability test has no rule for
    this kind.
    """

    kind: ClassVar[str] = "prescribed_frame"
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    reference: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    angle: Expr = Expr()
    force: tuple[Expr, Expr, Expr] | None = None

    def __post_init__(self):
        object.__setattr__(self, "axis", unit_vector(self.axis, "a prescribed-frame axis"))
        object.__setattr__(self, "reference", unit_quaternion(self.reference))
        object.__setattr__(self, "angle", as_expr(self.angle))
        freeze_loads(self, ("force",))

    @property
    def unknown_names(self) -> tuple[str, ...]:
        return ("Mx", "My", "Mz")

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends + 3

    def frame(self, p) -> jax.Array:
        """``q_axis(angle(p)) (x) reference``."""
        half = 0.5 * self.angle(p)
        turn = jnp.concatenate([jnp.cos(half)[None], jnp.sin(half) * jnp.asarray(self.axis)])
        return quat_mul(turn, jnp.asarray(self.reference))

    def residual(self, ends: EndData, own, p):
        return jnp.concatenate(rigid_rows(ends, self.frame(p), p, self.force, extra_moment=own[:3]))

    def to_json(self) -> dict:
        out: dict[str, Any] = {"kind": self.kind, "axis": list(self.axis), "reference": list(self.reference),
                               "angle": self.angle.to_json()}
        return loads_json(self, out, ("force",))
