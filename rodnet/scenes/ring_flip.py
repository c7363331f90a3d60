r"""Cell flips of a planar bigon ring: initial guesses with chosen cells bent the other way.

The paper's experimenters find the 6-bigon ring's states by pressing single cells from
bending inward (``I``) to bending outward (``O``). :func:`flip_cells` does the same to
the shooting unknowns of a planar ring state (nodes in ``z = 0``, the free ring of
:func:`rodnet.scenes.ring.ring`): it reflects each chosen cell's two strips across the
vertical plane through the cell's chord and leaves everything else as it was. The
result is *not* an equilibrium: the flipped cell meets its two nodes with its tangent
turned by its own turning angle (about ``2 pi / n`` on a ring near the circle). It is
a guess for Newton's method or :func:`continuation.deflated_search`, which then
closes the kinks; no load or moment homotopy is involved.

The reflection
--------------
With ``X_a`` and ``X_b`` the cell's first and second node and ``nu`` the unit normal
of the chord ``X_b - X_a`` in the plane ``z = 0``, ``Q = I - 2 nu nu^T`` maps the
centreline to ``X_a + Q (X - X_a)`` (both nodes fixed, the cell's bulge moved to the
other side of its chord). The reflected directors ``Q d_i`` are left-handed; the
flipped strip keeps ``d1' = Q d1`` (the width direction, along ``z`` at a node of a
planar ring, so each strip keeps its side of the plane), ``d3' = Q d3`` (the tangent)
and takes ``d2' = -Q d2``. With ``R = [d3 | -d2 | d1]`` (:mod:`rodnet.rotations`) this
is ``R' = Q R diag(1, -1, 1) = R_nu(pi) R R_2(pi)``, since ``Q = -R_nu(pi)`` and
``diag(1, -1, 1) = -R_2(pi)``: the quaternion ``q' = (0, nu) (x) q (x) (0, 0, 1, 0)``,
its sign that of the strip's first segment start nearest ``q`` (the same for all of a
strip's segments, so the strip stays continuous). The Darboux vector of the new frame
is ``-Q omega``: ``k1 -> -k1`` (the cell now bends outward), ``k2`` kept,
``tau -> -tau``; the force ``n -> Q n``: ``N2 -> -N2``, ``N1, N3`` kept. ``mu`` and the
node angles are kept. Flipping a cell twice gives the state back (``Q^2 = I``, and the
quaternion map applied twice is ``q`` up to its sign).

:func:`flip_guesses` gives one guess per ``I``/``O`` pattern up to the ring's
symmetries (rotation and reversal, :func:`rodnet.scenes.ring_symmetry.canonical_cells`)
and per position of the pattern relative to the clamped node, since Newton's basin
depends on where the kinks sit relative to the clamp.

:func:`half_flip_cell` reflects one half of a cell only, across the plane parallel to
its chord through the cell's midpoint: a guess for an ``S`` cell (the bigon's second
mode). :func:`half_flip_guesses` gives it for every cell and half.
"""

from __future__ import annotations

import itertools

import jax.numpy as jnp
import numpy as np

from rodnet.errors import SceneError
from rodnet.rotations import quat_mul
from rodnet.scenes.ring_symmetry import canonical_cells, check_free_ring

__all__ = ["flip_cells", "half_flip_cell", "flip_patterns", "flip_guesses", "half_flip_guesses", "PLANAR_NODES_TOL"]

PLANAR_NODES_TOL = 1e-8
"""Largest ``|z|`` of a node for which a ring state counts as planar (the reflection needs its chords in ``z = 0``)."""

# sign of each segment-start state under the flip (order of rodnet.strip.STATE_NAMES: N1..3, k1, k2, tau)
_FORCE_MOMENT_SIGNS = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
_E2_HALF_TURN = np.array([0.0, 0.0, 1.0, 0.0])  # R_2(pi)


def _node_positions(Y: np.ndarray, n: int) -> np.ndarray:
    """``(n + 1, 3)``: node ``j`` (``0..n-1``) is the start of cell ``j + 1``'s strips; node ``n`` is the clamp again."""
    return np.concatenate([Y[0:2 * n:2, 0, 10:13], np.zeros((1, 3))])


def _reflect_segments(Y: np.ndarray, strip: int, segments: slice, point: np.ndarray, nu: np.ndarray) -> None:
    """Reflect the segment-start states ``Y[strip, segments]`` in place across the vertical plane
    through ``point`` with unit normal ``nu`` (in ``z = 0``); see the module docstring."""
    reflect = np.eye(3) - 2.0 * np.outer(nu, nu)
    y = Y[strip, segments]
    y[:, 0:6] *= _FORCE_MOMENT_SIGNS
    q = jnp.asarray(y[:, 6:10])
    q_nu = jnp.broadcast_to(jnp.asarray(np.concatenate([[0.0], nu])), q.shape)
    flipped = np.asarray(quat_mul(quat_mul(q_nu, q), jnp.broadcast_to(jnp.asarray(_E2_HALF_TURN), q.shape)))
    sign = 1.0 if float(np.dot(flipped[0], y[0, 6:10])) >= 0.0 else -1.0
    y[:, 6:10] = sign * flipped
    y[:, 10:13] = point + (y[:, 10:13] - point) @ reflect.T
    Y[strip, segments] = y


def _planar_unpack(scene, u, what: str):
    n = check_free_ring(scene)
    sh = scene.shooting
    Y, mu, node_u = (np.array(a, dtype=np.float64) for a in sh.unpack(jnp.asarray(u, dtype=jnp.float64)))
    nodes = _node_positions(Y, n)
    z_max = float(np.max(np.abs(nodes[:, 2])))
    if z_max > PLANAR_NODES_TOL:
        raise SceneError(f"{what} needs a planar ring state (nodes in z = 0); this one has |z| up to {z_max:.3g}")
    return n, sh, Y, mu, node_u, nodes


