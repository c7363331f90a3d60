r"""Symmetries of the free bigon ring as maps on the shooting unknowns.

The ring of :func:`rodnet.scenes.ring.ring` (no loads, twist, frame or spring nodes,
default charts) has, for a solution ``u`` of ``F(u, p) = 0``, two maps that give
another solution. Both act on the unknowns of :class:`rodnet.shooting.Shooting`
(``Y (K, M, 13)`` segment-start states ``N1..3, k1, k2, tau, q1..q4, x, y, z``,
then ``mu (K,)``, then the Euler angles ``(psi, theta, phi)`` of nodes ``1..n-1``).

Mirror through the ring's plane ``z = 0`` (:func:`mirror`)
---------------------------------------------------------
The two strips of a cell leave its first node at ``+-gamma/2`` about the node's
``d2``, turned towards ``+-z``: the mirror maps strip ``2i-1`` onto strip ``2i``
(``Pi``, the swap within every cell, also of ``mu``). With ``P = diag(1, 1, -1)`` the
reflected centreline is ``P X``. The directors
``P d_i`` are left-handed; the reflected rod keeps ``d2' = P d2`` (the shared normal,
in-plane for a planar ring) and ``d3' = P d3`` (the tangent) and takes
``d1' = -P d1``, so the clamp's identity frame (``d1 = z``) is mapped to itself.
Then ``R' = P R P`` (``R = [d3 | -d2 | d1]``), a rotation about ``-P a`` by the
same angle when ``R`` turns about ``a``: ``q -> (q1, -q2, -q3, q4)``, and with
``R = R_z(psi) R_x(theta) R_y(phi)`` the Euler angles go to ``(psi, -theta, -phi)``.
The Darboux vector goes to ``-P omega``, so its frame components
``omega . d_i`` go to ``-s_i omega . d_i`` with ``(s1, s2, s3) = (-1, 1, 1)``:
``k1 -> k1``, ``k2 -> -k2``, ``tau -> -tau``; the force ``n -> P n`` gives
``N_i -> s_i N_i``: ``N1 -> -N1``, ``N2, N3`` kept; ``mu`` is kept. So the
mirror is ``u -> S (Pi u)`` with the diagonal signs ``S`` of :func:`mirror_signs`, an
involution; a ring whose nodes lie in ``z = 0`` with each cell symmetric about that
plane is its own image.

Rotation by one cell (:func:`rotate_cells`)
-------------------------------------------
The clamp at node ``n`` hides the ring's ``C_n`` relabelling: cell ``i + 1`` becomes
cell ``i`` (cell 1 becomes cell ``n``) and the ring is moved rigidly so that old
node 1 sits at the origin with the identity frame. With ``q_A`` the quaternion of
old node 1 (``A = R(q_A)``) and ``X_A`` its position, every segment state keeps
``N, k1, k2, tau`` (frame components) and ``mu``, and
``q -> conj(q_A) (x) q``, ``X -> A^T (X - X_A)``; strips ``2i+1, 2i+2`` become
``2i-1, 2i``; old cell 1's strips become cell ``n``'s, which meet the clamp with
``-q`` (the frames turn by an odd multiple of ``2 pi`` around the ring,
:func:`rodnet.scenes.ring.ring_network`), so their quaternions also change sign, and
the old clamp becomes node ``n - 1`` with frame ``-conj(q_A)``. New node ``j`` (``1..n-2``) is old node ``j+1`` and new node ``n-1``
the old clamp, each with frame ``conj(q_A) (x) q_old``; node conditions compare
quaternions, so the angles are those of this quaternion with its sign
(:func:`rodnet.rotations.quat_to_euler312_same_sign`), ``psi`` then moved by a
multiple of ``4 pi`` (which does not change the quaternion) to lie within
``2 pi`` of ``psi_old - psi_A`` (exact for a planar ring, where angles add; the old
clamp's ``psi_old`` is taken as ``psi_(n-1) + psi_A``).
Every ingredient is a rigid motion or a relabelling under which the ODE and the
node conditions are equivariant, so a solution of the exact ODE is mapped to a
solution, with one exception for the discretised ``F``: the new node ``n - 1`` is
the old clamp, whose force and moment balance no row of ``F`` enforces (the clamp
takes the reaction). For a free ring the reaction is zero for the exact flow, but the
Runge--Kutta flow of the body-frame force does not conserve the Cartesian force
exactly, so those six rows of ``F`` at the image hold only to the integration error.

The reversal of the cell order (a mirror through a plane containing the ring's
axis) reverses the arc length of every strip; the unknowns hold segment *starts*
only, so it is not a map on them without integrating. It is accounted for in
the naming: :func:`canonical_cells` is the least of a pattern's rotations and
reversed rotations (the dihedral group ``D_n``).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from continuation.deflation import Symmetry
from rodnet.errors import SceneError
from rodnet.rotations import euler312_to_quat, quat_conj, quat_mul, quat_to_euler312_same_sign, rotation_matrix

__all__ = ["mirror_signs", "mirror_permutation", "mirror", "rotate_cells", "ring_symmetries", "canonical_cells", "check_free_ring"]

# per-state signs of the mirror z -> -z (order of rodnet.strip.STATE_NAMES)
_STATE_SIGNS = np.array([-1, 1, 1,  # N1, N2, N3
                         1, -1, -1,  # k1, k2, tau
                         1, -1, -1, 1,  # q1..q4
                         1, 1, -1],  # x, y, z
                        dtype=np.float64)
_ANGLE_SIGNS = np.array([1.0, -1.0, -1.0])  # psi, theta, phi

#: scene options (description keys) that break the free ring's symmetries
BROKEN_BY = ("load_cells", "node_loads", "twist_nodes", "frame_nodes", "spring_nodes", "charts", "gravity")


def check_free_ring(scene) -> int:
    """The number of cells ``n`` of a free ring scene, or ``ValueError`` for any other scene."""
    d = scene.problem.description
    if d.get("scene") != "ring":
        raise SceneError(f"ring symmetries need a ring scene, got {d.get('scene')!r}")
    extra = [k for k in BROKEN_BY if k in d]
    if extra:
        raise SceneError(f"ring symmetries are those of the free ring; this one has {', '.join(extra)}")
    return int(d["n"])


def mirror_signs(scene) -> np.ndarray:
    """``(n_unknowns,)`` float64 of ``+-1``: the signs ``S`` of :func:`mirror` (``u -> S (Pi u)``)."""
    check_free_ring(scene)
    return _mirror_signs(scene.shooting)


def mirror_permutation(scene) -> np.ndarray:
    """``(n_unknowns,)`` int: the strip swap ``Pi`` of :func:`mirror` (``(Pi u)_i = u[perm[i]]``)."""
    check_free_ring(scene)
    return _mirror_permutation(scene.shooting)


def _mirror_signs(sh) -> np.ndarray:
    return np.concatenate([np.tile(_STATE_SIGNS, sh.K * sh.M), np.ones(sh.K),
                           np.tile(_ANGLE_SIGNS, sh.network.n_node_unknowns // 3)])


def _mirror_permutation(sh) -> np.ndarray:
    strips = np.arange(sh.K).reshape(-1, 2)[:, ::-1].reshape(-1)  # 2i-1 <-> 2i
    colY = np.arange(sh.n_states).reshape(sh.K, sh.M, -1)[strips].reshape(-1)
    colmu = sh.n_states + strips
    nodes = sh.n_states + sh.K + np.arange(sh.network.n_node_unknowns)
    return np.concatenate([colY, colmu, nodes])


def mirror_arrays(shooting) -> tuple[np.ndarray, np.ndarray]:
    """``(signs, perm)`` of the mirror for a free ring's :class:`rodnet.shooting.Shooting`:
    ``u -> signs * u[perm]`` (:func:`mirror`, without the scene)."""
    return _mirror_signs(shooting), _mirror_permutation(shooting)


def mirror_mode(shooting, kernel) -> dict:
    """The parity of a branch point's mode under the mirror (a ``describe_kernel`` of a free ring).

    ``kernel``: ``(n + 1, m)`` kernel vectors ``(du, dlam)`` of the point. Each ``du`` is
    symmetric (``M du = du``: the nodes stay in the plane, "in-plane") or antisymmetric
    (``M du = -du``: "out-of-plane") to ``1e-3`` relative, or neither ("mixed"); with ``m``
    vectors the mode is the common class, else "mixed". ``parity_residual``: the largest
    ``min(|M du - du|, |M du + du|) / |du|``.
    """
    signs, perm = mirror_arrays(shooting)
    classes, residual = [], 0.0
    for du in np.asarray(kernel, dtype=np.float64)[:-1].T:
        scale = float(np.linalg.norm(du)) or 1.0
        image = signs * du[perm]
        sym, anti = np.linalg.norm(image - du) / scale, np.linalg.norm(image + du) / scale
        residual = max(residual, float(min(sym, anti)))
        classes.append("in-plane" if sym < 1e-3 else ("out-of-plane" if anti < 1e-3 else "mixed"))
    plane = classes[0] if len(set(classes)) == 1 else "mixed"
    parity = {"in-plane": "symmetric", "out-of-plane": "antisymmetric"}.get(plane, "none")
    return {"mode": f"{plane} ({parity} under the mirror z -> -z that swaps each cell's strips)",
            "plane": plane, "mirror_parity": parity, "parity_residual": residual}


def mirror(scene):
    """The mirror through the ring's plane, ``u -> S (Pi u)`` (``(n,) -> (n,)``, NumPy): the two
    strips of every cell swapped (``Pi``), then the signs ``S`` of :func:`mirror_signs`."""
    signs = mirror_signs(scene)
    perm = mirror_permutation(scene)

    def reflect(u):
        return signs * np.asarray(u, dtype=np.float64)[perm]

    return reflect


def rotate_cells(scene, u) -> np.ndarray:
    """The solution ``u`` relabelled by one cell (cell ``i + 1`` -> ``i``) and moved so that
    old node 1 is the clamp (see the module docstring); ``(n,)`` float64."""
    n = check_free_ring(scene)
    sh = scene.shooting
    net = sh.network
    Y, mu, node_u = (np.asarray(a, dtype=np.float64) for a in sh.unpack(jnp.asarray(u, dtype=jnp.float64)))
    offsets = [net.node_unknown_offset[net.node_index(str(j))] for j in range(1, n)]
    angles = [node_u[o:o + 3] for o in offsets]
    q_nodes = [np.asarray(euler312_to_quat(*a)) for a in angles]  # nodes 1..n-1
    q_a = q_nodes[0]
    a_t = np.asarray(rotation_matrix(jnp.asarray(q_a))).T
    x_a = Y[2, 0, 10:13]  # node 1 is the start of cell 2's strips
    conj_a = np.asarray(quat_conj(jnp.asarray(q_a)))
    Yr = np.roll(Y, -2, axis=0)  # strip k+2 -> k
    Yn = Yr.copy()
    Yn[..., 6:10] = np.asarray(quat_mul(jnp.broadcast_to(jnp.asarray(conj_a), Yr[..., 6:10].shape),
                                        jnp.asarray(Yr[..., 6:10])))
    # old cell 1 becomes cell n, whose strips arrive at the clamp with -q (qsign -1)
    Yn[-2:, :, 6:10] *= -1.0
    Yn[..., 10:13] = (Yr[..., 10:13] - x_a) @ a_t.T
    mun = np.roll(mu, -2)
    psi_a = angles[0][0]
    new_nodes = []
    # the old clamp (frame +1, met by cell n with -q) becomes free node n-1 of frame -conj(q_A);
    # its angle psi_n is taken as psi_(n-1) + psi_1 (equal turns per cell)
    olds = [(q_nodes[j], angles[j][0]) for j in range(1, n - 1)]
    olds.append((np.array([-1.0, 0.0, 0.0, 0.0]), angles[-1][0] + psi_a))
    for q_old, psi_old in olds:
        psi, theta, phi = (float(v) for v in quat_to_euler312_same_sign(quat_mul(jnp.asarray(conj_a),
                                                                                   jnp.asarray(q_old))))
        target = psi_old - psi_a
        psi += 4.0 * math.pi * round((target - psi) / (4.0 * math.pi))
        new_nodes.append([psi, theta, phi])
    node_n = node_u.copy()
    for o, a in zip(offsets, new_nodes):
        node_n[o:o + 3] = a
    return np.asarray(sh.pack(jnp.asarray(Yn), jnp.asarray(mun), jnp.asarray(node_n)))


def ring_symmetries(scene, *, rotation: bool = True) -> tuple:
    """Generators for :mod:`continuation.deflation`: the mirror (order 2) and (``rotation``) the
    cell rotation (order ``n``), as :class:`continuation.deflation.Symmetry`.

    They commute and generate ``Z_2 x C_n``, so an orbit is the ``2 n`` images
    ``mirror^a rotation^b u`` (fewer where images coincide), however far the ``n``-th
    rotation of a discretised state lands from it (the clamp's balance rows hold only to the
    integration error, module docstring).
    """
    n = check_free_ring(scene)
    gens = [Symmetry(mirror(scene), 2)]
    if rotation:
        gens.append(Symmetry(lambda u: rotate_cells(scene, u), n))
    return tuple(gens)


def canonical_cells(cells: str) -> str:
    """The least (alphabetical) of the rotations of ``cells`` and of its reversal."""
    if not cells:
        return cells
    images = [cells[i:] + cells[:i] for i in range(len(cells))]
    rev = cells[::-1]
    images += [rev[i:] + rev[:i] for i in range(len(rev))]
    return min(images)
