r"""Networks of strips: nodes, node kinds, strips, and the well-posedness count.

Data model (all frozen dataclasses, JSON round-trippable):

* :class:`Strip` -- a strip: ``name``, ``material`` (:class:`rodnet.material.AspectRatio`
  or :class:`rodnet.material.Rigidities`), ``length`` and optional natural
  curvatures ``natural = (k1n, k2n, taun)`` (each an :class:`rodnet.params.Expr`).
* :class:`Attach` -- a strip end at a node: ``strip`` (name), ``end`` (``0`` or
  ``1``), ``angle`` ``beta`` (an ``Expr``, radians): the strip's frame at that end
  is the node frame turned about the shared normal ``d2`` by ``beta``,
  ``q_strip = q_node (x) (cos(beta/2), 0, -sin(beta/2), 0)``
  (:func:`rodnet.rotations.rotate_about_d2`).
* :class:`Node` -- ``name``, a node ``kind`` and the tuple of its ``ends``.
* :class:`Network` -- nodes, strips and an optional global gravity ``g``
  (load ``-g z_hat`` per unit length on every strip); validated on construction.

Node kinds (subclasses of :class:`NodeKind`) report their own scalar unknowns and
their number of conditions for ``n`` attached ends, and produce their residual
block from the attached end data (:class:`EndData`). A node with ``n`` ends
carries ``7 n`` strip unknowns (half of each strip's 14, paper section 4) plus
its own; it is *well posed* when that equals its condition count.

* :class:`Clamped` ``(position, frame)``: ``7n`` conditions, no unknowns:
  ``X_j = position`` (3) and ``q_j = frame (x) about_d2(beta_j)`` (4) per end.
* :class:`FreeRigid` ``(force=None, moment=None)``: unknowns ``(psi, theta, phi)``,
  the 3-1-2 Euler angles of the node frame (eq. eulerparameter); ``7n+3``
  conditions: force balance (3), moment balance (3), position continuity
  ``X_j = X_1`` (``3(n-1)``), orientation ``q_j = q_node (x) about_d2(beta_j)`` (``4n``).
  With one end at ``beta = 0`` the Euler angles are that strip's frame.
* :class:`SlidingClamp` ``(axis, position, frame, force)``: ``7n`` conditions, no
  unknowns: the frame is fixed, the position only across ``axis``; an applied
  axial ``force`` (an ``Expr``) balances the strips' axial forces.
* :class:`RotationControl` ``(axis, reference, angle | torque)``: a free rigid node
  whose twist about ``axis`` is prescribed by ``angle`` (the work-conjugate moment
  ``torque`` one more unknown, the twist one more condition: ``7n+4``) or loaded by
  a prescribed ``torque`` (``7n+3``); for twisting a node by a continuation
  parameter and releasing it.
* :class:`PrescribedFrame` ``(axis, reference, angle)``: a node free to move whose frame
  is the reference turned about ``axis`` by ``angle``; own unknowns the holding moment
  ``(Mx, My, Mz)`` (``7n+3``).
* :class:`FrameSpring` ``(target, stiffness)``: a free rigid node tied to a fixed frame
  by a conservative rotational spring (``7n+3``); ``stiffness -> 0`` releases it.

Sign conventions: ``N(s)``, ``M(s)`` are the force and moment exerted by the
material at ``s+`` on the material at ``s-`` (so that ``N' + f = 0``). At a
``0`` end the node is the ``s-`` side: the strip acts on the node with
``+N(0), +M(0)``; at a ``1`` end with ``-N(1), -M(1)``. Node balance:
``sum_j sigma_j N_j + F_applied = 0``, ``sum_j sigma_j M_j + M_applied = 0``
(all ends meet at the node centre, so no lever arms), ``sigma = +1`` for a ``0``
end and ``-1`` for a ``1`` end. ``N = N1 d1 + N2 d2 + N3 d3`` and
``M = a (k1-k1n) d1 + b (k2-k2n) d2 + (tau-taun) d3`` are used in Cartesian
components (:func:`rodnet.strip.force_cartesian`, :func:`rodnet.strip.moment_cartesian`).

Later kinds (pin, flexible, ...) subclass :class:`NodeKind` and register with
:func:`register_node_kind`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rodnet.material import AspectRatio, Material, Rigidities, material_from_json
from rodnet.params import Expr, ExprLike, as_expr
from rodnet.rotations import directors, euler312_to_quat, quat_conj, quat_mul, quat_to_euler312_same_sign, \
    rotate_about_d2, rotation_matrix
from rodnet.strip import SLICE_Q, SLICE_X, StripParams, force_cartesian, moment_cartesian

__all__ = [
    "NetworkError",
    "Attach",
    "EndData",
    "NodeKind",
    "Clamped",
    "FreeRigid",
    "SlidingClamp",
    "RotationControl",
    "PrescribedFrame",
    "FrameSpring",
    "twist_about",
    "twist_gradient",
    "roll_about",
    "roll_gradient",
    "Pin",
    "Flexible",
    "AngleLaw",
    "register_angle_law",
    "Node",
    "Strip",
    "Network",
    "register_node_kind",
    "STRIP_END_UNKNOWNS",
]

STRIP_END_UNKNOWNS = 7
"""Unknowns a strip end brings to its node: 14 per strip (13 states + mu), split evenly."""


class NetworkError(ValueError):
    """An ill-posed or malformed network, with the node or strip named."""


# ----------------------------------------------------------------------------- ends
@dataclasses.dataclass(frozen=True)
class Attach:
    """The ``end`` (0 or 1) of strip ``strip`` at a node, at ``angle`` about the shared normal.

    ``qsign`` (+1 or -1) is the sign with which the strip's quaternion meets the
    node's: the node conditions use ``qsign * q_strip``. Both signs describe the same
    rotation, but the quaternion field along a strip path is continuous, so where a
    closed loop of strips has turned its frames by an odd multiple of ``2 pi``
    (a ring closing at its clamp) the arriving quaternion is ``-q``; ``qsign = -1``
    there keeps the conditions smooth and satisfiable.
    """

    strip: str
    end: int
    angle: Expr = Expr()
    qsign: int = 1

    def __init__(self, strip: str, end: int, angle: ExprLike = 0.0, qsign: int = 1):
        if end not in (0, 1) or isinstance(end, bool):
            raise NetworkError(f"strip {strip!r}: an end is 0 or 1, got {end!r}")
        if qsign not in (1, -1) or isinstance(qsign, bool):
            raise NetworkError(f"strip {strip!r}: qsign is +1 or -1, got {qsign!r}")
        object.__setattr__(self, "strip", str(strip))
        object.__setattr__(self, "end", int(end))
        object.__setattr__(self, "angle", as_expr(angle))
        object.__setattr__(self, "qsign", int(qsign))

    def to_json(self) -> dict:
        out = {"strip": self.strip, "end": self.end, "angle": self.angle.to_json()}
        if self.qsign != 1:
            out["qsign"] = self.qsign
        return out


class EndData(NamedTuple):
    """The strip ends attached to one node, stacked over the node's ``n`` ends (float64).

    Attributes:
        x: positions ``(n, 3)``.
        q: quaternions ``(n, 4)``.
        force: contact forces ``N`` in Cartesian components ``(n, 3)``.
        moment: contact moments ``M`` in Cartesian components ``(n, 3)``.
        sign: ``(n,)``, ``+1`` for a ``0`` end, ``-1`` for a ``1`` end.
        angle: ``(n,)`` the ends' angles ``beta`` about ``d2`` (evaluated from ``p``).
    """

    x: jax.Array
    q: jax.Array
    force: jax.Array
    moment: jax.Array
    sign: jax.Array
    angle: jax.Array


# ----------------------------------------------------------------------------- node kinds
_KINDS: dict[str, type] = {}


def register_node_kind(cls):
    """Class decorator: make a node kind known to :meth:`Network.from_json` by ``cls.kind``."""
    _KINDS[cls.kind] = cls
    return cls


class NodeKind:
    """Base class of node kinds. Subclasses are frozen dataclasses and define:

    * ``kind`` (class attribute, a name for JSON and messages);
    * ``unknown_names`` -> the node's own scalar unknowns (default none);
    * ``unknown_units`` -> ``{name: "rad"|""}``;
    * ``n_conditions(n_ends)`` -> number of conditions;
    * ``residual(ends, own, p)`` -> ``(n_conditions,)`` float64.
    """

    kind: ClassVar[str] = "abstract"

    @property
    def unknown_names(self) -> tuple[str, ...]:
        return ()

    @property
    def unknown_units(self) -> dict[str, str]:
        return {}

    def n_unknowns(self, n_ends: int) -> int:
        """Unknowns at the node: ``7 n_ends`` from the strips plus the node's own."""
        return STRIP_END_UNKNOWNS * n_ends + len(self.unknown_names)

    def n_conditions(self, n_ends: int) -> int:  # pragma: no cover - abstract
        raise NotImplementedError

    def residual(self, ends: EndData, own: jax.Array, p: Mapping) -> jax.Array:  # pragma: no cover
        raise NotImplementedError

    def to_json(self) -> dict:
        return {"kind": self.kind}