def _check_cells(cells, n: int, what: str) -> list[int]:
    cells = sorted({int(c) for c in cells})
    bad = [c for c in cells if not 0 <= c < n]
    if bad:
        raise SceneError(f"{what}: cells {bad} do not exist; the {n}-cell ring has cells 0..{n - 1}")
    return cells


def _chord_normal(nodes: np.ndarray, c: int) -> np.ndarray:
    chord = nodes[c + 1] - nodes[c]
    return np.array([-chord[1], chord[0], 0.0]) / np.hypot(chord[0], chord[1])


def flip_cells(scene, u, cells) -> np.ndarray:
    """``u`` with the cells ``cells`` (0-based; cell ``c`` runs from node ``c`` to node ``c + 1``)
    reflected across the vertical planes of their chords (module docstring); ``(n_unknowns,)`` float64.

    Raises:
        SceneError: not a free ring, a cell index outside ``0..n-1``, or a state whose nodes
            are not in the plane ``z = 0`` (to :data:`PLANAR_NODES_TOL`).
    """
    n, sh, Y, mu, node_u, nodes = _planar_unpack(scene, u, "flip_cells")
    for c in _check_cells(cells, n, "flip_cells"):
        for k in (2 * c, 2 * c + 1):
            _reflect_segments(Y, k, slice(None), nodes[c], _chord_normal(nodes, c))
    return np.asarray(sh.pack(jnp.asarray(Y), jnp.asarray(mu), jnp.asarray(node_u)))


def half_flip_cell(scene, u, cell: int, half: int) -> np.ndarray:
    """``u`` with one half (``half`` 1: the first, 2: the second, in arc length) of cell ``cell``
    reflected across the vertical plane parallel to its chord through the cell's midpoint;
    ``(n_unknowns,)`` float64.

    A guess for the cell's ``S`` mode (the bigon's second mode, bent inward along one half
    and outward along the other). Through the midpoint ``X_m`` (the start of segment
    ``M / 2``; its ``z`` set to 0) the plane keeps the centreline continuous there, and the
    tangent at ``X_m``, parallel to the chord on a cell symmetric about its chord's
    bisector, is its own image; the kink and a gap of twice the cell's sagitta sit at
    the node at the reflected half's far end (node ``cell`` for ``half`` 1, whose stored
    position, the start of the cell's strips, moves; node ``cell + 1`` for ``half`` 2).
    The reflection of the states is that of :func:`flip_cells`; with ``half`` 2 applying
    it twice gives ``u`` back.

    Raises:
        SceneError: as :func:`flip_cells`, ``half`` not 1 or 2, or an odd number of
            segments per strip (the midpoint is then not a segment start).
    """
    n, sh, Y, mu, node_u, nodes = _planar_unpack(scene, u, "half_flip_cell")
    (c,) = _check_cells([cell], n, "half_flip_cell")
    if half not in (1, 2):
        raise SceneError(f"half_flip_cell: half must be 1 (the first half of the cell) or 2 (the second), got {half!r}")
    if sh.M % 2:
        raise SceneError(f"half_flip_cell needs an even number of segments per strip (the midpoint a segment start), "
                         f"not {sh.M}")
    m = sh.M // 2
    middle = Y[2 * c, m, 10:13].copy()
    middle[2] = 0.0
    for k in (2 * c, 2 * c + 1):
        _reflect_segments(Y, k, slice(0, m) if half == 1 else slice(m, None), middle, _chord_normal(nodes, c))
    return np.asarray(sh.pack(jnp.asarray(Y), jnp.asarray(mu), jnp.asarray(node_u)))


def flip_patterns(n: int) -> list[str]:
    """The ``I``/``O`` patterns of ``n`` cells other than all-``I``, one per class under rotation
    and reversal (:func:`canonical_cells`), ordered by their number of ``O`` cells, then alphabetically."""
    if n < 1:
        raise SceneError(f"flip_patterns: n must be a positive number of cells, got {n}")
    pats = {canonical_cells("".join(p)) for p in itertools.product("IO", repeat=n)} - {"I" * n}
    return sorted(pats, key=lambda s: (s.count("O"), s))


def flip_guesses(scene, u) -> list[tuple[str, np.ndarray]]:
    """``[(label, guess)]``: for every pattern of :func:`flip_patterns` and each of its ``n``
    rotations ``r`` (the pattern read from cell ``r + 1``), ``u`` with that pattern's ``O`` cells flipped.

    ``u`` is a planar all-``I`` state (e.g. ``build_state(n, "I" * n, gamma)``); the label is
    ``"flip <pattern> @<r>"`` (72 guesses for ``n = 6``: 12 patterns, 6 rotations each).
    """
    n = check_free_ring(scene)
    out = []
    for pattern in flip_patterns(n):
        for r in range(n):
            rotated = pattern[r:] + pattern[:r]
            out.append((f"flip {pattern} @{r}", flip_cells(scene, u, [i for i, ch in enumerate(rotated) if ch == "O"])))
    return out


def half_flip_guesses(scene, u) -> list[tuple[str, np.ndarray]]:
    """``[(label, guess)]``: :func:`half_flip_cell` of the planar state ``u`` for every cell and
    both halves (``2 n`` guesses), labelled ``"half flip <c>/<half>"`` (``c`` the 0-based cell)."""
    n = check_free_ring(scene)
    return [(f"half flip {c}/{half}", half_flip_cell(scene, u, c, half)) for c in range(n) for half in (1, 2)]
