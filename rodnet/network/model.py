"""The network data model: strip ends at nodes, nodes, strips and the validated network.

* :class:`Strip` -- a strip: ``name``, ``material`` (:class:`rodnet.material.AspectRatio`
  or :class:`rodnet.material.Rigidities`), ``length`` and optional natural
  curvatures ``natural = (k1n, k2n, taun)`` (each an :class:`rodnet.params.Expr`).
* :class:`Attach` -- a strip end at a node: ``strip`` (name), ``end`` (``0`` or
  ``1``), ``angle`` ``beta`` (an ``Expr``, radians): the strip's frame at that end
  is the node frame turned about the shared normal ``d2`` by ``beta``,
  ``q_strip = q_node (x) (cos(beta/2), 0, -sin(beta/2), 0)``
  (:func:`rodnet.rotations.rotate_about_d2`).
* :class:`Node` -- ``name``, a node ``kind`` (:class:`rodnet.network.kind.NodeKind`) and
  the tuple of its ``ends``.
* :class:`Network` -- nodes, strips and an optional global gravity ``g``
  (load ``-g z_hat`` per unit length on every strip); validated on construction.

All are frozen dataclasses and JSON round-trippable; a node kind is decoded by the
registry (:func:`rodnet.network.kind.node_kind_from_json`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from rodnet.errors import NetworkError
from rodnet.material import AspectRatio, Material, Rigidities, material_from_json
from rodnet.network.kind import STRIP_END_UNKNOWNS, EndData, NodeKind, node_kind_from_json, vec3
from rodnet.params import Expr, ExprLike, as_expr
from rodnet.strip import SLICE_Q, SLICE_X, StripParams, force_cartesian, moment_cartesian

__all__ = ["Attach", "Node", "Strip", "Network"]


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
        object.__setattr__(self, "natural", None if natural is None else vec3(natural, f"strip {name!r} natural curvature"))

    def to_json(self) -> dict:
        out = {"name": self.name, "material": self.material.to_json(), "length": self.length.to_json()}
        if self.natural is not None:
            out["natural"] = [e.to_json() for e in self.natural]
        return out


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
                    node_kind_from_json(n["kind"]),
                    tuple(Attach(a["strip"], a["end"], a.get("angle", 0.0), a.get("qsign", 1)) for a in n["ends"]),
                )
                for n in obj["nodes"]
            ]
        except (KeyError, TypeError) as error:
            raise NetworkError(f"malformed network description: {error!r}") from None
        return Network(tuple(nodes), tuple(strips), obj.get("gravity"))