def _unit_quaternion(frame) -> tuple[float, float, float, float]:
    q = tuple(float(v) for v in frame)
    if len(q) != 4 or not all(math.isfinite(v) for v in q):
        raise NetworkError(f"a frame quaternion has 4 finite entries, got {frame!r}")
    n = math.sqrt(sum(v * v for v in q))
    if abs(n - 1.0) > 1e-12:
        raise NetworkError(f"a frame quaternion must have unit norm, got |q| = {n!r}")
    return q


def _vec3(v, what) -> tuple[Expr, Expr, Expr]:
    v = tuple(as_expr(e) for e in v)
    if len(v) != 3:
        raise NetworkError(f"{what} has 3 components, got {len(v)}")
    return v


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
        object.__setattr__(self, "frame", _unit_quaternion(self.frame))
        if self.motion is not None:
            object.__setattr__(self, "motion", _vec3(self.motion, "a clamp motion"))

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

    def to_json(self) -> dict:
        out = {"kind": self.kind, "position": list(self.position), "frame": list(self.frame)}
        if self.motion is not None:
            out["motion"] = [e.to_json() for e in self.motion]
        return out


def _rigid_rows(ends: EndData, q_node, p, force=None, moment=None, extra_moment=None) -> list:
    """The conditions of a rigid node whose frame is ``q_node``: force balance (3, with the
    applied ``force``), moment balance (3, with the applied ``moment`` and ``extra_moment``, a
    traced ``(3,)`` such as a spring's or a constraint's moment), ``X_j - X_1`` for ``j = 2..n``
    and ``q_j - q_node (x) about_d2(beta_j)`` for ``j = 1..n``; a list of the four row blocks."""
    fsum = jnp.sum(ends.sign[:, None] * ends.force, axis=0)
    msum = jnp.sum(ends.sign[:, None] * ends.moment, axis=0)
    if force is not None:
        fsum = fsum + jnp.stack([e(p) for e in force])
    if moment is not None:
        msum = msum + jnp.stack([e(p) for e in moment])
    if extra_moment is not None:
        msum = msum + extra_moment
    target = rotate_about_d2(jnp.broadcast_to(q_node, ends.q.shape), ends.angle)
    return [fsum, msum, (ends.x[1:] - ends.x[:1]).reshape(-1), (ends.q - target).reshape(-1)]


