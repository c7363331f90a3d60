r"""Bigon rings (paper section 6): ``n`` bigon cells in series, closed into a loop.

Kinematics (paper Fig. bigonRingKinematics; where the figure is not available
as text our choices are stated):

* Nodes ``"1" .. "n"``; node ``"n"`` is clamped at the origin with the identity
  frame (shared normal ``d2 = -y``, width direction ``d1 = z``, chain direction
  ``d3 = x``); nodes ``"1" .. "n-1"`` are free rigid with three Euler angles each
  (3-1-2, eq. eulerparameter), the frame of the node's chain direction: ``d3`` is
  the bisector of the node's two tangents.
* Cell ``i`` (``1 <= i <= n``) joins node ``i-1`` (node ``0`` is node ``n``) to node
  ``i`` with strips ``2i-1`` and ``2i``; each leaves node ``i-1`` by its ``0`` end
  and enters node ``i`` by its ``1`` end. Angles about the shared normal:
  strip ``2i-1`` at ``+gamma/2`` (``0`` end) and ``-gamma/2`` (``1`` end), strip
  ``2i`` at ``-gamma/2`` and ``+gamma/2``, as in the single bigon. At each node the
  four strips then make two continuous tangents (strip ``2i`` enters at
  ``+gamma/2`` and strip ``2i+1`` leaves at ``+gamma/2``), as the paper states.

Unknowns: ``14`` per strip (``28 n``) and ``3 (n-1)`` Euler angles, ``31 n - 3`` in
all before segmenting; conditions ``28`` at the clamp and ``31`` at each free node.

A planar ring lies in the ``x-y`` plane (the plane of the chain direction and the
normal): the strips' normals point radially and their widths along ``z``, so
the ring is a band and its cells bulge radially, inward (``I``) or outward
(``O``), or take the S shape of the bigon's second mode (``S``).

Exact states used as starts:

* the doubly covered circle at ``gamma = 0``: every strip an arc with
  ``k1 = 2 pi / n``, ``k2 = tau = 0``, ``N = 0`` (radius ``n / 2 pi``). At
  ``gamma = 0`` ``F_u`` is singular (the bigon's self-stress mode, in each cell),
  so :func:`circle_guess` is a guess for small ``gamma > 0`` (arcs with the bigon's
  in-plane curvature ``k2 = -+gamma`` added) that Newton corrects;
* the three-loop spherical state (``n`` even), exact at every ``gamma``: every
  strip a great semicircle of the sphere of radius ``1/pi`` through the origin
  and ``(0, 2/pi, 0)``, ``k1 = pi``, ``k2 = tau = 0``, ``N = 0``; even nodes sit at
  the origin with the identity frame, odd nodes at ``(0, 2/pi, 0)`` with the frame
  turned by ``pi`` about ``z`` (Euler angles ``(pi, 0, 0)``), independently of
  ``gamma`` and ``w/t``.

Applied moments (for building states, and as loads in their own right): with
``load_pattern`` (a tuple of ``n`` signs, one per cell) node ``j`` carries the
moment ``load * c_j e_z`` with ``c_j = s_j - s_{j+1}`` (``s_i`` the sign of cell
``i``; ``c_n`` is absorbed by the clamp). A cell with sign ``+1`` is bent by the
pair ``+load e_z`` at its first node and ``-load e_z`` at its second; the pair is
self-equilibrated, so the clamp reaction vanishes.

Measures: ``epsilon`` (total normalised elastic energy
``0.5 sum_i int (a k1^2 + b k2^2 + tau^2) ds``), ``psi_<n-1>``, ``theta_<n-1>``,
``phi_<n-1>`` (the Euler angles of node ``n-1``, e.g. ``theta_5`` for ``n = 6`` and
``theta_14`` for ``n = 15``: a nonzero ``theta`` means out of plane), ``z_max``
(largest ``|z|`` of any node: 0 for a planar ring) and ``mu_max``.
The overcurvature ``n alpha / 180 deg`` needs the tangent angle ``alpha`` of the
*isolated* bigon at the same ``gamma`` and ``w/t``; it is not a function of the
ring's state and is computed by :func:`rodnet.overcurvature.overcurvature`.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from continuation.kernels import jacobian_kernel
from rodnet.errors import SceneError
from rodnet.material import scene_material
from rodnet.network import Attach, Clamped, FrameSpring, FreeRigid, Network, NetworkError, Node, PrescribedFrame, \
    RotationControl, Strip
from rodnet.params import Expr
from rodnet.rotations import about_d2, axis_angle, quat_mul, quat_to_euler312, rotation_matrix, tangent
from rodnet.scenes.ring_symmetry import BROKEN_BY, mirror_arrays, mirror_mode
from rodnet.scenes.scene import Scene, takes_shooting_options
from rodnet.shooting import ShootingOptions

__all__ = ["ring", "ring_network", "arc_states", "cell_signs", "cell_turning", "covering", "CELL_KINDS", "RING_SHOOTING"]

CELL_KINDS = {"I": 0, "O": 1, "S": 2}
"""Cell letters of a ring pattern: inward, outward, S (bigon second mode)."""


def cell_signs(cells: str) -> tuple[int, ...]:
    """Load signs per cell for building a pattern: ``I -> 0`` (no load), ``O -> +1``, ``S -> 0``.

    ``O`` cells are bent outward by a moment pair (see the module docstring);
    ``S`` cells get no load (they are not built yet, :mod:`rodnet.scenes.ring_states`).
    """
    return tuple(1 if c == "O" else 0 for c in cells)


def check_cells(cells: str, n: int | None = None) -> str:
    """Validate a cell pattern (a string of ``I``, ``O``, ``S``), returning it upper-cased."""
    if not isinstance(cells, str) or not cells:
        raise SceneError(f"a cell pattern is a string of I, O, S such as 'IIIIIO', got {cells!r}")
    cells = cells.upper()
    bad = sorted(set(cells) - set(CELL_KINDS))
    if bad:
        raise SceneError(f"cell pattern {cells!r}: unknown letters {bad}; use I (inward), O (outward), S")
    if n is not None and len(cells) != n:
        raise SceneError(f"cell pattern {cells!r} has {len(cells)} cells but the ring has n = {n}")
    return cells


RING_SHOOTING = ShootingOptions(segments=2, steps=8)
"""The ring's shooting settings unless told otherwise: 2 segments per strip, 8 Dopri8 steps each."""

