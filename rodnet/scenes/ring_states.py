r"""Named states of a bigon ring, built automatically (paper section 7).

* ``"three-loop"``: the exact spherical state (:func:`rodnet.scenes.ring.ring`).
* all ``I`` (``"IIIIII"``): continuous from the doubly covered circle; Newton
  from the circle guess at ``gamma = 2 deg`` (``F_u`` is singular at
  ``gamma = 0``), then continued in ``gamma``.
* patterns of ``I`` and ``O`` (``"IIIIIO"``, ``"IOIOIO"``, ...): the paper's
  route, made automatic. On the near-circle at ``gamma_a = 2 deg`` a moment pair
  ``+-load e_z`` is applied across every ``O`` cell (it bends that stretch of
  the ring outward, :func:`rodnet.scenes.ring.ring_network`), ``load`` is raised
  to ``L``; ``gamma`` is raised to ``gamma_b`` under the load, so each loaded
  cell buckles outward as it opens; the load is released at ``gamma_b``. Every
  stage is a continuation, so folds on the way are followed. The result is
  accepted only if :func:`rodnet.scenes.ring.cell_pattern` reads the asked
  pattern; otherwise the next ``(L, gamma_b)`` of a short list is tried.
  Finally the state is continued in ``gamma`` to the asked angle. Where no try reads the
  pattern (three consecutive ``O`` cells: their moment pairs cancel at the shared nodes),
  :func:`grown_cell` turns one cell of a neighbouring pattern outward at 120 deg instead.

* ``"IIIIIO_1"``, ``"IIIIIO_2"`` (6 cells): the mirror pair in which the ``O``
  cell has popped out of plane, on ``98.20 <= gamma <= 124.13 deg`` at
  ``w/t = 8``. ``IIIIIO`` is traced up to its subcritical branch point ``B1``
  (98.79 deg); :func:`continuation.switch` gives the bifurcated line, whose two
  halves (``_1``: the start direction, ``_2``: its reverse) first run *down* in
  ``gamma`` to the fold at 98.20 deg (the unstable part) and then up to the
  supercritical branch point at 124.13 deg (the stable part). The state is the
  one on the part after the fold.

* one ``S`` cell (``"ISIIIO"``): the paper's route, "deforming one of the ``O``
  cells of ``IOIIIO`` into ``S``", made automatic. The pattern with the ``S``
  cell read as ``O`` is built at :data:`S_GAMMA` (60 deg); a self-equilibrated
  load (:func:`s_cell_loads`: equal moments ``sigma load e_z`` at both nodes of
  another ``O`` cell and ``-2 sigma load e_z`` at the node of the ``S``-to-be cell
  that faces it) is continued in ``load`` from 0 through all its folds over
  ``|load| <= 15``. Wherever the loaded branch crosses ``load = 0`` the free ring
  is in equilibrium; Newton corrects that state without the load, and it is the
  result if :func:`rodnet.scenes.ring.cell_pattern` reads the asked pattern and
  the state is stable (index 0, :func:`rodnet.stability`): the ``S`` cell has two
  orientations and the paper's ``ISIIIO`` is the stable one (at w/t = 8 it gains
  stability at its fold, 53.11 deg). The loaded ``O`` cell stays ``O``: the load
  drives the *other* ``O`` cell through its S mode. Then the state is continued
  in ``gamma``.

* ``"T2"`` ("twisting two consecutive cells out of plane", :func:`twisted_two`): a cell
  turned over by half a turn about its chain direction is an ``O`` cell, so above its
  supercritical pitchfork 5 (77.8871 deg at w/t = 8, paper 77.9) T2 is the planar, doubly
  mirror-symmetric pattern ``IIIIOO``, and below it one of the mirror pair born there,
  which runs down in ``gamma`` out of plane to its fold 6 (paper 10.8 deg). ``IIIIOO`` is
  traced up through :data:`T2_WINDOW_DEG`, the branch point located, and the pair switched
  onto and traced down to the asked angle.

* ``"T3"`` ("twisting three consecutive cells", :func:`twisted_three`): the same reading.
  Above pitchfork 7 (83.1443 deg, paper 83.1) T3 is planar ``IIIOOO``, doubly mirror
  symmetric and stable (built by :func:`grown_cell`: an ``O`` cell grown onto ``IIIIOO`` at
  120 deg). Below it T3 is one of the pair born there, stable down to pitchfork 6
  (46.5821 deg, paper 46.6), where the pair merges into the ``C_2``-symmetric branch; below
  that, T3 is that branch, stable down to ``gamma = 0``. The paper's fold 7 at 0.0017 deg,
  where it says T3 gains stability, is not there: traced at (M, steps) = (2, 8) and (4, 16)
  the branch crosses ``gamma = 0`` with ``d gamma / ds`` of one sign and index 0, to
  ``gamma = -1 deg`` (``benchmarks/ring.py --part F``). At ``gamma = 0`` it is the paper's
  "doubly covered twisted ring" (nodes out of plane, ``z_max`` 1.22), neutrally stable: the
  lowest eigenvalue of the second variation falls like ``gamma^2`` to 0 there (0.0025 at
  0.98 deg, 3e-6 at 0 with 128 elements and still falling under refinement).

The record of what was tried for T2 and T3 before the reading above follows.
:func:`twisted` is the last homotopy tried, kept because its parts are general
(the node kinds :class:`rodnet.network.RotationControl`, ``PrescribedFrame`` and
``FrameSpring``): at 60 deg the frames of nodes ``1..k-1`` are prescribed and turned
about their chain directions ``d3`` by half a turn (node ``k`` held or not), then
released through rotational springs whose stiffness is continued to 0. At
w/t = 8 (M = 2, 8 steps) no variant reaches the free ring. At 60 deg the twist
reaches half a turn for T2 (node 2 held or not) and T3 (node 3 not held), but
the release folds back before the springs vanish: T2 at stiffness 8.7 (held) and
5.9 (not held), T3 at 3.0; with node 3 held T3's twist folds at 141 deg; a full
turn of node 1 folds at 288 deg; at 110 deg (where T2 has two mirror symmetries)
the twist of node 1 folds at 102 deg.
Tried before that: dead twisting moments about a chord (fold before a cell turns
over); one rotation constraint per node (``RotationControl``): the twist about the
fixed chain direction folds at 70 deg of twist at 60 deg (72 deg with node 2
free), at 117 deg at 20 deg, and at 5 deg reaches half a turn only by turning node 1
*in the plane* (a half turn about ``z`` is also a twist of ``pi`` about an in-plane
axis in the swing--twist split, where that measure is singular); the free ring
then falls onto a planar state. The roll about ``d3`` relative to ``z`` instead:
at 5 deg node 1's ``d3`` rises to vertical (the roll's singular set) at 124 deg.

Second attempt, the paper's order (twist at small ``gamma``, open with the frames
held, release), w/t = 8, M = 2, 8 steps; frames prescribed (``PrescribedFrame``)
from the all-``I`` state at 2 deg, every stage a continuation:

* T2, node 1 turned by half a turn about ``d3``, node 2 held: the twist reaches
  180 deg at 2 deg and the held ring opens to 60 deg (holding moments fall from
  ~10 to ~2 on node 1, rise to ~8 on node 2); Newton on the free ring from it
  does not converge; the spring release folds at stiffness 11.6.
* the same with node 2 free: twist and opening reach 60 deg (holding moment
  ~2); the spring release folds at stiffness 4.09, the dead-moment release
  (``node_loads`` = the holding moment times ``load``, ``load`` 1 -> 0) at load
  0.816. Past each fold the path runs back up to the bound. Opened to 110 deg
  instead (holding moment ~4), the spring release folds at stiffness 6.05.
* a full turn over two cells (node 1 by ``pi``, node 2 by ``2 pi``: both cells
  twisted the same way): reaches, opens to 60 deg (holding moments ~7); the
  spring release folds at stiffness 8.49.
* T3 as a full turn over three cells (nodes 1, 2, 3 by ``2 pi / 3``, ``4 pi / 3``,
  ``2 pi``): reaches, opens to 60 deg (holding moments ~15); folds at stiffness 64.6.
* a quarter turn (T2: node 1, node 2 free; T3: nodes 1 and 2, node 3 held):
  the twist and the opening to 60 deg reach (holding moments 8 (T2) and 15 (T3));
  the spring release cannot start (``trace``: the residual is NaN at the initial
  guess). The converted free node sits at ``theta = 90 deg``, the lock of its 3-1-2
  Euler angles (a turn about ``d3`` is a turn in ``theta``), so this release needs
  charted angles: since done (``FreeRigid(chart=...)``, ring option ``charts``;
  spring nodes are charted at their targets), see the third attempt below. T3 with nodes 1, 2 turned
  by 80 deg (node 3 held, holding moments ~15 at 60 deg) gives the same NaN at the
  spring start, cause not found. With node 1 turned by 80 deg instead (T2, node 2
  free; holding moment ~8 at 60 deg) the spring release does cross stiffness 0,
  three times, each onto a planar state (nodes' ``z_max`` < 1e-14, every
  ``d1 . z = 1``): ``IIIIII`` (index 0), a pattern read ``IIIIII`` of higher
  energy (index 1) and ``OIIIII`` (index 0): the free ring untwists.

Third attempt (w/t = 8, M = 2, 8 steps; scripts not kept, results here):

* quarter turns with charted nodes at 60 deg (nodes ``1..k-1`` turned by 90 deg about
  ``d3``, node ``k`` held, then the spring release with the nodes charted at their
  targets): T3 (``k = 3``, holding moments ~11) folds at stiffness 8.43; T2 (``k = 2``,
  holding moments ~10) crosses stiffness 0 eight times: once onto ``IIIIII`` (index 0,
  epsilon 32.55) and otherwise onto two out-of-plane states with a node turned over
  (``d1 . z = -0.97``), epsilon 47.780 (index 1) and 47.910 (index 2), each met in its
  mirror images. Traced in ``gamma``, the index-1 state runs down into the bifurcated
  branches of the three-loop pitchfork (folds 47.948 and 48.470 deg, epsilon 42.72 there)
  and up to 180 deg with index 1, then 2 past a branch point at 85.18 deg: not T2.
* the "doubly covered twisted ring" of the paper (T3 at ``gamma = 0``) read as a closed
  band with twist: the exact isotropic twisted circles at ``w/t = 1``, ``gamma = 2 deg``,
  corrected by Levenberg--Marquardt (the isotropic ring is a near-family, smallest
  singular value ~1e-5, so plain Newton diverges), then continued in ``w/t``. With two
  full turns of twist (the same quaternion class as the planar ring; one full turn is
  not representable: the clamp compares quaternions, and the frame's turn round the
  ring must stay an odd multiple of ``2 pi``) the circle is stable at ``w/t = 1``
  (epsilon 36.7) and folds at ``w/t = 1.437``. The circle covered twice with one full
  turn of twist is unstable (index 3 at ``w/t = 1``); at ``w/t = 8`` it and the branches
  from its five branch points in ``w/t`` (1.0002 .. 2.246) have index 3, epsilon 39-42,
  and traced in ``gamma`` index 3-4 up to 180 deg. Neither is T3.

**The lead that built T2** (the reading above; what it found before it was built in):
turning a cell over by half a turn about its chain direction makes an ``I`` cell an
``O`` cell, so "twisting two consecutive cells" may end on the planar pattern
``IIIIOO`` -- and the paper's T2 above its pitchfork 5 (77.9 deg) has two mirror
symmetries, as planar ``IIIIOO`` has. Built by :func:`build_state` at 60 deg and traced
up with the index every 10 points, ``IIIIOO`` has index 1 below and index 0 above a
branch point at **77.8871 deg**, stable up to 180 deg (w/t = 8, M = 2, 8 steps); below
60 deg its index is 1-3 (branch points 59.56, 37.70, 34.82 deg, whose branches have no
stable point in 30-82 deg). The branch switched at 77.8871 deg (``continuation.switch``)
runs *down* in ``gamma`` out of plane (nodes' ``z_max`` 0.14 at 77.35, 0.76 at 63.65 deg)
with index 0 at every evaluated point checked (77.89 .. 63.65 deg; it reached 40.82 deg
in 120 points): a supercritical pitchfork whose stable mirror pair merges into the
planar state above it -- the paper's T2 (pitchfork 5 at 77.9 deg). ``IIIOOO`` (the
same reading of T3) is not reached by the load homotopy from the circle (its tries end
on ``IIIIII`` and ``IIIOIO``: the moment pairs of three consecutive ``O`` cells cancel at
their shared nodes, so the middle cell is not pushed).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

import continuation as C
from continuation.newton import newton
from continuation.problem import as_param_dict
from rodnet.material import scene_material
from rodnet.network import PrescribedFrame, RotationControl
from rodnet.rotations import rotation_matrix
from rodnet.scenes.ring import STIFFNESS_PARAM, TWIST_PARAM, cell_pattern, check_cells, ring

__all__ = ["build_state", "RingStateError", "BUILD_TRIES", "STATE_NAMES", "bifurcated_pair", "twisted_two", "twisted_three",
           "zero_load_states"]

BUILD_TRIES = ((4.0, 60.0), (4.0, 120.0), (6.0, 150.0), (8.0, 120.0), (10.0, 150.0), (2.5, 90.0))
"""``(load L, gamma_b deg)`` tried in turn for an I/O pattern."""

GAMMA_A = math.radians(2.0)

STATE_NAMES = ("IIIIII", "three-loop", "IIIIIO", "IIIIIO_1", "IIIIIO_2", "IOIIIO", "ISIIIO", "IIOIIO", "IOIOIO",
               "IOIOOI", "IOOIOO", "T2", "T3")
"""The states of the 6-bigon ring in the paper's Figure SixBigonRingstableAll (``IIIIIO_1,2`` as two names)."""

