"""Hinged joints: the pin and the flexible joint, whose ends turn in groups about the shared normal."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from rodnet.errors import NetworkError
from rodnet.network.kind import EndData, NodeKind, freeze_loads, loads_json, register_node_kind
from rodnet.network.laws import AngleLaw
from rodnet.params import Expr
from rodnet.rotations import directors, euler312_to_quat, quat_to_euler312, rotate_about_d2

__all__ = ["HingedJoint", "Pin", "Flexible"]


@dataclasses.dataclass(frozen=True)
class HingedJoint(NodeKind):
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
        freeze_loads(self)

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

    def start_unknowns(self, frame, deltas):
        """The Euler angles of ``frame`` and the joint angles ``deltas`` (zeros when none are
        given); each end turns by its group's joint angle."""
        angles = [float(v) for v in quat_to_euler312(jnp.asarray(frame, dtype=jnp.float64))]
        d = [float(v) for v in deltas]
        need = self.n_groups - 1
        if d and len(d) != need:
            raise NetworkError(f"guess 'deltas' has {len(d)} entries, the joint has {need}")
        if not d:
            return angles + [0.0] * need, None
        delta = [0.0] + d
        return angles + d, [delta[g] for g in self.groups]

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
        return loads_json(self, {"kind": self.kind, "groups": list(self.groups)})

    def to_json(self) -> dict:
        return self._json_common()


@register_node_kind
@dataclasses.dataclass(frozen=True)
class Pin(HingedJoint):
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
class Flexible(HingedJoint):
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