def _charted_frame(chart, own) -> jax.Array:
    """``chart (x) q_312(own[0], own[1], own[2])``: a node frame from Euler angles in a chart."""
    q = euler312_to_quat(own[0], own[1], own[2])
    if tuple(chart) == (1.0, 0.0, 0.0, 0.0):
        return q
    return quat_mul(jnp.asarray(chart, dtype=jnp.float64), q)


def _chart_angles(chart, q_node) -> np.ndarray:
    """The Euler angles ``(psi, theta, phi)`` with ``chart (x) q_312 = +q_node``."""
    rel = quat_mul(quat_conj(jnp.asarray(chart, dtype=jnp.float64)), jnp.asarray(q_node, dtype=jnp.float64))
    return np.asarray([float(v) for v in quat_to_euler312_same_sign(rel)], dtype=np.float64)


@register_node_kind
@dataclasses.dataclass(frozen=True)
class FreeRigid(NodeKind):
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
        object.__setattr__(self, "chart", _unit_quaternion(self.chart))
        if self.force is not None:
            object.__setattr__(self, "force", _vec3(self.force, "an applied force"))
        if self.moment is not None:
            object.__setattr__(self, "moment", _vec3(self.moment, "an applied moment"))

    @property
    def unknown_names(self) -> tuple[str, ...]:
        return ("psi", "theta", "phi")

    @property
    def unknown_units(self) -> dict[str, str]:
        return {"psi": "rad", "theta": "rad", "phi": "rad"}

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends + 3

    def frame(self, own) -> jax.Array:
        """The node frame ``q_node = chart (x) q_312(psi, theta, phi)`` from the own unknowns."""
        return _charted_frame(self.chart, own)

    def own_from_frame(self, q_node) -> np.ndarray:
        """The Euler angles that give the frame ``q_node`` exactly (its sign included)."""
        return _chart_angles(self.chart, q_node)

    def residual(self, ends: EndData, own, p):
        return jnp.concatenate(_rigid_rows(ends, self.frame(own), p, self.force, self.moment))

    def to_json(self) -> dict:
        out: dict[str, Any] = {"kind": self.kind}
        if self.chart != (1.0, 0.0, 0.0, 0.0):
            out["chart"] = list(self.chart)
        if self.force is not None:
            out["force"] = [e.to_json() for e in self.force]
        if self.moment is not None:
            out["moment"] = [e.to_json() for e in self.moment]
        return out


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
        ax = np.asarray([float(v) for v in self.axis], dtype=np.float64)
        norm = float(np.linalg.norm(ax)) if ax.shape == (3,) else 0.0
        if ax.shape != (3,) or not np.all(np.isfinite(ax)) or norm == 0.0:
            raise NetworkError(f"a sliding axis has 3 finite entries, not all zero, got {self.axis!r}")
        object.__setattr__(self, "axis", tuple(float(v) for v in ax / norm))
        pos = tuple(float(v) for v in self.position)
        if len(pos) != 3 or not all(math.isfinite(v) for v in pos):
            raise NetworkError(f"a sliding clamp position has 3 finite entries, got {self.position!r}")
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "frame", _unit_quaternion(self.frame))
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

    def to_json(self) -> dict:
        return {"kind": self.kind, "axis": list(self.axis), "position": list(self.position),
                "frame": list(self.frame), "force": self.force.to_json()}


def _frame_with_d1(axis: np.ndarray) -> tuple[float, float, float, float]:
    """A unit quaternion whose frame has ``d1 = R e3 = axis``: the shortest rotation from ``e3``."""
    e3 = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(e3, axis))
    if c < -1.0 + 1e-12:  # axis = -e3: half a turn about e1
        return (0.0, 1.0, 0.0, 0.0)
    # q = (1 + c, e3 x axis) normalised: the rotation by acos(c) about e3 x axis
    q = np.concatenate([[1.0 + c], np.cross(e3, axis)])
    return tuple(float(v) for v in q / np.linalg.norm(q))


def twist_about(r, axis):
    r"""The twist ``t`` of the rotation ``r`` (unit quaternion) about the unit vector ``axis``.

    Swing--twist split ``r = s (x) q_axis(t)`` with ``s`` a rotation about an axis
    orthogonal to ``axis``: ``t = 2 atan2(a . v, w)`` for ``r = (w, v)``
    (``t in (-2 pi, 2 pi]``; ``-r`` gives ``t -+ 2 pi``, the same rotation).
    Twists add under rotations about the same axis: ``twist(q_axis(c) (x) r) = c + twist(r)``.
    """
    a = jnp.asarray(axis, dtype=jnp.float64)
    return 2.0 * jnp.arctan2(jnp.dot(a, r[1:]), r[0])


def twist_gradient(r, axis):
    r"""The gradient of :func:`twist_about` with respect to a spatial rotation increment.

    With ``r -> (1, delta/2) (x) r`` (the rotation ``delta`` applied in space after
    ``r``), ``delta t = g . delta`` with

    .. math::  g = \frac{w\,(w\,a + v \times a) + (a\cdot v)\,v}{w^2 + (a\cdot v)^2},

    ``r = (w, v)``; ``g = a`` when ``r`` is a pure twist about ``a``. A moment ``T g``
    on a body does the virtual work ``T delta t``: ``T`` is the moment work-conjugate
    to the twist.
    """
    a = jnp.asarray(axis, dtype=jnp.float64)
    w, v = r[0], r[1:]
    s = jnp.dot(a, v)
    return (w * (w * a + jnp.cross(v, a)) + s * v) / (w * w + s * s)


def roll_about(q, direction):
    r"""The roll of the frame ``q`` about its own ``d3`` relative to the spatial unit vector ``direction``.

    With ``b = R(q)^T e`` (``e = direction`` in body components; ``d1 = R e3``,
    ``d2 = -R e2``) the roll is ``atan2(b_2, b_3) = atan2(-d2 . e, d1 . e)``: the angle
    by which ``d1`` has turned about ``d3`` away from ``e``. It is unchanged by turns
    about ``e`` and singular only where ``d3`` is parallel to ``e``.
    """
    b = rotation_matrix(q).T @ jnp.asarray(direction, dtype=jnp.float64)
    return jnp.arctan2(b[1], b[2])