S_GAMMA = math.radians(60.0)
"""``gamma`` at which an ``S`` cell is made (ISIIIO is stable there at w/t = 8)."""

S_LOAD_BOUND = 15.0
"""The load of the ``S`` homotopy stays in ``[-S_LOAD_BOUND, S_LOAD_BOUND]``."""

PAIR_WINDOW_DEG = (95.0, 101.0)
"""Where ``IIIIIO`` is traced to find the branch point ``B1`` of the pair ``IIIIIO_1,2`` (w/t = 8: 98.79 deg)."""


class RingStateError(C.ContinuationError):
    """A named ring state could not be reached."""


def _opts():
    from rodnet.study import DEFAULT_OPTIONS

    return {**DEFAULT_OPTIONS, "max_points": 400}


def _end(branch, param, value, what):
    last = branch.point(len(branch) - 1)
    if abs(last.params[param] - value) > 1e-9 * max(1.0, abs(value)):
        raise RingStateError(f"{what}: stopped at {param} = {last.params[param]:.6g} ({branch.status})")
    return np.asarray(last.u)


def _continue(scene, u, params, param, target, what):
    """Continue ``u`` (at ``params``) in ``param`` to exactly ``target``; the end state."""
    cur = float(params[param])
    if cur == target:
        return np.asarray(u)
    b = C.trace(scene.problem, np.asarray(u), param, params=params, bounds=(min(cur, target), max(cur, target)),
                direction=1 if target > cur else -1, name=what, detect_bps=False, **_opts())
    return _end(b, param, target, what)


