"""The rotation-control node: a free rigid node whose turn about a fixed axis is prescribed or loaded."""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from rodnet.errors import NetworkError
from rodnet.network.kind import EndData, NodeKind, freeze_loads, loads_json, register_node_kind, rigid_rows, \
    unit_quaternion, unit_vector
from rodnet.params import Expr, as_expr
from rodnet.rotations import chart_angles, charted_frame, frame_with_d1, quat_conj, quat_mul, roll_about, \
    roll_gradient, rotation_matrix, twist_about, twist_gradient

__all__ = ["RotationControl"]


@register_node_kind
@dataclasses.dataclass(frozen=True)
class RotationControl(NodeKind):
    r"""A free rigid node whose rotation about a fixed ``axis`` is prescribed (or loaded).

    The node moves and rotates freely (the strips share the normal ``d2`` there, as at
    :class:`FreeRigid`) except that its *twist* about the spatial unit vector ``axis``
    ``a``, relative to the ``reference`` frame ``q_ref``, is controlled: with
    ``r = q_node (x) q_ref^*`` (the rotation from the reference to the node frame, in
    space) the twist is ``t = 2 atan2(a . v, w)`` (:func:`twist_about`). Exactly one of:

    * ``angle`` (an ``Expr``, rad): *rotation control*, ``t = angle``. The moment
      ``T g(r)`` (:func:`twist_gradient`; ``g = a`` for a pure twist) that holds the
      node there is one more unknown, ``torque`` -- a Lagrange multiplier: the work
      done on the node is ``T delta t``, so ``T = dE/d angle`` along an equilibrium
      family (``E`` the energy minus the work of dead loads). One more unknown,
      one more condition, ``2 (a . v cos(angle/2) - w sin(angle/2)) = 0`` (smooth,
      ``= t - angle`` to first order; ``2 sin((t - angle)/2)`` for unit ``r``).
    * ``torque`` (an ``Expr``): *moment control*: the conservative moment ``T g(r)``
      with ``T = torque(p)`` is applied; the twist is free. Together the two modes
      let a continuation twist a node by ``angle`` and then release it by
      continuing ``torque`` to 0 (or find ``T = 0`` on the rotation-controlled path).

    Own unknowns: 3-1-2 Euler angles ``(psi, theta, phi)`` of the node frame relative
    to ``base``: ``q_node = base (x) q_312(psi, theta, phi)``, where ``base`` is a frame
    with ``d1 = R e3 = a`` (the shortest turn of the identity). The Euler angles are
    singular where the node's ``d2`` is parallel to ``base``'s ``d1``, i.e. to ``a``;
    a twist about ``a`` keeps ``d2 . a`` fixed, so a node twisted about an axis
    across its normal (its chain direction ``d3``, say) never gets there, however
    far it turns. (A :class:`FreeRigid` node twisted about its ``d3`` meets its gimbal
    lock at a quarter turn.)

    Optional dead ``force`` and ``moment`` (3 ``Expr`` each, Cartesian) as at
    :class:`FreeRigid`. Conditions, in this order: force balance (3), moment balance
    ``sum sigma_j M_j + moment + T g = 0`` (3), ``X_j - X_1`` (``j = 2..n``),
    ``q_j - q_node (x) about_d2(beta_j)`` (``4n``), and in rotation control the
    twist condition (1): ``7n + 3`` or ``7n + 4``, equal to the unknowns.
    The stability test (:mod:`rodnet.stability`) has no rule for this kind: release
    the node and test the free network.
    """

    kind: ClassVar[str] = "rotation_control"
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    reference: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    angle: Expr | None = None
    torque: Expr | None = None
    force: tuple[Expr, Expr, Expr] | None = None
    moment: tuple[Expr, Expr, Expr] | None = None
    measure: str = "twist"
    base_axis: tuple[float, float, float] | None = None

    def __post_init__(self):
        object.__setattr__(self, "axis", unit_vector(self.axis, "a rotation-control axis"))
        object.__setattr__(self, "reference", unit_quaternion(self.reference))
        if self.measure not in ("twist", "roll"):
            raise NetworkError(f"a rotation-control measure is 'twist' or 'roll', got {self.measure!r}")
        if self.base_axis is not None:
            object.__setattr__(self, "base_axis", unit_vector(self.base_axis, "a base axis"))
        if (self.angle is None) == (self.torque is None):
            raise NetworkError("a rotation-control node takes exactly one of angle (rotation control: the torque "
                               "becomes an unknown) and torque (moment control: the twist is free), "
                               f"got angle={self.angle!r}, torque={self.torque!r}")
        for name in ("angle", "torque"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, as_expr(getattr(self, name)))
        freeze_loads(self)

    @property
    def controls_angle(self) -> bool:
        """True in rotation control (``angle`` given, ``torque`` an unknown)."""
        return self.angle is not None

    @property
    def base(self) -> tuple[float, float, float, float]:
        """The frame of the Euler angles: ``d1 = base_axis`` (default ``a``; see the class docstring)."""
        return frame_with_d1(np.asarray(self.axis if self.base_axis is None else self.base_axis))

    @property
    def unknown_names(self) -> tuple[str, ...]:
        return ("psi", "theta", "phi") + (("torque",) if self.controls_angle else ())

    @property
    def unknown_units(self) -> dict[str, str]:
        return {"psi": "rad", "theta": "rad", "phi": "rad", "torque": ""}

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends + 3 + (1 if self.controls_angle else 0)

    def frame(self, own) -> jax.Array:
        """The node frame ``q_node = base (x) q_312(psi, theta, phi)`` from the own unknowns."""
        return charted_frame(self.base, own)

    def relative(self, q_node) -> jax.Array:
        """``r = q_node (x) q_ref^*``, the rotation from the reference frame, in space."""
        return quat_mul(jnp.asarray(q_node, dtype=jnp.float64), quat_conj(jnp.asarray(self.reference)))

    def twist(self, q_node) -> jax.Array:
        """The controlled angle of the node frame from the reference (rad): the twist about
        ``axis`` (``measure="twist"``) or the roll relative to ``axis`` (``"roll"``), less the
        reference's roll."""
        if self.measure == "roll":
            return roll_about(q_node, self.axis) - roll_about(jnp.asarray(self.reference), self.axis)
        return twist_about(self.relative(q_node), self.axis)

    def gradient(self, q_node) -> jax.Array:
        """The gradient of :meth:`twist` with respect to a spatial rotation increment (3,)."""
        if self.measure == "roll":
            return roll_gradient(q_node, self.axis)
        return twist_gradient(self.relative(q_node), self.axis)

    def own_from_frame(self, q_node, torque: float = 0.0) -> np.ndarray:
        """The own unknowns that give the frame ``q_node`` exactly (its sign included),
        with ``torque`` appended in rotation control."""
        angles = list(chart_angles(self.base, q_node))
        return np.asarray(angles + ([float(torque)] if self.controls_angle else []), dtype=np.float64)

    def residual(self, ends: EndData, own, p):
        q_node = self.frame(own)
        torque = own[3] if self.controls_angle else self.torque(p)
        # the moment conjugate to the controlled angle joins the balance
        rows = rigid_rows(ends, q_node, p, self.force, self.moment, torque * self.gradient(q_node))
        if self.controls_angle:
            rows.append(self._angle_condition(q_node, self.angle(p))[None])
        return jnp.concatenate(rows)

    def _angle_condition(self, q_node, angle):
        """Zero iff the controlled angle equals ``angle`` (mod ``2 pi``), smooth in ``q_node``.

        Twist: ``2 (a . v cos(angle/2) - w sin(angle/2)) = 2 sin((t - angle)/2) |r|`` for
        ``r = (w, v)``, either sign of ``r``. Roll: ``b_2 cos(rho) - b_3 sin(rho) =
        sin(roll - rho) |(b_2, b_3)|`` with ``rho`` the reference roll plus ``angle``.
        """
        if self.measure == "roll":
            b = rotation_matrix(q_node).T @ jnp.asarray(self.axis)
            rho = roll_about(jnp.asarray(self.reference), self.axis) + angle
            return b[1] * jnp.cos(rho) - b[2] * jnp.sin(rho)
        r = self.relative(q_node)
        half = 0.5 * angle
        return 2.0 * (jnp.dot(jnp.asarray(self.axis), r[1:]) * jnp.cos(half) - r[0] * jnp.sin(half))

    def to_json(self) -> dict:
        out: dict[str, Any] = {"kind": self.kind, "axis": list(self.axis), "reference": list(self.reference)}
        if self.measure != "twist":
            out["measure"] = self.measure
        if self.base_axis is not None:
            out["base_axis"] = list(self.base_axis)
        for name in ("angle", "torque"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name).to_json()
        return loads_json(self, out)