def roll_gradient(q, direction):
    r"""The gradient of :func:`roll_about` with respect to a spatial rotation increment ``delta``:
    ``delta roll = g . delta`` with ``g = (R c) x e``, ``c = (0, b_3, -b_2) / (b_2^2 + b_3^2)``,
    ``b = R^T e`` (from ``delta b = R^T (e x delta)``)."""
    e = jnp.asarray(direction, dtype=jnp.float64)
    R = rotation_matrix(q)
    b = R.T @ e
    c = jnp.stack([jnp.zeros(()), b[2], -b[1]]) / (b[1] * b[1] + b[2] * b[2])
    return jnp.cross(R @ c, e)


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
        ax = np.asarray([float(v) for v in self.axis], dtype=np.float64)
        norm = float(np.linalg.norm(ax)) if ax.shape == (3,) else 0.0
        if ax.shape != (3,) or not np.all(np.isfinite(ax)) or norm == 0.0:
            raise NetworkError(f"a rotation-control axis has 3 finite entries, not all zero, got {self.axis!r}")
        object.__setattr__(self, "axis", tuple(float(v) for v in ax / norm))
        object.__setattr__(self, "reference", _unit_quaternion(self.reference))
        if self.measure not in ("twist", "roll"):
            raise NetworkError(f"a rotation-control measure is 'twist' or 'roll', got {self.measure!r}")
        if self.base_axis is not None:
            bx = np.asarray([float(v) for v in self.base_axis], dtype=np.float64)
            if bx.shape != (3,) or not np.all(np.isfinite(bx)) or float(np.linalg.norm(bx)) == 0.0:
                raise NetworkError(f"a base axis has 3 finite entries, not all zero, got {self.base_axis!r}")
            object.__setattr__(self, "base_axis", tuple(float(v) for v in bx / np.linalg.norm(bx)))
        if (self.angle is None) == (self.torque is None):
            raise NetworkError("a rotation-control node takes exactly one of angle (rotation control: the torque "
                               "becomes an unknown) and torque (moment control: the twist is free), "
                               f"got angle={self.angle!r}, torque={self.torque!r}")
        for name in ("angle", "torque"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, as_expr(getattr(self, name)))
        if self.force is not None:
            object.__setattr__(self, "force", _vec3(self.force, "an applied force"))
        if self.moment is not None:
            object.__setattr__(self, "moment", _vec3(self.moment, "an applied moment"))

    @property
    def controls_angle(self) -> bool:
        """True in rotation control (``angle`` given, ``torque`` an unknown)."""
        return self.angle is not None

    @property
    def base(self) -> tuple[float, float, float, float]:
        """The frame of the Euler angles: ``d1 = base_axis`` (default ``a``; see the class docstring)."""
        return _frame_with_d1(np.asarray(self.axis if self.base_axis is None else self.base_axis))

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
        return _charted_frame(self.base, own)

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
        angles = list(_chart_angles(self.base, q_node))
        return np.asarray(angles + ([float(torque)] if self.controls_angle else []), dtype=np.float64)

    def residual(self, ends: EndData, own, p):
        q_node = self.frame(own)
        torque = own[3] if self.controls_angle else self.torque(p)
        # the moment conjugate to the controlled angle joins the balance
        rows = _rigid_rows(ends, q_node, p, self.force, self.moment, torque * self.gradient(q_node))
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
        for name in ("force", "moment"):
            if getattr(self, name) is not None:
                out[name] = [e.to_json() for e in getattr(self, name)]
        return out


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
        ax = np.asarray([float(v) for v in self.axis], dtype=np.float64)
        norm = float(np.linalg.norm(ax)) if ax.shape == (3,) else 0.0
        if ax.shape != (3,) or not np.all(np.isfinite(ax)) or norm == 0.0:
            raise NetworkError(f"a prescribed-frame axis has 3 finite entries, not all zero, got {self.axis!r}")
        object.__setattr__(self, "axis", tuple(float(v) for v in ax / norm))
        object.__setattr__(self, "reference", _unit_quaternion(self.reference))
        object.__setattr__(self, "angle", as_expr(self.angle))
        if self.force is not None:
            object.__setattr__(self, "force", _vec3(self.force, "an applied force"))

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
        return jnp.concatenate(_rigid_rows(ends, self.frame(p), p, self.force, extra_moment=own[:3]))

    def to_json(self) -> dict:
        out: dict[str, Any] = {"kind": self.kind, "axis": list(self.axis), "reference": list(self.reference),
                               "angle": self.angle.to_json()}
        if self.force is not None:
            out["force"] = [e.to_json() for e in self.force]
        return out