def zero_load_states(problem, branch, param: str, values):
    """``(row, u)`` for every crossing of ``param = 0`` along the loaded ``branch``: ``u`` the
    free equilibrium Newton finds from the row past the crossing (``problem`` at ``values``,
    ``None`` where Newton does not converge). Where a loaded branch crosses zero load the
    free ring is in equilibrium."""
    lam = branch.params[param]
    for i in range(1, len(branch)):
        if lam[i - 1] * lam[i] > 0 or lam[i - 1] == 0.0:
            continue
        r = newton(problem, branch.point(i).u, values, tol=1e-12, max_iter=30)
        yield i, (np.asarray(r.u) if bool(r.converged) else None)


#: the w/t at which the all-I state of a flatter ring is built before it is continued in w/t
EASY_W_OVER_T = 8.0


def all_inward(scene, gamma: float, rig: dict) -> np.ndarray:
    """The all-``I`` state at ``gamma`` (rad), from the circle guess at 2 deg."""
    g_a = min(float(gamma), GAMMA_A)
    r = newton(scene.problem, scene.start(g_a, "circle"), scene.problem.param_values({**rig, "gamma": g_a}),
               tol=1e-12, max_iter=40)
    if bool(r.converged):
        return _continue(scene, r.u, {**rig, "gamma": g_a}, "gamma", float(gamma), "all-I state")
    w = rig.get("w_over_t")
    if w is not None and w > EASY_W_OVER_T:
        # a very flat strip (w/t = 20): Newton from the circle fails; solve at a moderate w/t
        # and continue in w/t at this gamma
        easy = {**rig, "w_over_t": EASY_W_OVER_T}
        r = newton(scene.problem, scene.start(g_a, "circle"), scene.problem.param_values({**easy, "gamma": g_a}),
                   tol=1e-12, max_iter=40)
        if bool(r.converged):
            u = _continue(scene, r.u, {**easy, "gamma": g_a}, "w_over_t", float(w), "all-I state in w/t")
            return _continue(scene, u, {**rig, "gamma": g_a}, "gamma", float(gamma), "all-I state")
    raise RingStateError(f"Newton did not converge from the circle guess at gamma = {math.degrees(g_a):.3g} deg")


