"""The free rigid node: it moves and turns, the strips share the normal ``d2`` there."""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import jax.numpy as jnp
import numpy as np

from rodnet.errors import StabilityError
from rodnet.network.kind import ChartedEulerFrame, EndData, NodeKind, freeze_loads, loads_json, register_node_kind, \
    rigid_rows, unit_quaternion
from rodnet.params import Expr

__all__ = ["FreeRigid"]


@register_node_kind
@dataclasses.dataclass(frozen=True)
class FreeRigid(ChartedEulerFrame, NodeKind):
    """A rigid node free to move and rotate; the strips share the normal ``d2`` there.

    Own unknowns: ``(psi, theta, phi)``, 3-1-2 Euler angles of the node frame
    relative to a fixed ``chart`` frame: ``q_node = chart (x) q_312(psi, theta, phi)``.
    The default chart is the identity (the angles are the paper's). The angles lock
    at ``theta = +-pi/2``, where a turn about the node's ``d3`` is a turn in ``theta``;
    a state whose node has its chain direction turned by a quarter turn about ``d3``
    (a cell stood out of plane) sits on that lock, so such a node is given its own
    frame as its chart, which puts its angles at 0. Optional applied ``force`` and
    ``moment`` (3 ``Expr`` each, Cartesian); ``None`` means none and compiles nothing.
    Conditions (``7n+3``), in this order: force balance (3), moment balance (3),
    ``X_j - X_1`` for ``j = 2..n``, ``q_j - q_node (x) about_d2(beta_j)`` for ``j = 1..n``.
    """

    kind: ClassVar[str] = "free_rigid"
    force: tuple[Expr, Expr, Expr] | None = None
    moment: tuple[Expr, Expr, Expr] | None = None
    chart: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "chart", unit_quaternion(self.chart))
        freeze_loads(self)

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends + 3

    def residual(self, ends: EndData, own, p):
        return jnp.concatenate(rigid_rows(ends, self.frame(own), p, self.force, self.moment))

    def stability_constraints(self, ends, theta, X, p):
        """Every end turns and moves with the node: ``theta_j = theta_1``, ``X_j = X_1``; an
        applied force has the potential ``-F . X_1``."""
        k1, i1 = ends[0]
        cons = []
        for k, i in ends[1:]:
            cons += [theta(k, i) - theta(k1, i1), X(k, i) - X(k1, i1)]
        potential = 0.0
        if self.force is not None:
            potential = -jnp.dot(jnp.stack([e(p) for e in self.force]), X(k1, i1))
        return cons, potential

    def check_stability(self, p):
        """An applied moment has no potential in three dimensions: refused unless it vanishes at ``p``."""
        if self.moment is not None:
            m = np.asarray([float(e(p)) for e in self.moment])
            if np.any(m != 0.0):
                raise StabilityError(
                    f"an applied node moment {m.tolist()} has no potential in three dimensions; "
                    "the stability test handles applied forces only"
                )

    def to_json(self) -> dict:
        out: dict[str, Any] = {"kind": self.kind}
        if self.chart != (1.0, 0.0, 0.0, 0.0):
            out["chart"] = list(self.chart)
        return loads_json(self, out)