@register_node_kind
@dataclasses.dataclass(frozen=True)
class FrameSpring(NodeKind):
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
        object.__setattr__(self, "target", _unit_quaternion(self.target))
        object.__setattr__(self, "chart", _unit_quaternion(self.chart))
        object.__setattr__(self, "stiffness", as_expr(self.stiffness))
        if self.force is not None:
            object.__setattr__(self, "force", _vec3(self.force, "an applied force"))

    @property
    def unknown_names(self) -> tuple[str, ...]:
        return ("psi", "theta", "phi")

    @property
    def unknown_units(self) -> dict[str, str]:
        return {"psi": "rad", "theta": "rad", "phi": "rad"}

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends + 3

    def spring_moment(self, q_node, p) -> jax.Array:
        """``2 k w v`` for ``(w, v) = q_target (x) q_node^*`` (Cartesian, on the node)."""
        r = quat_mul(jnp.asarray(self.target), quat_conj(q_node))
        return 2.0 * self.stiffness(p) * r[0] * r[1:]

    def frame(self, own) -> jax.Array:
        """The node frame ``chart (x) q_312(psi, theta, phi)`` (chart as in :class:`FreeRigid`)."""
        return _charted_frame(self.chart, own)

    def own_from_frame(self, q_node) -> np.ndarray:
        """The Euler angles that give the frame ``q_node`` exactly (its sign included)."""
        return _chart_angles(self.chart, q_node)

    def residual(self, ends: EndData, own, p):
        q_node = self.frame(own)
        return jnp.concatenate(_rigid_rows(ends, q_node, p, self.force, extra_moment=self.spring_moment(q_node, p)))

    def to_json(self) -> dict:
        out: dict[str, Any] = {"kind": self.kind, "target": list(self.target), "stiffness": self.stiffness.to_json()}
        if self.chart != (1.0, 0.0, 0.0, 0.0):
            out["chart"] = list(self.chart)
        if self.force is not None:
            out["force"] = [e.to_json() for e in self.force]
        return out


# ----------------------------------------------------------------------------- angle laws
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


# ----------------------------------------------------------------------------- hinged joints
@dataclasses.dataclass(frozen=True)
class _Hinged(NodeKind):
    r"""Common part of :class:`Pin` and :class:`Flexible`: a joint whose ends form
    ``G`` groups (``groups[j]`` is the group of end ``j``: the pieces of one continuous
    strip, or a strip that ends there) that turn independently about the shared normal.

    Own unknowns: the 3-1-2 Euler angles ``(psi, theta, phi)`` of the node frame (group
    ``0``'s reference frame) and the joint angles ``delta_1 .. delta_{G-1}`` of the other
    groups about its normal ``d2`` (``delta_0 = 0``). End ``j`` has the frame
    ``q_node (x) about_d2(beta_j + delta_{g_j})``.

    Conditions (``7n + G + 2``, equal to the unknowns ``7n + 3 + (G-1)``), in this order:
    force balance ``sum_j sigma_j N_j + F = 0`` (3); moment balance in the tangent plane,
    ``(sum_j sigma_j M_j + M) . d1 = 0`` and ``. d3 = 0`` (2); the moment about the normal,
    one row per group (``G``, see the subclass); ``X_j - X_1`` (``3(n-1)``); orientations
    (``4n``). The ``G`` normal rows add up to the normal part of the full moment balance.
    Applied ``force``/``moment`` (Cartesian, 3 ``Expr``) are optional; an applied moment's
    normal part acts on group 0.
    """

    groups: tuple[int, ...] = (0, 1)
    force: tuple[Expr, Expr, Expr] | None = None
    moment: tuple[Expr, Expr, Expr] | None = None

    def __post_init__(self):
        g = tuple(int(v) for v in self.groups)
        if not g or any(v < 0 for v in g) or sorted(set(g)) != list(range(max(g) + 1)):
            raise NetworkError(
                f"{self.kind} joint: groups {self.groups!r} must number the ends' groups 0, 1, ..., G-1, each used"
            )
        if max(g) < 1:
            raise NetworkError(f"{self.kind} joint: groups {self.groups!r} form one group; a joint needs two or more "
                               "(use free_rigid for a rigid node)")
        object.__setattr__(self, "groups", g)
        if self.force is not None:
            object.__setattr__(self, "force", _vec3(self.force, "an applied force"))
        if self.moment is not None:
            object.__setattr__(self, "moment", _vec3(self.moment, "an applied moment"))

    @property
    def n_groups(self) -> int:
        return max(self.groups) + 1

    @property
    def unknown_names(self) -> tuple[str, ...]:
        return ("psi", "theta", "phi") + tuple(f"delta{g}" for g in range(1, self.n_groups))

    @property
    def unknown_units(self) -> dict[str, str]:
        return {u: "rad" for u in self.unknown_names}

    def check_ends(self, n_ends: int) -> str | None:
        if len(self.groups) != n_ends:
            return f"its {self.kind} joint lists groups for {len(self.groups)} ends but {n_ends} strip ends are attached"
        return None

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends + self.n_groups + 2

    def _normal_rows(self, S, delta, p):  # pragma: no cover - abstract
        raise NotImplementedError

    def residual(self, ends: EndData, own, p):
        q_node = euler312_to_quat(own[0], own[1], own[2])
        delta = jnp.concatenate([jnp.zeros(1), own[3:]])
        groups = np.asarray(self.groups)
        target = rotate_about_d2(jnp.broadcast_to(q_node, ends.q.shape), ends.angle + delta[groups])
        D = directors(q_node)  # columns d1, d2, d3 of the node frame
        fsum = jnp.sum(ends.sign[:, None] * ends.force, axis=0)
        moments = ends.sign[:, None] * ends.moment  # (n, 3) what each strip exerts on the node
        msum = jnp.sum(moments, axis=0)
        if self.force is not None:
            fsum = fsum + jnp.stack([e(p) for e in self.force])
        normal = moments @ D[:, 1]  # (n,)
        onehot = jnp.asarray(groups[None, :] == np.arange(self.n_groups)[:, None], dtype=jnp.float64)
        S = onehot @ normal  # (G,) normal moment on each group
        if self.moment is not None:
            m = jnp.stack([e(p) for e in self.moment])
            msum = msum + m
            S = S.at[0].add(m @ D[:, 1])
        return jnp.concatenate([
            fsum,
            jnp.stack([msum @ D[:, 0], msum @ D[:, 2]]),
            self._normal_rows(S, delta, p),
            (ends.x[1:] - ends.x[:1]).reshape(-1),
            (ends.q - target).reshape(-1),
        ])

    def _json_common(self) -> dict:
        out: dict[str, Any] = {"kind": self.kind, "groups": list(self.groups)}
        if self.force is not None:
            out["force"] = [e.to_json() for e in self.force]
        if self.moment is not None:
            out["moment"] = [e.to_json() for e in self.moment]
        return out

    def to_json(self) -> dict:
        return self._json_common()