def s_cell_loads(cells: str, s_cell: int, o_cell: int) -> tuple:
    r"""The ``node_loads`` (:func:`rodnet.scenes.ring.ring`) that turn cell ``s_cell`` into ``S``.

    Cells are numbered ``1..n``; cell ``i`` joins node ``i-1`` (node ``0`` is the clamp
    ``n``) to node ``i``. With ``sigma = -1`` when ``o_cell`` follows ``s_cell`` on the
    shorter way round the ring (``+1`` when it precedes), both nodes of ``o_cell``
    carry ``sigma load e_z`` and the node of ``s_cell`` on the side of ``o_cell``
    carries ``-2 sigma load e_z``: the loads sum to zero (the clamp takes no
    moment in the end), and a mirror image of the ring maps the two cases onto each
    other. A load at the clamp is dropped (the clamp takes it).
    """
    n = len(cells)
    forward = (o_cell - s_cell) % n
    follows = forward <= n - forward
    sigma = -1.0 if follows else 1.0
    facing = s_cell if follows else s_cell - 1
    moments = {}
    for node, m in ((o_cell - 1, sigma), (o_cell, sigma), (facing, -2.0 * sigma)):
        node = node % n or n
        moments[node] = moments.get(node, 0.0) + m
    return tuple((j, (0.0, 0.0, m), (0.0, 0.0, 0.0)) for j, m in sorted(moments.items()) if j != n and m != 0.0)


def one_s_cell(n: int, cells: str, rig: dict, *, segments: int = 2, steps: int = 8) -> np.ndarray:
    """The pattern ``cells`` (one ``S`` cell) at :data:`S_GAMMA`, stable, or :class:`RingStateError`."""
    from rodnet.stability import stability

    s_cell = cells.index("S") + 1
    base = cells.replace("S", "O")
    scene = ring(n, segments=segments, steps=steps, **rig)
    params = {**rig, "gamma": S_GAMMA}
    values = scene.problem.param_values(params)
    u_base = build_state(n, base, S_GAMMA, segments=segments, steps=steps, **rig)
    o_cells = sorted((i + 1 for i, c in enumerate(base) if c == "O" and i + 1 != s_cell),
                     key=lambda j: min((j - s_cell) % n, (s_cell - j) % n))
    if not o_cells:
        raise RingStateError(f"pattern {cells!r}: an S cell is made by loading another O cell, and there is none")
    reached = []
    for o_cell in o_cells:
        loaded = ring(n, segments=segments, steps=steps, node_loads=s_cell_loads(cells, s_cell, o_cell), **rig)
        b = C.trace(loaded.problem, u_base, "load", params={**params, "load": 0.0},
                    bounds=(-S_LOAD_BOUND, S_LOAD_BOUND), direction=1, detect_bps=False,
                    name=f"S load on cell {o_cell}", **{**_opts(), "max_points": 700})
        for _, u in zero_load_states(scene.problem, b, "load", values):
            if u is None:
                continue
            got = cell_pattern(scene, u, as_param_dict(values))
            if got != cells:
                reached.append(got)
                continue
            index = stability(scene, (u, params)).index
            if index == 0:
                return u
            reached.append(f"{got} (unstable, index {index})")
    raise RingStateError(f"could not build the ring state {cells}: the S load at {math.degrees(S_GAMMA):g} deg "
                         f"reached only {', '.join(reached) or 'nothing'} at zero load")


def _switched_half(scene, base: str, window_deg: tuple, rig: dict, half: int, *, segments: int, steps: int):
    """The start of half ``half`` (1: :func:`continuation.switch`'s direction, 2: its reverse) of the
    branch bifurcating from the first branch point of the planar pattern ``base`` of the 6-ring in
    ``window_deg`` (traced upwards), and that branch point's ``gamma`` (rad)."""
    lo, hi = (math.radians(v) for v in window_deg)
    u = build_state(6, base, lo, segments=segments, steps=steps, **rig)
    b = C.trace(scene.problem, u, "gamma", params={**rig, "gamma": lo}, bounds=(lo, hi), name=base,
                **{**_opts(), "locate_tol": 1e-10})
    bps = b.specials("bp")
    if not bps:
        raise RingStateError(f"{base} has no branch point between {window_deg[0]} and {window_deg[1]} deg "
                             f"({rig}): the pair born there does not bifurcate")
    start = C.switch(b, bps[0].label)[0]
    return (start if half == 1 else start.reversed()), bps[0].params["gamma"]


def _planar_check(scene, u, gamma: float, rig: dict, name: str, g_bp: float):
    z = float(scene.problem.measures["z_max"](u, as_param_dict(scene.problem.param_values({**rig, "gamma": gamma}))))
    if z < 1e-6:  # the pair has merged into the planar branch
        raise RingStateError(f"{name} at {math.degrees(gamma):.4f} deg is planar (z_max = {z:.2g}): the pair exists "
                             f"only on one side of its branch point at {math.degrees(g_bp):.4f} deg")
    return u


