r"""The node-kind protocol: what a kind of node is, and the registry that decodes kinds from JSON.

A node with ``n`` attached strip ends carries ``7 n`` strip unknowns (half of each strip's
14: 13 states and ``mu``; paper section 4) plus the kind's own (:attr:`NodeKind.unknown_names`);
it is *well posed* when that equals the kind's condition count (:meth:`NodeKind.n_conditions`).
A kind is one frozen dataclass, subclass of :class:`NodeKind`, registered by
:func:`register_node_kind`, which owns

* its unknowns (``unknown_names``, ``unknown_units``) and their start guess
  (:meth:`NodeKind.start_unknowns`);
* its conditions: ``n_conditions(n_ends)`` and ``residual(ends, own, p)`` from the
  attached end data (:class:`EndData`);
* its JSON round trip: ``to_json()`` and the class method ``from_json(obj)`` (by default the
  dataclass fields by name, an unknown entry refused);
* its rule for the stability test (:meth:`NodeKind.stability_constraints`, optional).

Sign conventions: ``N(s)``, ``M(s)`` are the force and moment exerted by the material at
``s+`` on the material at ``s-`` (so that ``N' + f = 0``). At a ``0`` end the node is the
``s-`` side: the strip acts on the node with ``+N(0), +M(0)``; at a ``1`` end with
``-N(1), -M(1)``. Node balance: ``sum_j sigma_j N_j + F_applied = 0``,
``sum_j sigma_j M_j + M_applied = 0`` (all ends meet at the node centre, so no lever arms),
``sigma = +1`` for a ``0`` end and ``-1`` for a ``1`` end. ``N`` and ``M`` are in Cartesian
components (:func:`rodnet.strip.force_cartesian`, :func:`rodnet.strip.moment_cartesian`).

A kind defined outside rodnet is found by ``Network.from_json`` once the module defining it
is imported; a network file names such modules in its ``"plugins"`` entry
(:mod:`rodnet.scenes.from_file`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rodnet.errors import NetworkError
from rodnet.params import Expr, as_expr
from rodnet.rotations import chart_angles, charted_frame, quat_to_euler312, rotate_about_d2

__all__ = [
    "STRIP_END_UNKNOWNS",
    "EndData",
    "NodeKind",
    "register_node_kind",
    "node_kind_from_json",
    "node_kinds",
    "unit_quaternion",
    "vec3",
    "unit_vector",
    "freeze_loads",
    "loads_json",
    "ChartedEulerFrame",
    "rigid_rows",
]

STRIP_END_UNKNOWNS = 7
"""Unknowns a strip end brings to its node: 14 per strip (13 states + mu), split evenly."""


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


class NodeKind:
    """Base class of node kinds. Subclasses are frozen dataclasses and define:

    * ``kind`` (class attribute, a name for JSON and messages);
    * ``unknown_names`` -> the node's own scalar unknowns (default none);
    * ``unknown_units`` -> ``{name: "rad"|""}``;
    * ``n_conditions(n_ends)`` -> number of conditions;
    * ``residual(ends, own, p)`` -> ``(n_conditions,)`` float64;
    * optionally ``check_ends(n_ends)`` -> a message when ``n_ends`` ends cannot attach, else ``None``;
    * optionally ``stability_constraints`` and ``check_stability`` (the stability test);
    * ``to_json`` and, where the fields need more than the default, ``from_json``.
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

    @classmethod
    def from_json(cls, obj: Mapping) -> "NodeKind":
        """The kind from its JSON object less its ``"kind"`` entry: the dataclass fields by
        name (``None`` means the field's default); an entry that is no field is refused."""
        fields = [f.name for f in dataclasses.fields(cls)] if dataclasses.is_dataclass(cls) else []
        extra = sorted(set(obj) - set(fields))
        if extra:
            raise NetworkError(f"a {cls.kind} node does not take {extra}; it takes {fields}")
        return cls(**{key: value for key, value in obj.items() if value is not None})

    # -- start guess --------------------------------------------------------------
    def start_unknowns(self, frame, deltas) -> tuple[list[float], list[float] | None] | None:
        """The own unknowns of a start guess whose node frame is ``frame`` (unit quaternion)
        and whose joint angles are ``deltas`` (rad, possibly empty), with the extra turn of each
        attached end about ``d2`` (``None``: none); ``None`` when the kind cannot make one.

        Default: no unknowns; or the 3-1-2 Euler angles of ``frame`` for a kind whose
        unknowns are ``(psi, theta, phi)``. Used by :func:`rodnet.scenes.from_file.guess_from_nodes`.
        """
        names = self.unknown_names
        if not names:
            return [], None
        if names == ("psi", "theta", "phi"):
            return [float(v) for v in quat_to_euler312(jnp.asarray(frame, dtype=jnp.float64))], None
        return None

    # -- stability ----------------------------------------------------------------
    stability_constraints: ClassVar[Callable | None] = None
    """The kind's rule for :mod:`rodnet.stability`, a method
    ``stability_constraints(ends, theta, X, p) -> (constraints, potential)``; ``None`` (the
    default) when the kind has none. ``ends`` is a list of ``(strip k, sample i)`` of the
    node's attached ends, ``theta(k, i)`` and ``X(k, i)`` return the end's rotation vector and
    position (traced, ``(3,)``); ``constraints`` is a list of arrays that vanish on admissible
    configurations (only their derivatives at the equilibrium are used) and ``potential`` the
    node's load potential (a scalar, ``0.0`` for none)."""

    def check_stability(self, p: Mapping) -> None:
        """Raise :class:`rodnet.errors.StabilityError` where the stability test cannot handle
        this node at the parameters ``p`` (default: it can)."""