@register_node_kind
@dataclasses.dataclass(frozen=True)
class Pin(_Hinged):
    r"""A frictionless pin joint (paper appendix, hinged bigon arm): the groups turn freely
    about the shared normal, so no moment about it passes between groups, and within each
    group it is continuous: ``S_g = sum_{j in g} sigma_j M_j . d2 = 0`` for every group.

    Counts (paper): an interior joint of two continuous strips (4 ends, 2 groups) has
    ``28 + 3 + 1 = 32`` unknowns and ``3 + 2 + 2 + 9 + 16 = 32`` conditions; the arm's
    right end (2 ends, 2 groups) ``14 + 3 + 1 = 18`` and ``3 + 2 + 2 + 3 + 8 = 18``.
    """

    kind: ClassVar[str] = "pin"

    def _normal_rows(self, S, delta, p):
        return S


@register_node_kind
@dataclasses.dataclass(frozen=True)
class Flexible(_Hinged):
    r"""A flexible joint: group ``g >= 1`` is tied to group 0 by the law ``laws[g-1]``
    (an :class:`AngleLaw`, ``tau_g = E_g'(delta_g)``), which exerts ``-tau_g d2`` on group
    ``g`` and ``+tau_g d2`` on group 0. Normal rows: ``S_0 + sum_g tau_g = 0`` and
    ``S_g - tau_g = 0``. ``tau = 0`` is the :class:`Pin`; ``tau = k delta`` with
    ``k -> inf`` forces ``delta -> 0``, the :class:`FreeRigid` node with the same attach
    angles.
    """

    kind: ClassVar[str] = "flexible"
    laws: tuple[AngleLaw, ...] = ()

    def __post_init__(self):
        super().__post_init__()
        laws = tuple(AngleLaw.from_json(law) if isinstance(law, Mapping) else law for law in self.laws)
        if len(laws) != self.n_groups - 1 or not all(isinstance(law, AngleLaw) for law in laws):
            raise NetworkError(
                f"flexible joint with {self.n_groups} groups needs {self.n_groups - 1} angle law(s) "
                f"(one per group after the first, e.g. {{'law': 'linear', 'k': 10.0}}), got {self.laws!r}"
            )
        object.__setattr__(self, "laws", laws)

    def _normal_rows(self, S, delta, p):
        tau = jnp.stack([law(delta[g + 1], p) for g, law in enumerate(self.laws)])
        return jnp.concatenate([(S[0] + jnp.sum(tau))[None], S[1:] - tau])

    def to_json(self) -> dict:
        return {**self._json_common(), "laws": [law.to_json() for law in self.laws]}


def _kind_from_json(obj: Mapping) -> NodeKind:
    obj = dict(obj)
    name = obj.pop("kind", None)
    if name not in _KINDS:
        raise NetworkError(f"unknown node kind {name!r}; known: {', '.join(sorted(_KINDS))}")
    cls = _KINDS[name]
    if cls is FreeRigid:
        return FreeRigid(
            force=None if obj.get("force") is None else tuple(as_expr(e) for e in obj["force"]),
            moment=None if obj.get("moment") is None else tuple(as_expr(e) for e in obj["moment"]),
            chart=tuple(obj.get("chart", (1.0, 0.0, 0.0, 0.0))),
        )
    if cls is Clamped:
        return Clamped(position=tuple(obj.get("position", (0, 0, 0))), frame=tuple(obj.get("frame", (1, 0, 0, 0))),
                       motion=None if obj.get("motion") is None else tuple(obj["motion"]))
    if cls is FrameSpring:
        extra = sorted(set(obj) - {"target", "stiffness", "force", "chart"})
        if extra:
            raise NetworkError(f"a frame_spring node does not take {extra}")
        kw = {key: obj[key] for key in ("target", "stiffness", "chart") if obj.get(key) is not None}
        if obj.get("force") is not None:
            kw["force"] = tuple(as_expr(e) for e in obj["force"])
        return FrameSpring(**kw)
    if cls is PrescribedFrame:
        extra = sorted(set(obj) - {"axis", "reference", "angle", "force"})
        if extra:
            raise NetworkError(f"a prescribed_frame node does not take {extra}")
        kw = {key: obj[key] for key in ("axis", "reference", "angle") if obj.get(key) is not None}
        if obj.get("force") is not None:
            kw["force"] = tuple(as_expr(e) for e in obj["force"])
        return PrescribedFrame(**kw)
    if cls is RotationControl:
        extra = sorted(set(obj) - {"axis", "reference", "angle", "torque", "force", "moment", "measure", "base_axis"})
        if extra:
            raise NetworkError(f"a rotation_control node does not take {extra}")
        kw = {key: obj[key] for key in ("axis", "reference", "angle", "torque", "measure", "base_axis")
              if obj.get(key) is not None}
        for key in ("force", "moment"):
            if obj.get(key) is not None:
                kw[key] = tuple(as_expr(e) for e in obj[key])
        return RotationControl(**kw)
    if issubclass(cls, _Hinged):
        extra = sorted(set(obj) - {"groups", "force", "moment", "laws"})
        if extra or (cls is Pin and "laws" in obj):
            raise NetworkError(f"a {name} node does not take {extra or ['laws']}")
        kw: dict[str, Any] = {"groups": tuple(obj.get("groups", (0, 1)))}
        for key in ("force", "moment"):
            if obj.get(key) is not None:
                kw[key] = tuple(as_expr(e) for e in obj[key])
        if cls is Flexible:
            kw["laws"] = tuple(AngleLaw.from_json(law) for law in obj.get("laws", ()))
        return cls(**kw)
    return cls(**obj)