def bifurcated_pair(scene, gamma: float, rig: dict, half: int, *, segments: int = 2, steps: int = 8):
    """``IIIIIO_1`` (``half = 1``) or ``IIIIIO_2`` (``half = 2``) of a 6-ring at ``gamma`` (rad).

    See the module docstring. Raises :class:`RingStateError` when ``IIIIIO`` has no
    branch point in :data:`PAIR_WINDOW_DEG` or ``gamma`` is outside the stable part
    of the bifurcated branch (between its fold and the branch point where it ends).
    """
    start, g_bp = _switched_half(scene, "IIIIIO", PAIR_WINDOW_DEG, rig, half, segments=segments, steps=steps)
    # the bifurcated half runs down to its fold and back up; it ends just above the
    # branch point, on the stable part (small steps: the fold is 0.6 deg away)
    pair = C.trace(scene.problem, start, bounds=(math.radians(60.0), g_bp + math.radians(0.05)),
                   name=f"IIIIIO_{half}", detect_bps=False,
                   **{**_opts(), "ds": 0.01, "ds_max": 0.1, "max_points": 1500})
    folds = pair.specials("fold")
    g_end = pair.point(len(pair) - 1).params["gamma"]
    if not folds or abs(g_end - (g_bp + math.radians(0.05))) > 1e-9:
        raise RingStateError(f"the bifurcated branch IIIIIO_{half} from {math.degrees(g_bp):.4f} deg did not turn at a "
                             f"fold and come back ({pair.status}, {len(folds)} folds)")
    g_fold = folds[0].params["gamma"]
    if gamma < g_fold:
        raise RingStateError(f"IIIIIO_{half} exists from its fold at {math.degrees(g_fold):.4f} deg; "
                             f"asked for {math.degrees(gamma):.4f} deg")
    u_end = np.asarray(pair.point(len(pair) - 1).u)
    u = _continue(scene, u_end, {**rig, "gamma": g_end}, "gamma", float(gamma), f"IIIIIO_{half}")
    # past the supercritical branch point (124.13 deg at w/t = 8) the pair has merged into IIIIIO
    return _planar_check(scene, u, float(gamma), rig, f"IIIIIO_{half}", g_bp)


T2_WINDOW_DEG = (75.0, 81.0)
"""Where planar ``IIIIOO`` is traced to find T2's supercritical branch point 5 (w/t = 8: 77.8871 deg)."""


def twisted_two(scene, gamma: float, rig: dict, *, half: int = 1, segments: int = 2, steps: int = 8):
    """``T2`` of a 6-ring at ``gamma`` (rad): two consecutive cells turned over.

    Turning a cell over by half a turn about its chain direction makes an ``I`` cell an
    ``O`` cell, so above T2's supercritical pitchfork 5 (77.89 deg at w/t = 8) T2 is the
    planar, doubly mirror-symmetric pattern ``IIIIOO``. Below it, T2 is one of the
    mirror pair born there, which runs *down* in ``gamma`` out of plane: planar ``IIIIOO``
    is traced up through :data:`T2_WINDOW_DEG`, the pair is switched onto at the branch
    point (``half`` 1 or 2: the two mirror images) and traced down to ``gamma``. The pair
    ends at its fold 6 (paper: 10.8 deg); below it :class:`RingStateError`.
    """
    lo, hi = (math.radians(v) for v in T2_WINDOW_DEG)
    if gamma >= hi:
        return build_state(6, "IIIIOO", gamma, segments=segments, steps=steps, **rig)
    start, g_bp = _switched_half(scene, "IIIIOO", T2_WINDOW_DEG, rig, half, segments=segments, steps=steps)
    if gamma >= g_bp:
        return build_state(6, "IIIIOO", gamma, segments=segments, steps=steps, **rig)
    pair = C.trace(scene.problem, start, bounds=(float(gamma), g_bp + math.radians(0.05)), name="T2",
                   detect_bps=False, **{**_opts(), "max_points": 1000})
    last = pair.point(len(pair) - 1)
    if abs(last.params["gamma"] - gamma) > 1e-9 or pair.specials("fold"):
        folds = pair.specials("fold")
        where = f"; it folds at {math.degrees(folds[0].params['gamma']):.4f} deg" if folds else ""
        raise RingStateError(f"the T2 pair from {math.degrees(g_bp):.4f} deg did not reach "
                             f"{math.degrees(gamma):.4f} deg ({pair.status}){where}")
    return _planar_check(scene, np.asarray(last.u), float(gamma), rig, "T2", g_bp)


T3_WINDOW_DEG = (80.0, 86.0)
"""Where planar ``IIIOOO`` is traced to find T3's supercritical branch point 7 (w/t = 8: 83.1443 deg)."""

T3_SPLIT_FLOOR_DEG = 30.0
"""The lowest ``gamma`` (deg) to which T3's pair is traced looking for pitchfork 6 (w/t = 8: 46.58 deg)."""


def _falling_half(branch, label: str):
    """The half of the branch crossing ``branch`` at ``label`` that leaves it downwards in ``gamma``."""
    halves = [h for st in C.switch(branch, label) for h in (st, st.reversed()) if h.direction[-1] < 0.0]
    if not halves:
        raise RingStateError(f"no branch leaves {branch.name}'s branch point {label} downwards in gamma")
    return min(halves, key=lambda h: h.direction[-1])