_KINDS: dict[str, type] = {}


def register_node_kind(cls):
    """Class decorator: make a node kind known to :meth:`Network.from_json` by ``cls.kind``.

    Registering the same class again (a module imported twice) is harmless; another class
    under a name already taken is refused with :class:`NetworkError`.
    """
    if not (isinstance(cls, type) and issubclass(cls, NodeKind)):
        raise TypeError(f"register_node_kind takes a NodeKind subclass, got {cls!r}")
    old = _KINDS.get(cls.kind)
    if old is not None and old is not cls and (old.__module__, old.__qualname__) != (cls.__module__, cls.__qualname__):
        raise NetworkError(f"node kind {cls.kind!r} is already {old.__module__}.{old.__qualname__}; "
                           f"choose another name for {cls.__module__}.{cls.__qualname__}")
    _KINDS[cls.kind] = cls
    return cls


def node_kinds() -> dict[str, type]:
    """The registered node kinds by name (a copy)."""
    return dict(_KINDS)


def node_kind_from_json(obj: Mapping) -> NodeKind:
    """The node kind of a JSON object ``{"kind": name, ...}``, decoded by the registered
    class's ``from_json``."""
    if not isinstance(obj, Mapping):
        raise NetworkError(f"a node kind is an object {{\"kind\": name, ...}}, got {obj!r}")
    obj = dict(obj)
    name = obj.pop("kind", None)
    if name not in _KINDS:
        raise NetworkError(f"unknown node kind {name!r}; known: {', '.join(sorted(_KINDS))}")
    return _KINDS[name].from_json(obj)


def unit_quaternion(frame) -> tuple[float, float, float, float]:
    """``frame`` as a tuple of 4 floats, checked to be a unit quaternion (:class:`NetworkError`)."""
    q = tuple(float(v) for v in frame)
    if len(q) != 4 or not all(math.isfinite(v) for v in q):
        raise NetworkError(f"a frame quaternion has 4 finite entries, got {frame!r}")
    n = math.sqrt(sum(v * v for v in q))
    if abs(n - 1.0) > 1e-12:
        raise NetworkError(f"a frame quaternion must have unit norm, got |q| = {n!r}")
    return q


def vec3(v, what) -> tuple[Expr, Expr, Expr]:
    """``v`` as 3 :class:`rodnet.params.Expr` (``what`` names it in the error)."""
    v = tuple(as_expr(e) for e in v)
    if len(v) != 3:
        raise NetworkError(f"{what} has 3 components, got {len(v)}")
    return v


def unit_vector(v, what) -> tuple[float, float, float]:
    """``v`` (3 finite entries, not all zero) normalised to unit length (``what`` names it in the error)."""
    ax = np.asarray([float(e) for e in v], dtype=np.float64)
    norm = float(np.linalg.norm(ax)) if ax.shape == (3,) else 0.0
    if ax.shape != (3,) or not np.all(np.isfinite(ax)) or norm == 0.0:
        raise NetworkError(f"{what} has 3 finite entries, not all zero, got {v!r}")
    return tuple(float(e) for e in ax / norm)


_LOAD_NAMES = {"force": "an applied force", "moment": "an applied moment"}


def freeze_loads(kind, names=("force", "moment")) -> None:
    """In a kind's ``__post_init__``: each optional load field ``names`` that is given
    (not ``None``) becomes 3 :class:`rodnet.params.Expr` (Cartesian components)."""
    for name in names:
        if getattr(kind, name) is not None:
            object.__setattr__(kind, name, vec3(getattr(kind, name), _LOAD_NAMES[name]))


def loads_json(kind, out: dict, names=("force", "moment")) -> dict:
    """``out`` with the given optional loads of ``kind`` added in JSON form."""
    for name in names:
        if getattr(kind, name) is not None:
            out[name] = [e.to_json() for e in getattr(kind, name)]
    return out


class ChartedEulerFrame:
    """Mixin of a node kind with a ``chart`` field (a unit quaternion) whose own unknowns are
    the 3-1-2 Euler angles ``(psi, theta, phi)`` of the node frame relative to the chart:
    ``q_node = chart (x) q_312(psi, theta, phi)``."""

    @property
    def unknown_names(self) -> tuple[str, ...]:
        return ("psi", "theta", "phi")

    @property
    def unknown_units(self) -> dict[str, str]:
        return {"psi": "rad", "theta": "rad", "phi": "rad"}

    def frame(self, own) -> jax.Array:
        """The node frame ``q_node = chart (x) q_312(psi, theta, phi)`` from the own unknowns."""
        return charted_frame(self.chart, own)

    def own_from_frame(self, q_node) -> np.ndarray:
        """The Euler angles that give the frame ``q_node`` exactly (its sign included)."""
        return chart_angles(self.chart, q_node)


def rigid_rows(ends: EndData, q_node, p, force=None, moment=None, extra_moment=None) -> list:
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