TWIST_PARAM = "twist"
"""The parameter of the prescribed twist of rotation-controlled nodes (``twist_nodes``), rad."""

STIFFNESS_PARAM = "stiffness"
"""The stiffness parameter of the rotational springs of ``spring_nodes``."""

RELEASE_PARAM = "release"
"""The parameter that scales the torques of moment-controlled nodes (``twist_nodes``)."""


def ring_network(n: int, material, *, load_pattern: tuple[int, ...] | None = None,
                 load_param: str = "load", gravity: bool = False,
                 node_loads: tuple | None = None, twist_nodes: tuple | None = None,
                 frame_nodes: tuple | None = None, spring_nodes: tuple | None = None,
                 charts: tuple | None = None) -> Network:
    """The :class:`Network` of an ``n``-cell bigon ring (see the module docstring).

    ``node_loads``: applied loads proportional to the parameter ``load_param``, a
    tuple of ``(j, moment, force)`` with ``j`` a free node (``1 .. n-1``) and
    ``moment``, ``force`` 3 Cartesian coefficients each (dead loads: node ``j``
    carries ``load * moment`` and ``load * force``); they add to ``load_pattern``.

    ``twist_nodes``: free nodes made :class:`rodnet.network.RotationControl`, a tuple
    of ``(j, axis, reference, angle, torque)``, exactly one of ``angle``, ``torque`` a
    number and the other ``None``: node ``j``'s roll about its own chain direction
    ``d3`` relative to the ring's normal ``z`` (``measure="roll"``), counted from the
    ``reference`` frame (a unit quaternion), is ``angle * twist`` (rotation control,
    parameter :data:`TWIST_PARAM`, the torque an unknown; ``angle = 0`` holds the
    node's roll while others turn), or the node carries the work-conjugate moment
    ``torque * release`` (moment control, parameter :data:`RELEASE_PARAM`).
    ``axis`` (the node's chain direction in the reference) is the ``d1`` of the
    Euler angles' base frame, so the node's Euler angles do not lock when its
    normal turns vertical.

    ``frame_nodes``: free nodes made :class:`rodnet.network.PrescribedFrame`, a tuple of
    ``(j, axis, reference, angle)``: node ``j``'s frame is ``reference`` turned about the
    spatial ``axis`` by ``angle * twist`` (parameter :data:`TWIST_PARAM`; ``angle = 0``
    holds the frame); its position is free and the holding moment is its unknowns.

    ``spring_nodes``: free nodes made :class:`rodnet.network.FrameSpring`, a tuple of
    ``(j, target)``: node ``j`` is tied to the frame ``target`` (a unit quaternion) by a
    rotational spring of stiffness parameter :data:`STIFFNESS_PARAM`. The node's Euler
    angles are counted from ``target`` (its chart, see :class:`rodnet.network.FreeRigid`).

    ``charts``: free nodes whose Euler angles are counted from a given frame, a tuple of
    ``(j, chart)`` (a unit quaternion): ``q_node = chart (x) q_312(psi, theta, phi)``.
    Give a node its own frame as chart where it stands near the angles' lock
    ``theta = +-pi/2`` (a cell turned out of plane by a quarter turn about its chain).
    """
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 2:
        raise NetworkError(f"a bigon ring needs an integer number of cells n >= 2, got {n!r}")
    n = int(n)
    half, mhalf = Expr(coef=0.5, param="gamma"), Expr(coef=-0.5, param="gamma")
    strips = tuple(Strip(str(k), material, 1.0) for k in range(1, 2 * n + 1))
    coef = [0.0] * (n + 1)  # coef[j]: moment multiplier at node j (1..n)
    if load_pattern is not None:
        if len(load_pattern) != n:
            raise NetworkError(f"load pattern has {len(load_pattern)} entries for {n} cells")
        for i, s in enumerate(load_pattern, start=1):
            coef[i - 1 if i > 1 else n] += float(s)  # +s at the cell's first node
            coef[i] -= float(s)  # -s at its second node
    # moment (0, 0, c_j load) of the load pattern, plus the node loads
    moments = {j: [Expr(), Expr(), Expr(coef=coef[j], param=load_param)] for j in range(1, n) if coef[j] != 0.0}
    forces = {}
    for j, m, f in check_node_loads(node_loads, n):
        for target, vec in ((moments, m), (forces, f)):
            if any(vec):
                old = target.get(j, [Expr(), Expr(), Expr()])
                target[j] = [Expr(coef=e.coef + c, param=load_param) if (e.coef + c) else Expr() for e, c in zip(old, vec)]
    twists = {j: rest for j, *rest in check_twist_nodes(twist_nodes, n)}
    frames = {j: rest for j, *rest in check_frame_nodes(frame_nodes, n)}
    springs = dict(check_spring_nodes(spring_nodes, n))
    chart_of = dict(check_charts(charts, n))
    if set(chart_of) & (set(twists) | set(frames) | set(springs)):
        raise NetworkError(f"nodes {sorted(set(chart_of) & (set(twists) | set(frames) | set(springs)))} are charted "
                           f"and controlled; charts are for free nodes (a spring-tied node's chart is its target)")
    if (set(twists) | set(frames)) & set(springs):
        raise NetworkError(f"nodes {sorted((set(twists) | set(frames)) & set(springs))} have two controls")
    if set(twists) & set(frames):
        raise NetworkError(f"nodes {sorted(set(twists) & set(frames))} are both twisted and frame-prescribed")
    nodes = []
    for j in range(1, n + 1):
        arriving, leaving = j, j + 1 if j < n else 1  # cells entering / leaving node j
        # the frames turn by 2 pi (times the number of loops, odd for the states
        # built here) around the ring: the arriving quaternions at the clamp are -q
        qs = -1 if j == n else 1
        ends = (
            Attach(str(2 * arriving - 1), 1, mhalf, qs),
            Attach(str(2 * arriving), 1, half, qs),
            Attach(str(2 * leaving - 1), 0, half),
            Attach(str(2 * leaving), 0, mhalf),
        )
        if j == n:
            kind = Clamped()
        elif j in springs:
            if j in moments:
                raise NetworkError(f"node {j}: a spring-tied node takes no applied moment")
            kind = FrameSpring(target=springs[j], stiffness=Expr(coef=1.0, param=STIFFNESS_PARAM),
                               force=tuple(forces[j]) if j in forces else None, chart=springs[j])
        elif j in frames:
            axis, reference, angle = frames[j]
            if j in moments:
                raise NetworkError(f"node {j}: a frame-prescribed node takes no applied moment")
            kind = PrescribedFrame(axis=axis, reference=reference, angle=Expr(coef=angle, param=TWIST_PARAM),
                                   force=tuple(forces[j]) if j in forces else None)
        elif j in twists:
            axis, reference, angle, torque = twists[j]
            control = (dict(angle=Expr(coef=angle, param=TWIST_PARAM)) if torque is None
                       else dict(torque=Expr(coef=torque, param=RELEASE_PARAM)))
            # the roll about the node's own d3 relative to the ring's normal z (a twist
            # about a fixed axis lets the node turn in the plane instead); Euler angles
            # about a base with d1 along the chain direction ``axis`` (no lock when d2 is vertical)
            kind = RotationControl(axis=(0.0, 0.0, 1.0), measure="roll", base_axis=axis, reference=reference, **control,
                                   moment=tuple(moments[j]) if j in moments else None,
                                   force=tuple(forces[j]) if j in forces else None)
        else:
            kind = FreeRigid(moment=tuple(moments[j]) if j in moments else None,
                             force=tuple(forces[j]) if j in forces else None,
                             chart=chart_of.get(j, (1.0, 0.0, 0.0, 0.0)))
        nodes.append(Node(str(j), kind, ends))
    return Network(tuple(nodes), strips, gravity=Expr(coef=1.0, param="g") if gravity else None)


