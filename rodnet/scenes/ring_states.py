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
  that, T3 is that branch, stable down to ``gamma = 0``.

What was tried for T2 and T3 before this reading, and why the paper's fold 7 of T3 (0.0017 deg)
is not found: docs/findings/ring-states.md.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

import continuation as C
from continuation.newton import newton
from continuation.problem import as_param_dict
from rodnet.errors import RodnetError, SceneError
from rodnet.material import scene_material
from rodnet.network import PrescribedFrame
from rodnet.scenes.ring import RING_SHOOTING, cell_pattern, check_cells, ring
from rodnet.scenes.scene import DEFAULT_OPTIONS, Scene, takes_shooting_options
from rodnet.shooting import ShootingOptions
from rodnet.stability import stability

__all__ = ["build_state", "ring_state", "NAMED_STATES", "RingStateError", "BUILD_TRIES", "STATE_NAMES",
           "bifurcated_pair", "twisted_two", "twisted_three", "zero_load_states"]

NAMED_STATES = ("three-loop", "T2", "T3", "IIIIIO_1", "IIIIIO_2")
"""Ring states named otherwise than by a cell pattern."""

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


class RingStateError(RodnetError, C.ContinuationError):
    """A named ring state could not be reached."""


def _opts():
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


def one_s_cell(n: int, cells: str, rig: dict, *, shooting_options: ShootingOptions = RING_SHOOTING) -> np.ndarray:
    """The pattern ``cells`` (one ``S`` cell) at :data:`S_GAMMA`, stable, or :class:`RingStateError`."""
    s_cell = cells.index("S") + 1
    base = cells.replace("S", "O")
    scene = ring(n, shooting_options=shooting_options, **rig)
    params = {**rig, "gamma": S_GAMMA}
    values = scene.problem.param_values(params)
    u_base = build_state(n, base, S_GAMMA, shooting_options=shooting_options, **rig)
    o_cells = sorted((i + 1 for i, c in enumerate(base) if c == "O" and i + 1 != s_cell),
                     key=lambda j: min((j - s_cell) % n, (s_cell - j) % n))
    if not o_cells:
        raise RingStateError(f"pattern {cells!r}: an S cell is made by loading another O cell, and there is none")
    reached = []
    for o_cell in o_cells:
        loaded = ring(n, shooting_options=shooting_options, node_loads=s_cell_loads(cells, s_cell, o_cell), **rig)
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


def _switched_half(scene, base: str, window_deg: tuple, rig: dict, half: int, *, shooting_options: ShootingOptions):
    """The start of half ``half`` (1: :func:`continuation.switch`'s direction, 2: its reverse) of the
    branch bifurcating from the first branch point of the planar pattern ``base`` of the 6-ring in
    ``window_deg`` (traced upwards), and that branch point's ``gamma`` (rad)."""
    lo, hi = (math.radians(v) for v in window_deg)
    u = build_state(6, base, lo, shooting_options=shooting_options, **rig)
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


def bifurcated_pair(scene, gamma: float, rig: dict, half: int, *, shooting_options: ShootingOptions = RING_SHOOTING):
    """``IIIIIO_1`` (``half = 1``) or ``IIIIIO_2`` (``half = 2``) of a 6-ring at ``gamma`` (rad).

    See the module docstring. Raises :class:`RingStateError` when ``IIIIIO`` has no
    branch point in :data:`PAIR_WINDOW_DEG` or ``gamma`` is outside the stable part
    of the bifurcated branch (between its fold and the branch point where it ends).
    """
    start, g_bp = _switched_half(scene, "IIIIIO", PAIR_WINDOW_DEG, rig, half, shooting_options=shooting_options)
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


def twisted_two(scene, gamma: float, rig: dict, *, half: int = 1,
                shooting_options: ShootingOptions = RING_SHOOTING):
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
        return build_state(6, "IIIIOO", gamma, shooting_options=shooting_options, **rig)
    start, g_bp = _switched_half(scene, "IIIIOO", T2_WINDOW_DEG, rig, half, shooting_options=shooting_options)
    if gamma >= g_bp:
        return build_state(6, "IIIIOO", gamma, shooting_options=shooting_options, **rig)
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


def twisted_three(scene, gamma: float, rig: dict, *, half: int = 1,
                  shooting_options: ShootingOptions = RING_SHOOTING):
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
        return build_state(6, "IIIOOO", gamma, shooting_options=shooting_options, **rig)
    start, g7 = _switched_half(scene, "IIIOOO", T3_WINDOW_DEG, rig, half, shooting_options=shooting_options)
    if gamma >= g7:
        return build_state(6, "IIIOOO", gamma, shooting_options=shooting_options, **rig)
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