def twisted_three(scene, gamma: float, rig: dict, *, half: int = 1, segments: int = 2, steps: int = 8):
    """``T3`` of a 6-ring at ``gamma`` (rad): three consecutive cells turned over.

    As for :func:`twisted_two`, a cell turned over is an ``O`` cell: above its supercritical
    pitchfork 7 (83.14 deg at w/t = 8, paper 83.1) T3 is the planar, doubly mirror-symmetric
    ``IIIOOO`` (built by :func:`grown_cell`). Below it T3 is one of the pair born there
    (``half`` 1 or 2), which runs down out of plane to pitchfork 6 (46.58 deg, paper 46.6),
    where it merges into the ``C_2``-symmetric branch; below that T3 is that branch,
    switched onto at pitchfork 6 and traced down (paper: it exists from its fold 7 at
    0.0017 deg, the "doubly covered twisted ring" at 0).
    """
    lo, hi = (math.radians(v) for v in T3_WINDOW_DEG)
    if gamma >= hi:
        return build_state(6, "IIIOOO", gamma, segments=segments, steps=steps, **rig)
    start, g7 = _switched_half(scene, "IIIOOO", T3_WINDOW_DEG, rig, half, segments=segments, steps=steps)
    if gamma >= g7:
        return build_state(6, "IIIOOO", gamma, segments=segments, steps=steps, **rig)
    floor = math.radians(T3_SPLIT_FLOOR_DEG)
    pair = C.trace(scene.problem, start, bounds=(max(float(gamma), floor), g7 + math.radians(0.05)), name="T3 pair",
                   **{**_opts(), "max_points": 1000, "max_bps": 1})
    last = pair.point(len(pair) - 1)
    if abs(last.params["gamma"] - gamma) <= 1e-9 and not pair.specials("bp"):
        return _planar_check(scene, np.asarray(last.u), float(gamma), rig, "T3", g7)
    bps = pair.specials("bp")
    if not bps:
        raise RingStateError(f"the T3 pair from {math.degrees(g7):.4f} deg met no branch point down to "
                             f"{math.degrees(last.params['gamma']):.4f} deg ({pair.status})")
    g6 = float(bps[0].params["gamma"])
    if gamma >= g6:  # the pair exists above pitchfork 6; it was passed on the way to the branch point
        return _continue(scene, np.asarray(pair.point(bps[0].index - 1).u),
                         dict(pair.point(bps[0].index - 1).params), "gamma", float(gamma), "T3 pair")
    c2 = C.trace(scene.problem, _falling_half(pair, bps[0].label), bounds=(float(gamma), g6 + math.radians(0.05)),
                 name="T3", detect_bps=False, **{**_opts(), "max_points": 1500})
    end = c2.point(len(c2) - 1)
    if abs(end.params["gamma"] - gamma) > 1e-9:
        folds = c2.specials("fold")
        where = f"; it folds at {math.degrees(folds[0].params['gamma']):.5f} deg" if folds else ""
        raise RingStateError(f"T3's C2 branch from {math.degrees(g6):.4f} deg did not reach "
                             f"{math.degrees(gamma):.5f} deg ({c2.status}){where}")
    return np.asarray(end.u)


TWIST_GAMMA = math.radians(60.0)
"""``gamma`` at which a twisted state is made (T2 and T3 are stable there at w/t = 8)."""

RELEASE_STIFFNESS = 100.0
"""Stiffness of the rotational springs that replace the prescribed frames at the start of the
release (the holding moments are ~10, so the frames give by ~0.1 rad)."""

TWIST_TARGET = math.pi
"""How far the twisted nodes are turned about their chain directions before the release (half a turn)."""


def _node_frame(kind, own, p) -> jnp.ndarray:
    """The frame quaternion of a free node from its own unknowns and the parameters ``p``."""
    if isinstance(kind, PrescribedFrame):
        return kind.frame(p)
    return kind.frame(own)


def _own_for_frame(kind, q) -> np.ndarray:
    """The own unknowns of ``kind`` that give the frame ``q`` exactly (a prescribed frame's
    holding moment starts at 0)."""
    if isinstance(kind, PrescribedFrame):
        return np.zeros(3)
    return np.asarray(kind.own_from_frame(q), dtype=np.float64)


def convert_nodes(src, dst, u, params) -> np.ndarray:
    """``u`` of scene ``src`` (at ``params``) as a ``u`` of ``dst``: the same ring but for the
    kinds of some free nodes (FreeRigid, PrescribedFrame, RotationControl). Strip states
    are kept; each node keeps its frame."""
    p = as_param_dict(src.problem.param_values(params))
    Y, mu, node_u = src.shooting.unpack(jnp.asarray(u, dtype=jnp.float64))
    snet, dnet = src.shooting.network, dst.shooting.network
    out = []
    for node in dnet.nodes:
        if not node.kind.unknown_names:
            continue
        i = snet.node_index(node.name)
        off = snet.node_unknown_offset[i]
        q = _node_frame(snet.nodes[i].kind, node_u[off:off + len(snet.nodes[i].kind.unknown_names)], p)
        out.append(_own_for_frame(node.kind, q))
    return np.asarray(dst.shooting.pack(Y, mu, jnp.asarray(np.concatenate(out))))


def holding_moments(scene, u) -> dict[int, tuple]:
    """The holding moments ``(Mx, My, Mz)`` of the frame-prescribed nodes of ``scene`` at ``u``."""
    net = scene.shooting.network
    node_u = np.asarray(scene.shooting.unpack(jnp.asarray(u))[2])
    return {int(node.name): tuple(float(v) for v in node_u[net.node_unknown_offset[i]:net.node_unknown_offset[i] + 3])
            for i, node in enumerate(net.nodes) if isinstance(node.kind, PrescribedFrame)}


def frame_spec(scene, u, k: int, hold: bool = True) -> tuple:
    """``frame_nodes`` (:func:`rodnet.scenes.ring.ring`) that twist cells ``1..k`` of the ring state ``u``.

    Nodes ``1..k-1`` turn by ``twist`` about their chain directions ``d3`` (axis and
    reference frame from ``u``); node ``k`` keeps its frame (coefficient 0), so the twist
    stays in the ``k`` cells between node ``0`` (the clamp) and node ``k``.
    """
    net = scene.shooting.network
    node_u = np.asarray(scene.shooting.unpack(jnp.asarray(u))[2])
    spec = []
    for j in range(1, k + 1 if hold else k):
        i = net.node_index(str(j))
        off = net.node_unknown_offset[i]
        q = np.asarray(net.nodes[i].kind.frame(jnp.asarray(node_u[off:off + 3])))
        axis = tuple(float(v) for v in np.asarray(rotation_matrix(jnp.asarray(q)))[:, 0])
        spec.append((j, axis, tuple(float(v) for v in q), 1.0 if j < k else 0.0))
    return tuple(spec)


def twisted_planarity(scene, u, p) -> tuple[float, float]:
    """``(z_max, d1z_min)``: the nodes' largest ``|z|`` and the smallest ``d1 . z`` of the free
    nodes' frames. A planar untwisted state has ``(0, 1)``; a node turned over has ``d1 . z < 0``."""
    z = float(scene.problem.measures["z_max"](jnp.asarray(u), p))
    net = scene.shooting.network
    node_u = scene.shooting.unpack(jnp.asarray(u))[2]
    d1z = min(float(np.asarray(rotation_matrix(_node_frame(node.kind, node_u[net.node_unknown_offset[i]:
                                                                              net.node_unknown_offset[i] + 3], p)))[2, 2])
              for i, node in enumerate(net.nodes) if node.kind.unknown_names)
    return z, d1z