def _is_free_node(j, n: int) -> bool:
    """Whether ``j`` names a free node of an ``n``-cell ring: an integer (not a bool) in ``1..n-1``."""
    return not isinstance(j, bool) and isinstance(j, (int, np.integer)) and 1 <= int(j) <= n - 1


def check_node_loads(node_loads, n: int) -> tuple:
    """Validate ``node_loads`` (see :func:`ring_network`): a tuple of ``(j, moment, force)``.

    Returns it normalised to ``((int j, (3 floats), (3 floats)), ...)`` (hashable);
    ``None`` gives ``()``.
    """
    if node_loads is None:
        return ()
    out = []
    try:
        items = list(node_loads)
    except TypeError:
        raise NetworkError(f"node_loads is a tuple of (node, moment, force), got {node_loads!r}") from None
    for item in items:
        try:
            j, m, f = item
            m = tuple(float(c) for c in m)
            f = tuple(float(c) for c in f)
        except (TypeError, ValueError):
            raise NetworkError(f"a node load is (node, (mx, my, mz), (fx, fy, fz)), got {item!r}") from None
        if not _is_free_node(j, n):
            raise NetworkError(f"node loads act on the free nodes 1..{n - 1} (node {n} is clamped), got node {j!r}")
        if len(m) != 3 or len(f) != 3 or not all(map(math.isfinite, m + f)):
            raise NetworkError(f"node {j}: a moment and a force have 3 finite components each, got {m!r}, {f!r}")
        out.append((int(j), m, f))
    return tuple(out)