# ----------------------------------------------------------------------------- nodes, strips
@dataclasses.dataclass(frozen=True)
class Node:
    """A node: ``name``, ``kind`` (a :class:`NodeKind`) and its attached strip ``ends``."""

    name: str
    kind: NodeKind
    ends: tuple[Attach, ...]

    def __post_init__(self):
        if not isinstance(self.kind, NodeKind):
            raise NetworkError(f"node {self.name!r}: kind must be a NodeKind, got {self.kind!r}")
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(self, "ends", tuple(self.ends))
        check = getattr(self.kind, "check_ends", None)
        problem = check(len(self.ends)) if check is not None else None
        if problem:
            raise NetworkError(f"node {self.name!r}: {problem}")

    def to_json(self) -> dict:
        return {"name": self.name, "kind": self.kind.to_json(), "ends": [e.to_json() for e in self.ends]}


@dataclasses.dataclass(frozen=True)
class Strip:
    """A strip: ``name``, ``material``, ``length`` (default 1) and optional natural
    curvatures ``natural = (k1n, k2n, taun)`` (``None``: none, nothing compiled)."""

    name: str
    material: Material
    length: Expr = Expr(offset=1.0)
    natural: tuple[Expr, Expr, Expr] | None = None

    def __init__(self, name: str, material: Material, length: ExprLike = 1.0, natural=None):
        if not isinstance(material, (AspectRatio, Rigidities)):
            raise NetworkError(f"strip {name!r}: material must be AspectRatio or Rigidities, got {material!r}")
        object.__setattr__(self, "name", str(name))
        object.__setattr__(self, "material", material)
        object.__setattr__(self, "length", as_expr(length))
        object.__setattr__(self, "natural", None if natural is None else _vec3(natural, f"strip {name!r} natural curvature"))

    def to_json(self) -> dict:
        out = {"name": self.name, "material": self.material.to_json(), "length": self.length.to_json()}
        if self.natural is not None:
            out["natural"] = [e.to_json() for e in self.natural]
        return out