def twisted(n: int, k: int, rig: dict, *, segments: int = 2, steps: int = 8, hold: bool = True,
            target: float | None = None, gamma: float | None = None, log=None) -> np.ndarray:
    """The homotopy tried for ``T<k>`` at :data:`TWIST_GAMMA`: the state if it is out of plane
    and stable, else :class:`RingStateError` (at w/t = 8 it is the error; see the module docstring).

    The frames of nodes ``1..k-1`` of the all-``I`` state are prescribed
    (:class:`rodnet.network.PrescribedFrame`) and turned about their chain directions by
    ``twist`` from 0 to ``target`` (default :data:`TWIST_TARGET`), node ``k``'s frame held
    when ``hold`` (:func:`frame_spec`). The prescribed frames are then replaced by
    rotational springs (:class:`rodnet.network.FrameSpring`) to the same frames, whose
    stiffness is continued from :data:`RELEASE_STIFFNESS` towards 0; wherever it crosses
    0 the free ring is Newton-corrected and accepted if it is out of plane (nodes off
    the plane, or a node turned over: ``d1 . z < 0``) and its index is 0. ``log``:
    a callable taking one line per stage; ``gamma`` (rad) replaces :data:`TWIST_GAMMA`.
    """
    from rodnet.stability import stability

    say = log or (lambda *_: None)
    turned_to = TWIST_TARGET if target is None else float(target)
    g = TWIST_GAMMA if gamma is None else float(gamma)
    params = {**rig, "gamma": g}
    scene = ring(n, segments=segments, steps=steps, **rig)
    values = scene.problem.param_values(params)
    u0 = all_inward(scene, g, rig)
    turn = ring(n, segments=segments, steps=steps, frame_nodes=frame_spec(scene, u0, k, hold), **rig)
    tparams = {**params, TWIST_PARAM: 0.0}
    b = C.trace(turn.problem, convert_nodes(scene, turn, u0, params), TWIST_PARAM, params=tparams,
                bounds=(-turned_to, turned_to), direction=1, detect_bps=False, name=f"T{k} twist",
                **{**_opts(), "max_points": 600})
    tw = b.params[TWIST_PARAM]
    say(f"T{k}: twist path {b.status}, {len(b)} points, twist max {math.degrees(tw.max()):.2f} deg")
    u_turned = _end(b, TWIST_PARAM, turned_to, f"twisting T{k}")
    moments = holding_moments(turn, u_turned)
    say(f"T{k}: holding moments at {math.degrees(turned_to):g} deg: {moments}")
    tp = as_param_dict(turn.problem.param_values({**params, TWIST_PARAM: turned_to}))
    targets = {int(node.name): tuple(float(v) for v in node.kind.frame(tp)) for node in turn.shooting.network.nodes
               if isinstance(node.kind, PrescribedFrame)}
    tied = ring(n, segments=segments, steps=steps, spring_nodes=tuple(targets.items()), **rig)
    u_tied = convert_nodes(turn, tied, u_turned, {**params, TWIST_PARAM: turned_to})
    k0 = RELEASE_STIFFNESS
    r0 = newton(tied.problem, u_tied, tied.problem.param_values({**params, STIFFNESS_PARAM: k0}), tol=1e-12, max_iter=30)
    if not bool(r0.converged):
        raise RingStateError(f"T{k}: Newton did not converge with the springs of stiffness {k0:g} at the twisted frames")
    rel = C.trace(tied.problem, np.asarray(r0.u), STIFFNESS_PARAM, params={**params, STIFFNESS_PARAM: k0},
                  bounds=(-0.5 * k0, 2.0 * k0), direction=-1, detect_bps=False, name=f"T{k} release",
                  **{**_opts(), "max_points": 600, "ds": 1.0, "ds_max": 20.0})
    lam = rel.params[STIFFNESS_PARAM]
    say(f"T{k}: release path {rel.status}, {len(rel)} points, stiffness in [{lam.min():.3g}, {lam.max():.3g}]")
    reached = []
    for i, u in zero_load_states(scene.problem, rel, STIFFNESS_PARAM, values):
        if u is None:
            reached.append("no convergence")
            continue
        z, d1z = twisted_planarity(scene, u, as_param_dict(values))
        index = stability(scene, (u, params)).index
        say(f"T{k}: release crossing {i} (load {lam[i - 1]:.3g} .. {lam[i]:.3g}): nodes' z_max {z:.4g}, "
            f"min d1.z {d1z:.3g}, index {index}")
        if (z > 1e-4 or d1z < 0.0) and index == 0:
            return u
        reached.append(f"z_max {z:.3g}, min d1.z {d1z:.3g}, index {index}")
    raise RingStateError(f"could not build T{k}: releasing the twisted nodes reached {', '.join(reached) or 'nothing'}")