def check_twist_nodes(twist_nodes, n: int) -> tuple:
    """Validate ``twist_nodes`` (see :func:`ring_network`), normalised to a hashable tuple
    ``((int j, (3 floats), (4 floats), float | None, float | None), ...)``; ``None`` gives ``()``."""
    if twist_nodes is None:
        return ()
    out = []
    for item in twist_nodes:
        try:
            j, axis, ref, angle, torque = item
            axis = tuple(float(c) for c in axis)
            ref = tuple(float(c) for c in ref)
            angle = None if angle is None else float(angle)
            torque = None if torque is None else float(torque)
        except (TypeError, ValueError):
            raise NetworkError(f"a twisted node is (node, (ax, ay, az), (q1, q2, q3, q4), angle, torque), "
                               f"got {item!r}") from None
        if (angle is None) == (torque is None):
            raise NetworkError(f"node {j}: give exactly one of the twist's angle coefficient and its torque, "
                               f"got {item!r}")
        if not _is_free_node(j, n):
            raise NetworkError(f"twisted nodes are free nodes 1..{n - 1} (node {n} is clamped), got node {j!r}")
        if len(axis) != 3 or len(ref) != 4:
            raise NetworkError(f"node {j}: a twist axis has 3 components and a reference frame 4, got {item!r}")
        out.append((int(j), axis, ref, angle, torque))
    if len({j for j, *_ in out}) != len(out):
        raise NetworkError(f"a node is twisted at most once, got nodes {[j for j, *_ in out]}")
    return tuple(out)