@takes_shooting_options(RING_SHOOTING)
def build_state(n: int, cells: str, gamma: float, *, w_over_t: float | None = 8.0, a=None, b=None,
                shooting_options: ShootingOptions, tries=BUILD_TRIES, grow: bool = True) -> np.ndarray:
    """The ring state named ``cells`` at ``gamma`` (rad), ``u`` float64 for ``ring(n, ...)``
    with the same ``shooting_options`` (default :data:`rodnet.scenes.ring.RING_SHOOTING`; its
    fields may be given as keywords).

    An I/O pattern is built by the load homotopy from the circle (``tries``); if none reads
    the pattern and ``grow``, by :func:`grown_cell` from a pattern with one ``O`` cell fewer.

    Raises:
        ValueError: a malformed name, more than one ``S`` cell, or ``T2``/``T3``/``IIIIIO_1,2`` for n != 6.
        RingStateError: no homotopy reached the pattern, or it does not extend to ``gamma``.
    """
    _, rig = scene_material(w_over_t, a=a, b=b)  # the parameter values: {"w_over_t"} or {"a", "b"}
    kw = dict(shooting_options=shooting_options, **rig)
    scene = ring(n, **kw)
    if cells == "three-loop":
        return np.asarray(scene.start(gamma, "three-loop"))
    if cells in ("IIIIIO_1", "IIIIIO_2"):
        if n != 6:
            raise SceneError(f"{cells} is a state of the 6-bigon ring, not of n = {n}")
        return bifurcated_pair(scene, float(gamma), rig, int(cells[-1]), shooting_options=shooting_options)
    if cells == "T2":
        if n != 6:
            raise SceneError(f"T2 is a state of the 6-bigon ring, not of n = {n}")
        return twisted_two(scene, float(gamma), rig, shooting_options=shooting_options)
    if cells == "T3":
        if n != 6:
            raise SceneError(f"T3 is a state of the 6-bigon ring, not of n = {n}")
        return twisted_three(scene, float(gamma), rig, shooting_options=shooting_options)
    cells = check_cells(cells, n)
    if cells.count("S") > 1:
        raise SceneError(f"pattern {cells!r}: one S cell is built automatically, not {cells.count('S')}")
    if "S" in cells:
        u = one_s_cell(n, cells, rig, shooting_options=shooting_options)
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
        u = grown_cell(n, cells, rig, shooting_options=shooting_options, tries=tries)
    except RingStateError as error:
        raise RingStateError(f"could not build the ring state {cells}: " + "; ".join(reached) + f"; {error}") from None
    return _continue(scene, u, {**rig, "gamma": GROW_GAMMA}, "gamma", float(gamma), f"state {cells}")


@takes_shooting_options(RING_SHOOTING)
def ring_state(n: int = 6, w_over_t: float | None = 8.0, *, cells: str, a=None, b=None,
               shooting_options: ShootingOptions, **options) -> Scene:
    """The ring scene of :func:`rodnet.scenes.ring.ring` whose ``start(gamma)`` is the state ``cells``.

    Args:
        n, w_over_t, a, b, shooting_options, options: as for :func:`rodnet.scenes.ring.ring`.
        cells: a cell pattern (``"IIIIIO"``, ...) or a name of :data:`NAMED_STATES`.

    Returns:
        A :class:`Scene` on the same :class:`Problem` as ``ring(n, w_over_t, ...)`` (so it
        shares its compiled kernels): ``start(gamma)`` returns ``cells`` at ``gamma`` (rad),
        built by :func:`build_state`; ``start(gamma, state)`` is the plain ring's start.
    """
    core = ring(n, w_over_t, a=a, b=b, shooting_options=shooting_options, **options)
    if cells not in NAMED_STATES:
        cells = check_cells(cells, core.shooting.K // 2)

    def start(gamma_value, state: str | None = None):
        """``cells`` at ``gamma_value`` (rad), or ``state`` as for the plain ring."""
        if state is not None:
            return core.start(gamma_value, state)
        return jnp.asarray(build_state(core.shooting.K // 2, cells, float(gamma_value), w_over_t=w_over_t, a=a,
                                       b=b, shooting_options=shooting_options))

    return Scene("ring", core.problem, core.shooting, start)


GROW_GAMMA = math.radians(120.0)
"""``gamma`` at which :func:`grown_cell` turns one cell of a neighbouring pattern outward."""


def grown_cell(n: int, cells: str, rig: dict, *, shooting_options: ShootingOptions = RING_SHOOTING,
               tries=BUILD_TRIES) -> np.ndarray:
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
    scene = ring(n, shooting_options=shooting_options, **rig)
    params = {**rig, "gamma": GROW_GAMMA}
    values = scene.problem.param_values(params)
    reached = []
    for c in (i for i, k in enumerate(cells) if k == "O"):
        base = cells[:c] + "I" + cells[c + 1:]
        try:
            u_base = build_state(n, base, GROW_GAMMA, shooting_options=shooting_options, tries=tries, grow=False, **rig)
        except RingStateError:
            reached.append(f"{base} not built")
            continue
        loaded = ring(n, shooting_options=shooting_options, load_cells="I" * c + "O" + "I" * (n - c - 1), **rig)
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