def build_state(n: int, cells: str, gamma: float, *, w_over_t: float | None = 8.0, a=None, b=None,
                segments: int = 2, steps: int = 8, tries=BUILD_TRIES, grow: bool = True) -> np.ndarray:
    """The ring state named ``cells`` at ``gamma`` (rad), ``u`` float64 for ``ring(n, ...)``.

    An I/O pattern is built by the load homotopy from the circle (``tries``); if none reads
    the pattern and ``grow``, by :func:`grown_cell` from a pattern with one ``O`` cell fewer.

    Raises:
        ValueError: a malformed name, more than one ``S`` cell, or ``T2``/``T3``/``IIIIIO_1,2`` for n != 6.
        RingStateError: no homotopy reached the pattern, or it does not extend to ``gamma``.
    """
    _, rig = scene_material(w_over_t, a=a, b=b)  # the parameter values: {"w_over_t"} or {"a", "b"}
    kw = dict(segments=segments, steps=steps, **rig)
    scene = ring(n, **kw)
    if cells == "three-loop":
        return np.asarray(scene.start(gamma, "three-loop"))
    if cells in ("IIIIIO_1", "IIIIIO_2"):
        if n != 6:
            raise ValueError(f"{cells} is a state of the 6-bigon ring, not of n = {n}")
        return bifurcated_pair(scene, float(gamma), rig, int(cells[-1]), segments=segments, steps=steps)
    if cells == "T2":
        if n != 6:
            raise ValueError(f"T2 is a state of the 6-bigon ring, not of n = {n}")
        return twisted_two(scene, float(gamma), rig, segments=segments, steps=steps)
    if cells == "T3":
        if n != 6:
            raise ValueError(f"T3 is a state of the 6-bigon ring, not of n = {n}")
        return twisted_three(scene, float(gamma), rig, segments=segments, steps=steps)
    cells = check_cells(cells, n)
    if cells.count("S") > 1:
        raise ValueError(f"pattern {cells!r}: one S cell is built automatically, not {cells.count('S')}")
    if "S" in cells:
        u = one_s_cell(n, cells, rig, segments=segments, steps=steps)
        return _continue(scene, u, {**rig, "gamma": S_GAMMA}, "gamma", float(gamma), f"state {cells}")
    if set(cells) == {"I"}:
        return all_inward(scene, gamma, rig)
    loaded = ring(n, load_cells=cells, **kw)
    u_a = all_inward(scene, GAMMA_A, rig)
    reached = []
    for load, gamma_b_deg in tries:
        gamma_b = math.radians(gamma_b_deg)
        try:
            u = _continue(loaded, u_a, {**rig, "gamma": GAMMA_A, "load": 0.0}, "load", load, "apply load")
            u = _continue(loaded, u, {**rig, "gamma": GAMMA_A, "load": load}, "gamma", gamma_b, "open under load")
            u = _continue(loaded, u, {**rig, "gamma": gamma_b, "load": load}, "load", 0.0, "release load")
        except C.ContinuationError as error:
            reached.append(f"L={load:g}, {gamma_b_deg:g} deg: {error}")
            continue
        got = cell_pattern(scene, u, as_param_dict(scene.problem.param_values({**rig, "gamma": gamma_b})))
        if got == cells:
            return _continue(scene, u, {**rig, "gamma": gamma_b}, "gamma", float(gamma), f"state {cells}")
        reached.append(f"L={load:g}, {gamma_b_deg:g} deg: reached {got}")
    if not grow:
        raise RingStateError(f"could not build the ring state {cells}: " + "; ".join(reached))
    try:
        u = grown_cell(n, cells, rig, segments=segments, steps=steps, tries=tries)
    except RingStateError as error:
        raise RingStateError(f"could not build the ring state {cells}: " + "; ".join(reached) + f"; {error}") from None
    return _continue(scene, u, {**rig, "gamma": GROW_GAMMA}, "gamma", float(gamma), f"state {cells}")


GROW_GAMMA = math.radians(120.0)
"""``gamma`` at which :func:`grown_cell` turns one cell of a neighbouring pattern outward."""


def grown_cell(n: int, cells: str, rig: dict, *, segments: int = 2, steps: int = 8, tries=BUILD_TRIES) -> np.ndarray:
    """The I/O pattern ``cells`` at :data:`GROW_GAMMA`, stable, grown from a pattern with one
    ``O`` cell fewer; or :class:`RingStateError`.

    The load homotopy from the circle (:func:`build_state`) cannot make three consecutive
    ``O`` cells: their moment pairs cancel at the shared nodes, so the middle cell is not
    pushed (``IIIOOO`` ends on ``IIIOIO``). Here, for each ``O`` cell ``c`` in turn, the
    pattern with ``c`` read ``I`` is built (by the circle homotopy only) and the moment pair
    of ``c`` alone (``load_cells`` with one ``O``) is continued in ``load`` from 0 over
    ``|load| <= S_LOAD_BOUND`` in both directions. Wherever the loaded branch crosses
    ``load = 0`` the free ring is in equilibrium; Newton corrects it without the load, and
    it is the result if :func:`rodnet.scenes.ring.cell_pattern` reads ``cells`` and its
    index is 0 (:func:`rodnet.stability`; at w/t = 8, 120 deg, ``IIIOOO`` is met with
    index 1 and 0).
    """
    from rodnet.stability import stability

    scene = ring(n, segments=segments, steps=steps, **rig)
    params = {**rig, "gamma": GROW_GAMMA}
    values = scene.problem.param_values(params)
    reached = []
    for c in (i for i, k in enumerate(cells) if k == "O"):
        base = cells[:c] + "I" + cells[c + 1:]
        try:
            u_base = build_state(n, base, GROW_GAMMA, segments=segments, steps=steps, tries=tries, grow=False, **rig)
        except RingStateError:
            reached.append(f"{base} not built")
            continue
        loaded = ring(n, segments=segments, steps=steps, load_cells="I" * c + "O" + "I" * (n - c - 1), **rig)
        for direction in (1, -1):
            b = C.trace(loaded.problem, u_base, "load", params={**params, "load": 0.0},
                        bounds=(-S_LOAD_BOUND, S_LOAD_BOUND), direction=direction, detect_bps=False,
                        name=f"grow cell {c + 1}", **{**_opts(), "max_points": 500})
            for _, u in zero_load_states(scene.problem, b, "load", values):
                if u is None:
                    continue
                got = cell_pattern(scene, u, as_param_dict(values))
                index = stability(scene, (u, params)).index if got == cells else None
                if index == 0:
                    return u
                reached.append(f"{got} from {base}" + (f" (unstable, index {index})" if index else ""))
    raise RingStateError(f"growing an O cell at {math.degrees(GROW_GAMMA):g} deg reached {', '.join(reached) or 'nothing'}")