def _unit(q, what) -> tuple[float, float, float, float]:
    """``q`` (4 floats, unit norm to 1e-6) normalised exactly."""
    q = np.asarray(q, dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(norm - 1.0) > 1e-6:
        raise NetworkError(f"{what} is a unit quaternion (q1, q2, q3, q4), got {q.tolist()!r}")
    return tuple(float(v) for v in q / norm)


def _node_quaternions(items, n: int, *, form: str, not_free: str, what: str, twice: str) -> tuple:
    """Validate ``(node, quaternion)`` pairs for free nodes: ``((int j, (4 floats, unit)), ...)``,
    ``None`` gives ``()``. The messages: ``form`` (a malformed pair), ``not_free`` (a node that is
    not free; ``{n}`` and ``{j}`` filled in), ``what`` (the quaternion, ``{j}`` filled in) and
    ``twice`` (a node given twice)."""
    if items is None:
        return ()
    out = []
    for item in items:
        try:
            j, q = item
            q = tuple(float(c) for c in q)
        except (TypeError, ValueError):
            raise NetworkError(f"{form}, got {item!r}") from None
        if not _is_free_node(j, n):
            raise NetworkError(not_free.format(n=n, free=n - 1, j=j, item=item))
        out.append((int(j), _unit(q, what.format(j=j))))
    if len({j for j, _ in out}) != len(out):
        raise NetworkError(f"{twice}, got nodes {[j for j, _ in out]}")
    return tuple(out)


def check_charts(charts, n: int) -> tuple:
    """Validate ``charts`` (see :func:`ring_network`): ``((int j, (4 floats, unit)), ...)``; ``None`` gives ``()``."""
    return _node_quaternions(charts, n, form="a node chart is (node, (q1, q2, q3, q4))",
                             not_free="charted nodes are free nodes 1..{free} (node {n} is clamped), got node {j!r}",
                             what="node {j}'s chart", twice="a node has at most one chart")


def check_spring_nodes(spring_nodes, n: int) -> tuple:
    """Validate ``spring_nodes`` (see :func:`ring_network`): ``((int j, (4 floats, unit)), ...)``; ``None`` gives ``()``."""
    return _node_quaternions(spring_nodes, n, form="a spring-tied node is (node, (q1, q2, q3, q4))",
                             not_free="spring-tied nodes are free nodes 1..{free} with a target quaternion, got {item!r}",
                             what="node {j}'s spring target", twice="a node is spring-tied at most once")


def check_frame_nodes(frame_nodes, n: int) -> tuple:
    """Validate ``frame_nodes`` (see :func:`ring_network`), normalised to a hashable tuple
    ``((int j, (3 floats), (4 floats), float), ...)``; ``None`` gives ``()``."""
    if frame_nodes is None:
        return ()
    out = []
    for item in frame_nodes:
        try:
            j, axis, ref, angle = item
            axis, ref, angle = tuple(float(c) for c in axis), tuple(float(c) for c in ref), float(angle)
        except (TypeError, ValueError):
            raise NetworkError(f"a frame-prescribed node is (node, (ax, ay, az), (q1, q2, q3, q4), angle), "
                               f"got {item!r}") from None
        if not _is_free_node(j, n):
            raise NetworkError(f"frame-prescribed nodes are free nodes 1..{n - 1}, got node {j!r}")
        if len(axis) != 3 or len(ref) != 4:
            raise NetworkError(f"node {j}: an axis has 3 components and a reference frame 4, got {item!r}")
        out.append((int(j), axis, ref, angle))
    if len({j for j, *_ in out}) != len(out):
        raise NetworkError(f"a node's frame is prescribed at most once, got nodes {[j for j, *_ in out]}")
    return tuple(out)


def arc_states(q0, x0, curvature, s):
    r"""States of an unloaded strip of constant body curvature, ``(n_s, 13)`` float64.

    With ``(k1, k2, tau) = curvature`` the frame turns about the fixed body axis
    ``omega = (tau, -k2, k1)`` (components on ``e1, e2, e3``; ``d3 = R e1``,
    ``d2 = -R e2``, ``d1 = R e3``): ``q(s) = q0 (x) q_axis(omega/|omega|, |omega| s)``
    and ``x(s) = x0 + R0 int_0^s R_omega(sigma) e1 d sigma`` in closed form. ``N = 0``.
    Such an arc is an equilibrium only for special curvatures (a principal axis); it
    is used as a start or a guess.
    """
    q0 = jnp.asarray(q0, dtype=jnp.float64)
    x0 = jnp.asarray(x0, dtype=jnp.float64)
    k1, k2, tau = (jnp.asarray(c, dtype=jnp.float64) for c in curvature)
    s = jnp.asarray(s, dtype=jnp.float64)
    omega = jnp.stack([tau, -k2, k1])
    w = jnp.linalg.norm(omega)
    safe_w = jnp.where(w > 1e-300, w, 1.0)
    axis = jnp.where(w > 1e-300, omega / safe_w, jnp.array([0.0, 0.0, 1.0]))
    q = quat_mul(jnp.broadcast_to(q0, s.shape + (4,)), jax.vmap(lambda si: axis_angle(axis, w * si))(s))
    e1 = jnp.array([1.0, 0.0, 0.0])
    par = axis[0] * axis  # (a . e1) a
    perp = e1 - par
    cross = jnp.cross(axis, e1)
    ws = w * s
    # int_0^s cos(w t) dt = s sinc(ws), int_0^s sin(w t) dt = s (1 - cos ws)/(ws)
    sinc = jnp.sinc(ws / jnp.pi)
    half = 0.5 * ws
    versine = s * jnp.sinc(half / jnp.pi) * jnp.sin(half)  # (1 - cos ws)/w = 2 sin^2(ws/2)/w
    local = s[:, None] * par + (s * sinc)[:, None] * perp + versine[:, None] * cross
    R0 = rotation_matrix(q0)
    x = x0 + local @ R0.T
    zeros = jnp.zeros(s.shape)
    curv = jnp.stack([jnp.broadcast_to(k1, s.shape), jnp.broadcast_to(k2, s.shape), jnp.broadcast_to(tau, s.shape)], axis=1)
    return jnp.concatenate([jnp.stack([zeros, zeros, zeros], axis=1), curv, q, x], axis=1)


def _arcs(q0, x0, curvature, s_starts):
    """:func:`arc_states` of every strip at once: ``q0 (K, 4)``, ``x0 (K, 3)``, ``curvature``
    three ``(K,)`` arrays, ``s_starts (M,)`` -> ``(K, M, 13)``, in one batched evaluation."""
    return jax.vmap(arc_states, in_axes=(0, 0, 0, None))(q0, x0, jnp.stack(curvature, axis=1), s_starts)


@functools.partial(jax.jit, static_argnums=(0, 1))
def _circle_guess(n: int, M: int, g) -> tuple[jax.Array, jax.Array]:
    """Arcs of the doubly covered circle with the bigon's in-plane curvature ``-+gamma``:
    the segment start states ``Y (2 n, M, 13)`` and the Euler angles of nodes ``1 .. n-1``,
    ``(n - 1, 3)``, for :meth:`rodnet.shooting.Shooting.pack`. Compiled once per ``(n, M)``:
    run operation by operation, a ring's start cost more than a warm trace's kernel calls."""
    g = jnp.asarray(g, dtype=jnp.float64)
    c = 2.0 * np.pi / n
    R = n / (2.0 * np.pi)
    # strips in order (cell 1 strip +, cell 1 strip -, cell 2 strip +, ...); node i-1 of cell
    # i on the circle of centre (0, R, 0)
    phi0 = np.repeat(c * np.arange(n), 2)
    sign = np.tile([1.0, -1.0], n)
    x0 = np.stack([R * np.sin(phi0), R * (1.0 - np.cos(phi0)), np.zeros_like(phi0)], axis=1)
    q0 = quat_mul(axis_angle(jnp.array([0.0, 0.0, 1.0]), phi0), about_d2(sign * 0.5 * g))
    Y = _arcs(q0, x0, (jnp.full(2 * n, c), -sign * g, jnp.zeros(2 * n)), jnp.arange(M, dtype=jnp.float64) / M)
    # node j's frame: turned by c j about z, i.e. Euler angles (c j, 0, 0), the angle kept
    # unwrapped so the quaternions follow the strips continuously
    return Y, jnp.asarray(np.stack([c * np.arange(1, n), np.zeros(n - 1), np.zeros(n - 1)], axis=1))


@functools.partial(jax.jit, static_argnums=(0, 1))
def _three_loop_guess(n: int, M: int, g) -> tuple[jax.Array, jax.Array]:
    """The exact spherical three-loop state (``n`` even), any ``gamma``: ``(Y, node angles)``
    as :func:`_circle_guess` gives them."""
    g = jnp.asarray(g, dtype=jnp.float64)
    # node i-1 of cell i turned by pi (i-1) about z (the quaternion sign kept continuous),
    # even nodes at the origin, odd ones opposite
    turn = np.repeat(np.pi * np.arange(n), 2)
    sign = np.tile([1.0, -1.0], n)
    odd = np.repeat(np.arange(n) % 2, 2).astype(np.float64)
    x0 = np.stack([np.zeros(2 * n), odd * 2.0 / np.pi, np.zeros(2 * n)], axis=1)
    q0 = quat_mul(axis_angle(jnp.array([0.0, 0.0, 1.0]), turn), about_d2(sign * 0.5 * g))
    Y = _arcs(q0, x0, (jnp.full(2 * n, np.pi), jnp.zeros(2 * n), jnp.zeros(2 * n)),
              jnp.arange(M, dtype=jnp.float64) / M)
    return Y, jnp.asarray(np.stack([np.pi * np.arange(1, n), np.zeros(n - 1), np.zeros(n - 1)], axis=1))


@takes_shooting_options(RING_SHOOTING)
def ring(
    n: int = 6,
    w_over_t: float = 8.0,
    *,
    a: float | None = None,
    b: float | None = None,
    shooting_options: ShootingOptions,
    gamma: float = math.radians(2.0),
    load_cells: str | None = None,
    gravity: bool = False,
    node_loads: tuple | None = None,
    twist_nodes: tuple | None = None,
    frame_nodes: tuple | None = None,
    spring_nodes: tuple | None = None,
    charts: tuple | None = None,
) -> Scene:
    """Build the ``n``-cell bigon ring scene.

    Args:
        n: number of cells ``N_b`` (>= 2); ``2 n`` strips of length 1.
        w_over_t: aspect ratio (parameter ``w_over_t``) unless ``a`` and ``b`` are given.
        a, b: rigidity ratios given directly (both or neither; parameters ``a``, ``b``).
        shooting_options: shooting segments per strip (default 2), Runge--Kutta steps
            per segment (default 8), solver and method (:data:`RING_SHOOTING`,
            :class:`rodnet.shooting.ShootingOptions`; its fields may be given as keywords).
        gamma: default value of ``gamma`` (rad).
        load_cells: a cell pattern whose ``O`` cells get the applied moment pairs
            of parameter ``load`` (see the module docstring); ``None``: no loads are
            compiled.
        node_loads: applied moments and forces at free nodes, proportional to
            the parameter ``load``: a tuple of ``(j, (mx, my, mz), (fx, fy, fz))``
            (Cartesian dead loads, see :func:`ring_network`); they add to the
            pairs of ``load_cells``.
        twist_nodes: rotation- or moment-controlled free nodes (see
            :func:`ring_network`): parameter ``twist`` (rad) or ``release``, and a
            measure ``torque_<j>`` (the multiplier) for each rotation-controlled node.
        frame_nodes: free nodes with a prescribed frame turned by ``twist`` (see
            :func:`ring_network`); measures ``torque_<j>``: the holding moment about
            the node's axis.
        spring_nodes: free nodes tied to target frames by rotational springs of
            stiffness ``stiffness`` (see :func:`ring_network`).
        charts: ``(j, chart)`` pairs: free node ``j``'s Euler angles are counted from the
            frame ``chart`` (see :func:`ring_network`), so a node turned near the angles'
            lock can be followed.
        gravity: compile the gravity load ``-g z`` per unit length (parameter ``g``).

    Returns:
        A :class:`Scene` with parameters ``gamma`` (rad), ``w_over_t`` (or ``a``, ``b``)
        and, when compiled, ``load`` and ``g``; ``start(gamma, state)`` with ``state``
        ``"circle"`` (a guess near the doubly covered circle) or ``"three-loop"`` (exact).
        Scenes of the same structure share one :class:`Problem` and so its compiled
        kernels. A scene whose ``start(gamma)`` builds a named state (``"IIIIIO"``,
        ``"T2"``, ...) is :func:`rodnet.scenes.ring_states.ring_state`.
    """
    # normalised cache key: w/t is unused when a, b are given
    return _ring_core(int(n) if isinstance(n, (int, np.integer)) and not isinstance(n, bool) else n,
                        None if w_over_t is None or a is not None else float(w_over_t), a, b, shooting_options,
                        float(gamma), load_cells, bool(gravity),
                        check_node_loads(node_loads, int(n)) if isinstance(n, (int, np.integer)) else node_loads,
                        check_twist_nodes(twist_nodes, int(n)) if isinstance(n, (int, np.integer)) else twist_nodes,
                        check_frame_nodes(frame_nodes, int(n)) if isinstance(n, (int, np.integer)) else frame_nodes,
                        check_spring_nodes(spring_nodes, int(n)) if isinstance(n, (int, np.integer)) else spring_nodes,
                        check_charts(charts, int(n)) if isinstance(n, (int, np.integer)) else charts)


@functools.lru_cache(maxsize=64)
def _ring_core(n, w_over_t, a, b, shooting_options, gamma, load_cells, gravity, node_loads=(),
               twist_nodes=(), frame_nodes=(), spring_nodes=(), charts=()) -> Scene:
    """The ring scene of :func:`ring` without a named state, cached by its structure
    (``start(gamma, state="circle" | "three-loop")``)."""
    if not math.isfinite(float(gamma)):
        raise SceneError(f"gamma must be finite, got {gamma!r}")
    material, rig = scene_material(w_over_t, a=a, b=b)
    params = {"gamma": float(gamma), **rig}
    load_pattern = None
    if load_cells is not None:
        load_pattern = cell_signs(check_cells(load_cells, n))
    if load_cells is not None or node_loads:
        params["load"] = 0.0
    if gravity:
        params["g"] = 0.0
    if any(t is None for *_, t in twist_nodes) or frame_nodes:
        params[TWIST_PARAM] = 0.0
    if spring_nodes:
        params[STIFFNESS_PARAM] = 0.0
    if any(t is not None for *_, t in twist_nodes):
        params[RELEASE_PARAM] = 1.0
    network = ring_network(n, material, load_pattern=load_pattern, gravity=gravity, node_loads=node_loads or None,
                           twist_nodes=twist_nodes or None, frame_nodes=frame_nodes or None,
                           spring_nodes=spring_nodes or None, charts=charts or None)
    network.check_params(params)
    shooting = shooting_options.shooting(network)
    K, M = shooting.K, shooting.M
    last = network.node_unknown_offset[network.node_index(str(n - 1))]

    def circle_guess(g):
        Y, node_u = _circle_guess(n, M, g)
        return shooting.pack(Y, jnp.zeros(K), node_u)

    def three_loop(g):
        """The exact spherical three-loop state (``n`` even), any ``gamma``."""
        if n % 2:
            raise SceneError(f"the three-loop (spherical) state needs an even number of cells, got n = {n}")
        Y, node_u = _three_loop_guess(n, M, g)
        return shooting.pack(Y, jnp.zeros(K), node_u)

    def start(gamma_value, state: str = "circle"):
        """``u0`` float64 ``(n_unknowns,)``: ``state="circle"`` (a guess near the doubly
        covered circle, for small ``gamma``; correct it with Newton) or ``"three-loop"`` (exact)."""
        if state == "circle":
            return circle_guess(gamma_value)
        if state == "three-loop":
            return three_loop(gamma_value)
        raise SceneError(f"unknown start state {state!r}; use 'circle' or 'three-loop'")

    def epsilon(u, p):
        return jnp.sum(shooting.strip_energies(u, p))

    last_kind = network.nodes[network.node_index(str(n - 1))].kind
    if getattr(last_kind, "chart", (1.0, 0.0, 0.0, 0.0)) != (1.0, 0.0, 0.0, 0.0):
        def node_angle(j):
            # the paper's (absolute) Euler angles of a charted node, from its frame
            return lambda u, p: quat_to_euler312(last_kind.frame(shooting.unpack(u)[2][last:last + 3]))[j]
    else:
        def node_angle(j):
            return lambda u, p: shooting.unpack(u)[2][last + j]

    def z_max(u, p):
        Y = shooting.unpack(u)[0]
        return jnp.max(jnp.abs(Y[:, 0, 12]))

    def mu_max(u, p):
        return jnp.max(jnp.abs(shooting.unpack(u)[1]))

    tag = str(n - 1)
    measures = {
        "epsilon": epsilon,
        f"psi_{tag}": node_angle(0),
        f"theta_{tag}": node_angle(1),
        f"phi_{tag}": node_angle(2),
        "z_max": z_max,
        "mu_max": mu_max,
    }
    for j, *_, torque in twist_nodes:
        if torque is None:  # the multiplier of node j's twist
            at = network.node_unknown_offset[network.node_index(str(j))] + 3
            measures[f"torque_{j}"] = lambda u, p, at=at: shooting.unpack(u)[2][at]
    for j, axis, *_ in frame_nodes:  # the holding moment about the turning axis
        at = network.node_unknown_offset[network.node_index(str(j))]
        measures[f"torque_{j}"] = lambda u, p, at=at, ax=jnp.asarray(axis): jnp.dot(ax, shooting.unpack(u)[2][at:at + 3])
    units = {"gamma": "rad", f"psi_{tag}": "rad", f"theta_{tag}": "rad", f"phi_{tag}": "rad"}
    if TWIST_PARAM in params:
        units[TWIST_PARAM] = "rad"
    description = {
        "scene": "ring",
        "n": int(n),
        **rig,
        **shooting_options.to_json(),
    }
    if load_cells is not None:
        description["load_cells"] = check_cells(load_cells, n)
    if node_loads:
        description["node_loads"] = [[j, list(m), list(f)] for j, m, f in node_loads]
    if spring_nodes:
        description["spring_nodes"] = [[j, list(t)] for j, t in spring_nodes]
    if charts:
        description["charts"] = [[j, list(c)] for j, c in charts]
    if frame_nodes:
        description["frame_nodes"] = [[j, list(ax), list(ref), c] for j, ax, ref, c in frame_nodes]
    if twist_nodes:
        description["twist_nodes"] = [[j, list(ax), list(ref), c, t] for j, ax, ref, c, t in twist_nodes]
    if gravity:
        description["gravity"] = True
    free = not any(k in description for k in BROKEN_BY)
    if free:
        mirror_signs_, mirror_perm_ = mirror_arrays(shooting)

    def describe_kernel(u, p_values, kernel):
        # the mode's parity under the mirror z -> -z that swaps each cell's strips (a symmetry of
        # the free ring only: loads, controls and charts break it). At a located branch point the
        # corrector's state has drifted off the mirror's fixed subspace by rounding amplified along
        # the kernel (at a double point, enough to mix the kernel vectors' parities); the
        # mode is read from F_u at the state's symmetric part, where F_u is block diagonal.
        u = np.asarray(u, dtype=np.float64)
        image = mirror_signs_ * u[mirror_perm_]
        if np.max(np.abs(image - u)) > 1e-4 * max(1.0, float(np.max(np.abs(u)))):
            return mirror_mode(shooting, kernel)  # not a symmetric state: the vectors as they are
        # compiled once per scene (called eagerly, the integrator's scan was traced and its
        # executable fetched again at every branch point) and stored with the step kernel
        fu = np.asarray(jacobian_kernel(problem)(0.5 * (u + image), problem.inputs(problem.param_values(dict(p_values)))))
        m = np.asarray(kernel).shape[1]
        null = np.linalg.svd(fu)[2][-m:].T  # (n, m) the m smallest right singular vectors
        return mirror_mode(shooting, np.vstack([null, np.zeros((1, m))]))

    problem = shooting.problem(
        params,
        measures=measures,
        units=units,
        description=description,
        kernel_key=shooting.kernel_key(description),
        describe_kernel=describe_kernel if free else None,
    )
    return Scene("ring", problem, shooting, start)



def cell_curvatures(scene: Scene, u, p, s=(0.25, 0.5, 0.75)) -> np.ndarray:
    r"""Easy-axis curvature ``k1`` of every cell at ``s``, mean of its two strips, ``(n, len(s))``.

    ``k1`` (bending about the width direction ``d1``) is positive where a strip
    turns towards ``-d2``; on the doubly covered circle ``k1 = 2 pi / n > 0``
    everywhere, the cell turning towards the ring's inside. A cell bent inward
    (``I``) keeps ``k1 > 0`` at its middle, one bent outward (``O``) has ``k1 < 0``
    there, and an S-shaped cell (``S``, the bigon's second mode) has ``k1`` of
    opposite signs at ``s = 1/4`` and ``3/4``.
    """
    s = jnp.asarray(np.asarray(s, dtype=np.float64))
    ys = np.asarray(scene.jitted("sample")(jnp.asarray(u, dtype=jnp.float64), p, s))
    k1 = ys[..., 3]  # (K, n_s)
    return 0.5 * (k1[0::2] + k1[1::2])


def cell_pattern(scene: Scene, u, p, *, s_ratio: float = 0.25) -> str:
    """The ``I``/``O``/``S`` letter of every cell from :func:`cell_curvatures`.

    ``S`` when ``k1(1/4) k1(3/4) < 0`` and ``|k1(1/2)|`` is below ``s_ratio`` times
    ``|k1(1/4) - k1(3/4)|``; otherwise ``I`` (``k1(1/2) > 0``) or ``O``.
    """
    out = []
    for k25, k50, k75 in cell_curvatures(scene, u, p):
        if k25 * k75 < 0 and abs(k50) < s_ratio * abs(k25 - k75):
            out.append("S")
        else:
            out.append("I" if k50 > 0 else "O")
    return "".join(out)


def cell_turning(scene: Scene, u, p, samples: int = 17) -> np.ndarray:
    r"""The turning angle of every cell in the ring's plane, ``(n,)`` float64 (rad).

    The tangent ``d3`` of each strip, sampled at ``samples`` equally spaced points of its
    arc length, projected on the plane ``z = 0``: its polar angle, unwrapped along the
    strip (consecutive samples turn by less than ``pi``), gives the strip's turning
    ``angle(1) - angle(0)``; a cell's is the mean of its two strips'. On the all-``I``
    ring every cell turns by ``2 pi / n``; an ``O`` cell turns the other way.
    """
    s = jnp.asarray(np.linspace(0.0, 1.0, int(samples)))
    ys = scene.jitted("sample")(jnp.asarray(u, dtype=jnp.float64), p, s)  # (K, samples, 13)
    d3 = np.asarray(tangent(ys[..., 6:10]))
    angle = np.unwrap(np.arctan2(d3[..., 1], d3[..., 0]), axis=-1)
    turn = angle[:, -1] - angle[:, 0]
    return 0.5 * (turn[0::2] + turn[1::2])


def covering(scene: Scene, u, p) -> int:
    """How many times the ring's centreline winds round: the cells' total turning
    (:func:`cell_turning`) over ``2 pi``, rounded (1 for the all-``I`` ring, 3 for the three-loop)."""
    return int(round(float(np.sum(cell_turning(scene, u, p))) / (2.0 * math.pi)))