# ----------------------------------------------------------------------------- network
@dataclasses.dataclass(frozen=True, eq=False)
class Network:
    """Nodes and strips, validated: unique names, every strip with exactly one ``0``
    end and one ``1`` end, every node with at least one end, and every node well
    posed (unknowns = conditions); otherwise :class:`NetworkError`.

    Derived (read-only) attributes after construction:
        strip_ends: ``strip_ends[k][e] = (node index, attach index)`` of end ``e`` of strip ``k``.
        node_unknown_offset: start of each node's own unknowns in the node-unknown vector.
        n_node_unknowns: total own unknowns of all nodes.
        n_conditions: total node conditions (``= 14 K + n_node_unknowns``).
    """

    nodes: tuple[Node, ...]
    strips: tuple[Strip, ...]
    gravity: Expr | None = None

    def __post_init__(self):
        object.__setattr__(self, "nodes", tuple(self.nodes))
        object.__setattr__(self, "strips", tuple(self.strips))
        if self.gravity is not None:
            object.__setattr__(self, "gravity", as_expr(self.gravity))
        if not self.strips:
            raise NetworkError("a network needs at least one strip")
        names = [n.name for n in self.nodes]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise NetworkError(f"node names must be unique; repeated: {sorted(dup)}")
        snames = [s.name for s in self.strips]
        dup = {n for n in snames if snames.count(n) > 1}
        if dup:
            raise NetworkError(f"strip names must be unique; repeated: {sorted(dup)}")
        index = {s: k for k, s in enumerate(snames)}
        found: list[list[list[tuple[int, int]]]] = [[[], []] for _ in self.strips]
        for i, node in enumerate(self.nodes):
            if not node.ends:
                raise NetworkError(f"node {node.name!r} has no strips attached")
            for j, att in enumerate(node.ends):
                if att.strip not in index:
                    raise NetworkError(f"node {node.name!r}: unknown strip {att.strip!r}; strips are {snames}")
                found[index[att.strip]][att.end].append((i, j))
        for k, strip in enumerate(self.strips):
            for e in (0, 1):
                locs = found[k][e]
                if len(locs) > 1:
                    where = " and ".join(repr(self.nodes[i].name) for i, _ in locs)
                    raise NetworkError(
                        f"strip {strip.name!r} has {len(locs)} '{e}' ends (at nodes {where}); "
                        "each strip has exactly one '0' end and one '1' end"
                    )
                if not locs:
                    other = found[k][1 - e]
                    if other:
                        raise NetworkError(
                            f"strip {strip.name!r} has no '{e}' end: it is attached only by its "
                            f"'{1 - e}' end (at node {self.nodes[other[0][0]].name!r}); "
                            "a strip must be attached at both ends, one '0' and one '1'"
                        )
                    raise NetworkError(f"strip {strip.name!r} is not attached to any node")
        for node in self.nodes:
            n = len(node.ends)
            nu, nc = node.kind.n_unknowns(n), node.kind.n_conditions(n)
            if nu != nc:
                raise NetworkError(
                    f"node {node.name!r} ({node.kind.kind}, {n} strip ends) is ill posed: "
                    f"{nu} unknowns ({STRIP_END_UNKNOWNS}x{n} from the strips + "
                    f"{len(node.kind.unknown_names)} of the node) but {nc} conditions"
                )
        object.__setattr__(self, "strip_ends", tuple((f[0][0], f[1][0]) for f in found))
        offsets, total = [], 0
        for node in self.nodes:
            offsets.append(total)
            total += len(node.kind.unknown_names)
        object.__setattr__(self, "node_unknown_offset", tuple(offsets))
        object.__setattr__(self, "n_node_unknowns", total)
        object.__setattr__(self, "n_conditions", sum(n.kind.n_conditions(len(n.ends)) for n in self.nodes))
        assert self.n_conditions == 14 * len(self.strips) + total

    # -- lookup ---------------------------------------------------------------------
    @property
    def n_strips(self) -> int:
        return len(self.strips)

    def strip_index(self, name: str) -> int:
        for k, s in enumerate(self.strips):
            if s.name == name:
                return k
        raise KeyError(f"no strip {name!r}")

    def node_index(self, name: str) -> int:
        for i, n in enumerate(self.nodes):
            if n.name == name:
                return i
        raise KeyError(f"no node {name!r}")

    def node_unknown_names(self) -> tuple[str, ...]:
        """Qualified names ``"<node>.<unknown>"`` in the order of the node-unknown vector."""
        return tuple(f"{n.name}.{u}" for n in self.nodes for u in n.kind.unknown_names)

    def node_unknown_units(self) -> dict[str, str]:
        return {f"{n.name}.{u}": n.kind.unknown_units.get(u, "") for n in self.nodes for u in n.kind.unknown_names}

    def counts(self) -> list[dict]:
        """Per node: name, kind, ends, unknowns, conditions (the paper's section-4 count)."""
        return [
            {
                "node": n.name,
                "kind": n.kind.kind,
                "ends": len(n.ends),
                "unknowns": n.kind.n_unknowns(len(n.ends)),
                "conditions": n.kind.n_conditions(len(n.ends)),
            }
            for n in self.nodes
        ]

    @property
    def has_natural_curvature(self) -> bool:
        return any(s.natural is not None for s in self.strips)

    @property
    def has_gravity(self) -> bool:
        return self.gravity is not None

    def check_params(self, params: Mapping[str, float]) -> None:
        """Check material/length defaults against parameter defaults (``ValueError`` on w/t <= 0 etc.)."""
        for s in self.strips:
            try:
                s.material.check(params)
            except ValueError as error:
                raise NetworkError(f"strip {s.name!r}: {error}") from None
            length = s.length.default(params)
            if not (math.isfinite(length) and length > 0):
                raise NetworkError(f"strip {s.name!r}: length must be positive and finite, got {length!r}")

    # -- traced evaluation ----------------------------------------------------------
    def strip_params(self, p: Mapping) -> StripParams:
        """Stacked :class:`StripParams` of all strips (leaves with leading axis ``K``); the
        optional fields are present iff the network has natural curvature / gravity."""
        ab = [s.material(p) for s in self.strips]
        a = jnp.stack([jnp.asarray(x[0], dtype=jnp.float64) for x in ab])
        b = jnp.stack([jnp.asarray(x[1], dtype=jnp.float64) for x in ab])
        length = jnp.stack([s.length(p) for s in self.strips])
        kn = None
        if self.has_natural_curvature:
            zero = (Expr(), Expr(), Expr())
            kn = jnp.stack([jnp.stack([e(p) for e in (s.natural or zero)]) for s in self.strips])
        g = None
        if self.has_gravity:
            g = jnp.broadcast_to(self.gravity(p), (len(self.strips),))
        return StripParams(l=length, a=a, b=b, kn=kn, g=g)

    def node_conditions(self, Y0, Y1, node_u, p, sp: StripParams | None = None):
        """All node conditions, in node order, shape ``(n_conditions,)``.

        Args:
            Y0: states at the ``0`` ends of all strips, ``(K, 13)``.
            Y1: states at the ``1`` ends, ``(K, 13)``.
            node_u: the nodes' own unknowns, ``(n_node_unknowns,)``.
            p: parameters.
            sp: stacked strip parameters (computed from ``p`` when omitted).
        """
        if sp is None:
            sp = self.strip_params(p)
        Yend = jnp.stack([Y0, Y1])  # (2, K, 13)
        F = force_cartesian(Yend)  # (2, K, 3)
        Mo = moment_cartesian(Yend, jax.tree_util.tree_map(lambda v: v[None], sp))
        blocks = []
        for i, node in enumerate(self.nodes):
            ks = [self.strip_index(att.strip) for att in node.ends]
            es = [att.end for att in node.ends]
            sel = (np.asarray(es), np.asarray(ks))
            ends = EndData(
                x=Yend[sel][:, SLICE_X],
                q=Yend[sel][:, SLICE_Q] * jnp.asarray([float(att.qsign) for att in node.ends])[:, None],
                force=F[sel],
                moment=Mo[sel],
                sign=jnp.asarray([1.0 if e == 0 else -1.0 for e in es]),
                angle=jnp.stack([att.angle(p) for att in node.ends]),
            )
            off = self.node_unknown_offset[i]
            own = node_u[off : off + len(node.kind.unknown_names)]
            blocks.append(node.kind.residual(ends, own, p))
        return jnp.concatenate(blocks)

    # -- JSON -------------------------------------------------------------------------
    def to_json(self) -> dict:
        out: dict[str, Any] = {
            "nodes": [n.to_json() for n in self.nodes],
            "strips": [s.to_json() for s in self.strips],
        }
        if self.gravity is not None:
            out["gravity"] = self.gravity.to_json()
        return out

    @staticmethod
    def from_json(obj: Mapping) -> "Network":
        try:
            strips = [
                Strip(
                    s["name"],
                    material_from_json(s["material"]),
                    s.get("length", 1.0),
                    None if s.get("natural") is None else tuple(s["natural"]),
                )
                for s in obj["strips"]
            ]
            nodes = [
                Node(
                    n["name"],
                    _kind_from_json(n["kind"]),
                    tuple(Attach(a["strip"], a["end"], a.get("angle", 0.0), a.get("qsign", 1)) for a in n["ends"]),
                )
                for n in obj["nodes"]
            ]
        except (KeyError, TypeError) as error:
            raise NetworkError(f"malformed network description: {error!r}") from None
        return Network(tuple(nodes), tuple(strips), obj.get("gravity"))
