r"""The bigon chain ("bigon arm", the paper's conclusion): ``n`` bigon cells in series,
each with its own intersection angle ``gamma_i``.

Kinematics (those of :mod:`rodnet.scenes.ring`, cell by cell):

* Cell ``i`` (``1 <= i <= n``) joins node ``i-1`` to node ``i`` with strips ``2i-1``
  and ``2i`` (length 1), each leaving node ``i-1`` by its ``0`` end and entering
  node ``i`` by its ``1`` end. Angles about the shared normal ``d2``: strip ``2i-1``
  at ``+gamma_i/2`` (``0`` end) and ``-gamma_i/2`` (``1`` end), strip ``2i`` at
  ``-gamma_i/2`` and ``+gamma_i/2``: each node's ``d3`` bisects its cells' tangents.
* Parameters ``gamma_1 .. gamma_n`` (rad) and ``w_over_t`` (or ``a``, ``b``).

Three ways to hold the chain (``ends``):

* ``"free"``: node ``0`` clamped at the origin with the identity frame (normal
  ``d2 = -y``, width ``d1 = z``, chain direction ``d3 = x``); nodes ``1 .. n`` free
  rigid (3-1-2 Euler angles each). No force passes between cells, so each cell is
  the single bigon at its own ``gamma_i``, turned and moved with the node before it:
  the simple case, whose exact start :meth:`ChainScene` builds by composing bigon
  solutions.
* ``"arch"``: as ``"free"``, but node ``n`` is held by a :class:`ClampedPose` at the
  point ``(end_x, end_y, 0)`` with its frame turned about ``z`` by ``end_angle``
  (parameters): an arch between two supports, whose cells interact through the
  support forces. Started exactly where the free chain's last node is, then moved to
  the supports wanted (a continuation in ``end_x``, ``end_y`` or ``end_angle``).
* ``"ring"``: the closed ring of :mod:`rodnet.scenes.ring` (nodes ``1 .. n``, node
  ``n`` clamped, the same strip and unknown layout) with per-cell angles; every
  start of :func:`rodnet.scenes.ring.ring` (doubly covered circle, three-loop
  state, ...) at ``gamma_i = gamma`` is a start of it.

A buckled bigon's chord turns by ``alpha(gamma)`` in the ``x-y`` plane (the plane of
the bisector and the normal), so its bisector turns by ``2 alpha`` per cell: the free
chain is a planar curve in ``x-y`` whose per-cell turns the angles ``gamma_i`` set.

Measures: ``epsilon`` (total normalised elastic energy), ``mu_max`` and, for the free
chain and the arch, ``x_end``, ``y_end`` (node ``n``; for the arch the tip of a free
chain is pinned, so these equal ``end_x``, ``end_y``). Node positions for shape
objectives: :func:`node_positions`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from continuation.problem import as_param_dict
from rodnet.errors import SceneError
from rodnet.material import scene_material
from rodnet.network import (
    Attach,
    Clamped,
    EndData,
    FreeRigid,
    Network,
    NetworkError,
    Node,
    NodeKind,
    Strip,
    register_node_kind,
)
from rodnet.params import Expr, as_expr
from rodnet.rotations import about_d2, euler312_to_quat, quat_mul, quat_to_euler312, rotate_about_d2, rotation_matrix
from rodnet.scenes.scene import Scene, takes_shooting_options
from rodnet.shooting import Shooting, ShootingOptions

__all__ = ["chain", "chain_network", "ClampedPose", "gamma_names", "node_positions", "compose_cells",
           "CHAIN_ENDS"]

CHAIN_ENDS = ("free", "arch", "ring")


def gamma_names(n: int) -> tuple[str, ...]:
    """The per-cell angle parameters ``("gamma_1", ..., "gamma_n")``."""
    return tuple(f"gamma_{i}" for i in range(1, n + 1))


@register_node_kind
@dataclasses.dataclass(frozen=True)
class ClampedPose(NodeKind):
    """A clamp whose pose is given by parameters: ``position`` (3 ``Expr``) and the
    3-1-2 Euler angles ``angles`` (3 ``Expr``) of its frame.

    Conditions per attached end ``j`` (7), as for :class:`rodnet.network.Clamped`:
    ``X_j - position(p)`` and ``q_j - q(angles(p)) (x) about_d2(beta_j)``. No unknowns.
    """

    kind: ClassVar[str] = "clamped_pose"
    position: tuple = (0.0, 0.0, 0.0)
    angles: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ("position", "angles"):
            v = tuple(as_expr(e) for e in getattr(self, name))
            if len(v) != 3:
                raise NetworkError(f"a clamped pose's {name} has 3 entries, got {len(v)}")
            object.__setattr__(self, name, v)

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends

    def residual(self, ends: EndData, own, p):
        q_node = euler312_to_quat(*(e(p) for e in self.angles))
        target = rotate_about_d2(jnp.broadcast_to(q_node, ends.q.shape), ends.angle)
        dx = ends.x - jnp.stack([e(p) for e in self.position])
        return jnp.concatenate([dx, ends.q - target], axis=1).reshape(-1)

    def to_json(self) -> dict:
        return {"kind": self.kind, "position": [e.to_json() for e in self.position],
                "angles": [e.to_json() for e in self.angles]}


def chain_network(n: int, material, ends: str = "free") -> Network:
    """The :class:`Network` of an ``n``-cell bigon chain held as ``ends`` (module docstring)."""
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise NetworkError(f"a bigon chain needs an integer number of cells n >= 1, got {n!r}")
    if ends not in CHAIN_ENDS:
        raise NetworkError(f"a bigon chain's ends are one of {', '.join(CHAIN_ENDS)}, got {ends!r}")
    n = int(n)
    if ends == "ring" and n < 2:
        raise NetworkError(f"a closed bigon ring needs n >= 2 cells, got {n}")
    g = gamma_names(n)
    half = [Expr(coef=0.5, param=name) for name in g]
    mhalf = [Expr(coef=-0.5, param=name) for name in g]
    strips = tuple(Strip(str(k), material, 1.0) for k in range(1, 2 * n + 1))

    def arriving(i, qs=1):  # the 1 ends of cell i's strips at its second node
        return (Attach(str(2 * i - 1), 1, mhalf[i - 1], qs), Attach(str(2 * i), 1, half[i - 1], qs))

    def leaving(i):  # the 0 ends of cell i's strips at its first node
        return (Attach(str(2 * i - 1), 0, half[i - 1]), Attach(str(2 * i), 0, mhalf[i - 1]))

    if ends == "ring":
        # exactly rodnet.scenes.ring.ring_network's nodes, strips and ordering, per-cell angles
        nodes = []
        for j in range(1, n + 1):
            qs = -1 if j == n else 1  # the frames have turned by 2 pi on arrival at the clamp
            kind = Clamped() if j == n else FreeRigid()
            nodes.append(Node(str(j), kind, arriving(j, qs) + leaving(j + 1 if j < n else 1)))
        return Network(tuple(nodes), strips)
    nodes = [Node("0", Clamped(), leaving(1))]
    for j in range(1, n):
        nodes.append(Node(str(j), FreeRigid(), arriving(j) + leaving(j + 1)))
    last = FreeRigid() if ends == "free" else ClampedPose(position=("end_x", "end_y", 0.0),
                                                          angles=("end_angle", 0.0, 0.0))
    nodes.append(Node(str(n), last, arriving(n)))
    return Network(tuple(nodes), strips)


def node_positions(scene: Scene, u, p) -> jax.Array:
    """Positions of the chain's nodes, ``(n + 1, 3)`` for the free chain and the arch
    (nodes ``0 .. n``), ``(n, 3)`` for the ring (nodes ``n, 1, ..., n-1``); traced."""
    sh = scene.shooting
    Y = sh.unpack(u)[0]
    starts = Y[0::2, 0, 10:13]  # the first node of every cell
    if scene.problem.description.get("ends") == "ring":
        return starts
    tip = sh.segment_ends(u, p)[-2, -1, 10:13]  # strip 2n-1 arrives at node n
    return jnp.concatenate([starts, tip[None]], axis=0)


def compose_cells(shooting: Shooting, cells: Sequence, gammas: Sequence[float], bigon_shooting: Shooting,
                  bigon_params: Sequence[dict]):
    """The free chain's exact state from single-bigon solutions, one per cell.

    Cell ``i`` is the bigon solution ``cells[i]`` (unknowns of a bigon scene with the
    same segments and steps) at ``gammas[i]``, moved rigidly by the pose of node
    ``i-1``: positions ``x -> X + R x``, frames ``q -> q_node (x) q``; contact forces and
    curvatures are frame components and do not change. Node ``i``'s frame is the
    bigon's strip-1 frame at ``B`` turned by ``+gamma_i/2`` (the bisector).

    Returns:
        ``(u, poses)``: the chain's unknowns ``(n,)`` float64 and, per node ``0..n``, its
        ``(position (3,), Euler angles (3,))`` as NumPy arrays.
    """
    K = shooting.K
    n = K // 2
    if len(cells) != n or len(gammas) != n:
        raise SceneError(f"a chain of {n} cells needs {n} bigon solutions and angles, got {len(cells)}, {len(gammas)}")
    if bigon_shooting.M != shooting.M:
        raise SceneError(f"the bigon cells have {bigon_shooting.M} segments per strip but the chain {shooting.M}")
    X = np.zeros(3)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    angles = np.zeros(3)
    poses = [(X.copy(), angles.copy())]
    Ys, node_u = [], []
    for i, (ub, g, pb) in enumerate(zip(cells, gammas, bigon_params)):
        ub = jnp.asarray(ub, dtype=jnp.float64)
        Yb, mub, nb = bigon_shooting.unpack(ub)
        Yb = np.asarray(Yb)
        R = np.asarray(rotation_matrix(jnp.asarray(q)))
        Ynew = Yb.copy()
        Ynew[..., 6:10] = np.asarray(quat_mul(jnp.broadcast_to(jnp.asarray(q), Yb[..., 6:10].shape),
                                              jnp.asarray(Yb[..., 6:10])))
        Ynew[..., 10:13] = X + Yb[..., 10:13] @ R.T
        Ys.append(Ynew)
        xB = np.asarray(bigon_shooting.segment_ends(ub, as_param_dict(pb)))[0, -1, 10:13]
        X = X + R @ xB
        qB = euler312_to_quat(nb[0], nb[1], nb[2])
        q_new = np.asarray(quat_mul(quat_mul(jnp.asarray(q), qB), about_d2(float(g) / 2.0)))
        angles = np.array([float(a) for a in quat_to_euler312(jnp.asarray(q_new))])
        if float(np.dot(np.asarray(euler312_to_quat(*angles)), q_new)) < 0:
            angles[0] += 2.0 * math.pi  # the same rotation with the quaternion of the strips' sign
        q = np.asarray(euler312_to_quat(*angles))
        poses.append((X.copy(), angles.copy()))
        if i < n - 1 or shooting.network.n_node_unknowns == 3 * n:
            node_u.append(angles)
    Y = np.concatenate(Ys, axis=0)  # (2n, M, 13), strips 1..2n in order
    u = shooting.pack(jnp.asarray(Y), jnp.zeros(K), jnp.asarray(np.concatenate(node_u) if node_u else np.zeros(0)))
    return u, poses


@takes_shooting_options(lambda arguments: ShootingOptions(segments=2 if arguments["ends"] == "ring" else 4))
def chain(
    n: int = 5,
    w_over_t: float = 8.0,
    *,
    ends: str = "free",
    a: float | None = None,
    b: float | None = None,
    shooting_options: ShootingOptions,
    gamma: float = math.radians(30.0),
) -> Scene:
    """Build the ``n``-cell bigon chain held as ``ends`` (``"free"``, ``"arch"``, ``"ring"``).

    Args:
        n: number of cells (>= 1; >= 2 for the ring).
        w_over_t: aspect ratio (parameter ``w_over_t``) unless ``a`` and ``b`` are given.
        ends: how the chain is held (module docstring).
        shooting_options: shooting segments per strip, default 4 for the free chain and
            the arch (as the single bigon, whose solutions build their starts) and 2 for the
            ring (as :func:`rodnet.scenes.ring.ring`, whose states start it), and integrator
            settings (:class:`rodnet.shooting.ShootingOptions`; its fields may be given as
            keywords).
        gamma: default value of every ``gamma_i`` (rad).

    Returns:
        A :class:`Scene` (name ``"chain"``); parameters ``gamma_1..gamma_n``,
        ``w_over_t`` (or ``a``, ``b``) and, for the arch, ``end_x``, ``end_y``,
        ``end_angle``. Its ``start`` is scene specific: see :func:`chain_start` (free,
        arch) or ``ring(n, ...).start`` (ring). Built once per structure (cached).
    """
    return _chain_core(int(n) if isinstance(n, (int, np.integer)) and not isinstance(n, bool) else n,
                       None if a is not None else float(w_over_t), a, b, ends, shooting_options, float(gamma))


@functools.lru_cache(maxsize=16)
def _chain_core(n, w_over_t, a, b, ends, shooting_options, gamma) -> Scene:
    if not math.isfinite(gamma):
        raise SceneError(f"gamma must be finite, got {gamma!r}")
    material, rig = scene_material(w_over_t, a=a, b=b)
    network = chain_network(n, material, ends)
    params = {name: gamma for name in gamma_names(n)}
    params.update(rig)
    if ends == "arch":
        params.update({"end_x": float(n), "end_y": 0.0, "end_angle": 0.0})
    network.check_params(params)
    shooting = shooting_options.shooting(network)

    def epsilon(u, p):
        return jnp.sum(shooting.strip_energies(u, p))

    def mu_max(u, p):
        return jnp.max(jnp.abs(shooting.unpack(u)[1]))

    measures = {"epsilon": epsilon, "mu_max": mu_max}
    if ends != "ring":
        measures["x_end"] = lambda u, p: shooting.segment_ends(u, p)[-2, -1, 10]
        measures["y_end"] = lambda u, p: shooting.segment_ends(u, p)[-2, -1, 11]
    units = {name: "rad" for name in gamma_names(n)}
    if ends == "arch":
        units["end_angle"] = "rad"
    description = {"scene": "chain", "n": n, "ends": ends, **rig, **shooting_options.to_json()}
    problem = shooting.problem(params, measures=measures, units=units, description=description,
                               kernel_key=shooting.kernel_key(description))

    def start(*args, **kwargs):
        raise SceneError("a bigon chain is started by rodnet.scenes.chain.chain_start (free, arch) "
                         "or by the ring's states (ring)")

    scene = Scene("chain", problem, shooting, start)
    return scene


def chain_start(scene: Scene, cells: Sequence, gammas: Sequence[float], bigon_scene: Scene,
                bigon_params: Sequence[dict]) -> tuple[np.ndarray, dict]:
    """An exact start of a free chain or an arch from bigon solutions ``cells`` at ``gammas``.

    For the arch the support is placed where the free chain's last node is
    (``end_x``, ``end_y``, ``end_angle``), so the composed state is an equilibrium of
    both. Returns ``(u, params)`` (float values; angles in radians).
    """
    desc = scene.problem.description
    if desc.get("ends") not in ("free", "arch"):
        raise SceneError(f"chain_start builds free chains and arches, not a {desc.get('ends')!r} chain")
    u, poses = compose_cells(scene.shooting, cells, gammas, bigon_scene.shooting, bigon_params)
    params = scene.problem.param_values({name: float(g) for name, g in zip(gamma_names(len(gammas)), gammas)})
    if desc["ends"] == "arch":
        X, angles = poses[-1]
        if abs(X[2]) > 1e-9 or abs(angles[1]) > 1e-9 or abs(angles[2]) > 1e-9:
            raise SceneError(f"the free chain's tip is out of the x-y plane (z = {X[2]:.3g}, theta = {angles[1]:.3g}, "
                             f"phi = {angles[2]:.3g}); an arch support holds a planar tip")
        params.update({"end_x": float(X[0]), "end_y": float(X[1]), "end_angle": float(angles[0])})
    return np.asarray(u), params
