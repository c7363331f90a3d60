r"""A census of the free bigon ring's equilibria at one ``gamma`` by deflation.

:func:`census` runs :func:`continuation.deflated_search` on the ring scene
(:func:`rodnet.scenes.ring.ring`) at one ``gamma`` from the guesses

* the all-``I`` state (:func:`rodnet.scenes.ring_states.build_state`, ``"IIIIII"``
  for ``n = 6``: Newton from the circle at 2 deg, continued in ``gamma``) and the
  exact three-loop state (``scene.start(gamma, "three-loop")``, ``n`` even), or the
  states given as ``bases``;
* each of them moved along the right singular vectors ``v_j`` of ``F_u`` with the
  ``n_singular`` smallest singular values: ``u +- eps max(1, ||u||) v_j / ||v_j||``
  (``||.||`` the RMS norm of the deflation), and in later rounds the states found
  moved the same way,

deflating every found state's orbit under the ring's mirror and cell rotation
(:func:`rodnet.scenes.ring_symmetry.ring_symmetries`). The flip stage then searches
(deflation shift :data:`FLIP_SHIFT`) from the cell flips of every planar base whose cells
read all-``I`` (the all-``I`` state, and the three-loop, whose cells read so too):
every ``I``/``O`` pattern up to rotation and reversal, at each of its ``n`` positions
relative to the clamp (:func:`rodnet.scenes.ring_flip.flip_guesses`), what the paper's
experimenters do by pressing cells outward; then from the half flips (``S`` cells,
:func:`rodnet.scenes.ring_flip.half_flip_guesses`) of those bases and of the stable
planar states the flips found. Then every state of the bases and the rounds is
traced in ``gamma`` over ``[connect_from, connect_to]`` (down to ``connect_from``,
and up to ``connect_to`` when it lies above ``gamma``; folds followed, branch points
detected), the branches crossing it at its branch points are traced too
(``connect_depth`` levels of switching), and every crossing of ``gamma`` by a traced
branch is a state there (:func:`continuation.connected.connected_solutions`): the
states on other branches of the connected components of the found ones. No load
or moment homotopy is used. Each found state is read by :func:`read_state`: its cells
(:func:`rodnet.scenes.ring.cell_pattern`, named up to rotation and reversal by
:func:`rodnet.scenes.ring_symmetry.canonical_cells`), whether its nodes lie in
the ring's plane (``z_max``), its symmetry (mirror-invariant or not, and the
largest ``C_k`` of cell rotations fixing it), the stability index
(:func:`rodnet.stability`) and the energy (measure ``epsilon``).

:meth:`Census.save` writes each state as a one-point branch ``state-<k>`` (param
``gamma``; the point's tangent is the kernel of ``[F_u, F_gamma]``, its stability
the index; the reading in the branch options under ``"census"``) to an HDF5 file
of :mod:`continuation.store`. Command line: ``rodnet discover ring --n 6 --w-over-t 8
--at 60 --out states.h5``.
"""

from __future__ import annotations

import dataclasses
import math
import time

import jax.numpy as jnp
import numpy as np

from continuation.branch import Branch, Point
from continuation.connected import connected_solutions
from continuation.deflation import DeflationOptions, SearchResult, _analysis_kernel, _vector, deflated_search, orbit
from continuation.problem import as_param_dict
from continuation.store import save_branch
from rodnet.material import scene_material
from rodnet.scenes.ring import cell_pattern, covering, ring
from rodnet.scenes.ring_flip import flip_guesses, half_flip_guesses
from rodnet.scenes.ring_states import build_state
from rodnet.scenes.ring_symmetry import canonical_cells, mirror, ring_symmetries, rotate_cells
from rodnet.scenes.scene import DEFAULT_OPTIONS
from rodnet.stability import stability as stability_of

__all__ = ["RingState", "Census", "census", "read_state", "PAPER_STABLE_DEG", "PLANAR_TOL"]

PAPER_STABLE_DEG = {"IIIIII": ((0.0, 180.0),), "three-loop": ((48.46, 180.0),),
                    "IIIIIO": ((16.0, 98.78), (124.16, 180.0)), "IOIIIO": ((22.73, 180.0),),
                    "ISIIIO": ((53.11, 180.0),), "IIOIIO": ((13.35, 180.0),), "IOIOIO": ((18.07, 180.0),),
                    "IOIOOI": ((104.4, 180.0),), "IOOIOO": ((33.8, 180.0),)}
"""The ``gamma`` intervals (deg) in which the paper shows the 6-bigon ring's named states
stable at ``w/t = 8`` (caption of its Figure SixBigonRingstableAll), for the states
named by their cells and the three-loop; ``T2``, ``T3`` and ``IIIIIO_1,2`` (out of plane)
are not named by cells."""

PLANAR_TOL = 1e-6
"""A state is planar when ``z_max`` (largest ``|z|`` of a node) is below this."""

CONNECT_MAX_POINTS = 300
"""Points per half-branch trace of the continuation stage (a branch that winds between its bounds is cut there)."""

CONNECT_MIN_STEP = 1e-4
"""Smallest step of the continuation stage's traces (a trace whose corrector fails next to a
degenerate branch point ends there sooner than at the engine's default 1e-6)."""

FLIP_SHIFT = 100.0
"""Deflation shift of the flip stage. A large shift keeps the deflation operator near
``shift^m`` far from the known states, so the Newton path from a flipped guess is nearly
undeflated (docs/findings/2026-12-22-ring-census.md, the section on cell flips)."""

_SAME_TOL = 1e-6  # RMS distance below which two states (or a state and its image) are one


@dataclasses.dataclass(frozen=True)
class RingState:
    """The reading of one ring equilibrium.

    Attributes:
        name: ``"three-loop"``, the canonical cell pattern of a planar state, or the
            pattern with ``" twisted"`` for a state with nodes out of the ring's plane;
            with ``" k-covered"`` added when a planar state's centreline winds ``k != 1``
            times round.
        cells: the cell pattern as read (:func:`rodnet.scenes.ring.cell_pattern`).
        planar: ``z_max < PLANAR_TOL``: every node in the ring's plane (the strips
            between them leave it at ``+-gamma/2``, as in every state; the three-loop's
            nodes lie in the plane too).
        z_max: largest ``|z|`` of a node.
        mirror_symmetric: the state is its own image under the mirror through ``z = 0``.
        rotation_order: the largest ``k`` such that turning the ring by ``n / k`` cells
            gives the same state (1: no rotation symmetry).
        index: unstable directions (:func:`rodnet.stability`), ``-1`` if not computed.
        energy: the measure ``epsilon``.
        in_paper: the paper shows this state at this ``gamma`` (``n = 6``, index 0,
            and its name, up to rotation and reversal of the cells, stable at ``gamma``
            by :data:`PAPER_STABLE_DEG`); out-of-plane states and planar ones that wind
            round other than once (but the three-loop) are not matched by name.
        covering: how many times the centreline winds round
            (:func:`rodnet.scenes.ring.covering`; the three-loop's is 3). Out of the plane it
            is the winding of the centreline's projection, which need not be 1 (``T2``
            reads 0), and the name does not show it.
        image_of: ``k > 0`` when an earlier state ``state-k`` of the census has the same
            name, index and energy (to ``1e-9`` relative): the image of it under the
            reversal of the cell order, which is not a map on the unknowns
            (:mod:`rodnet.scenes.ring_symmetry`) and so is not deflated; ``0`` otherwise.
    """

    name: str
    cells: str
    planar: bool
    z_max: float
    mirror_symmetric: bool
    rotation_order: int
    index: int
    energy: float
    in_paper: bool
    image_of: int = 0
    covering: int = 1

    @property
    def symmetry(self) -> str:
        """``"mirror, C_k"`` / ``"C_k"`` / ``"mirror"`` / ``"none"``."""
        parts = (["mirror"] if self.mirror_symmetric else []) + \
            ([f"C_{self.rotation_order}"] if self.rotation_order > 1 else [])
        return ", ".join(parts) or "none"

    def to_json(self) -> dict:
        return {**dataclasses.asdict(self), "symmetry": self.symmetry}


def _rms(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def read_state(scene, u, params: dict, *, stability: bool = True, elements: int = 64,
               index: int | None = None) -> RingState:
    """Name, planarity, symmetry, stability index and energy of the equilibrium ``u`` of the
    free ring ``scene`` at ``params`` (``{"gamma": rad, "w_over_t": ...}``); ``index``, when
    given, is the stability index already computed (``stability`` is then not consulted)."""
    problem = scene.problem
    values = problem.param_values(params)
    p = as_param_dict(values)
    u = np.asarray(u, dtype=np.float64)
    measures = {k: float(v) for k, v in problem.eval_measures(jnp.asarray(u), problem.inputs(values)).items()}
    cells = cell_pattern(scene, u, p)
    n = len(cells)
    z_max = measures["z_max"]
    planar = z_max < PLANAR_TOL
    mirror_symmetric = _rms(mirror(scene)(u), u) < _SAME_TOL
    order, w = 1, u
    for shift in range(1, n + 1):
        w = rotate_cells(scene, w)
        if _rms(w, u) < _SAME_TOL:
            order = n // shift
            break
    three = n % 2 == 0 and _rms(np.asarray(scene.start(values["gamma"], "three-loop")), u) < _SAME_TOL
    if three:
        name = "three-loop"
    else:
        name = canonical_cells(cells) + ("" if planar else " twisted")
    winds = covering(scene, u, p)
    if winds != 1 and planar and not three:
        name += f" {winds}-covered"
    if index is None:
        index = int(stability_of(scene, (u, values), elements=elements).index) if stability else -1
    g_deg = math.degrees(values["gamma"])
    paper = {("three-loop" if k == "three-loop" else canonical_cells(k)): v for k, v in PAPER_STABLE_DEG.items()}
    in_paper = (n == 6 and index == 0 and (three or (planar and winds == 1)) and
                any(lo <= g_deg <= hi for lo, hi in paper.get(name, ())))
    return RingState(name, cells, planar, z_max, mirror_symmetric, order, index, measures["epsilon"], in_paper,
                     covering=winds)


@dataclasses.dataclass
class Census:
    """The states found by :func:`census`.

    Attributes:
        scene: the ring scene.
        params: parameter values (``gamma`` in rad).
        states: ``[(u, RingState)]`` in the order found.
        search: the :class:`continuation.deflation.SearchResult`.
        guesses: names of the guesses, in order.
        wall_time: seconds for the whole census (the all-I state's build, the
            search, the continuation stage and the readings).
        found_by: for each state, how it was found: ``"guess"`` (a base),
            ``"deflation"`` or ``"continuation from state-k B1@16.3908 ..."`` (the state
            whose branch tree holds it and the branch points switched at on the way, label
            and ``gamma`` in degrees, :class:`continuation.connected.ConnectedSolution`).
        connected: the :class:`continuation.connected.ConnectedSearch` of the
            continuation stage, or ``None`` when it was not run.
    """

    scene: object
    params: dict
    states: list
    search: object
    guesses: list
    wall_time: float
    found_by: list = dataclasses.field(default_factory=list)
    connected: object = None

    def table(self) -> str:
        """A text table: name, energy, unstable directions, planar, symmetry, in the paper."""
        head = f"{'state':<8} {'name':<24} {'cells':<7} {'energy':>10} {'unstable':>8} {'planar':>6} " \
               f"{'z_max':>8} {'symmetry':<12} {'paper':<5} found by"
        rows = [head]
        found_by = self.found_by or [""] * len(self.states)
        for k, ((_, s), how) in enumerate(zip(self.states, found_by), start=1):
            rows.append(f"{'state-' + str(k):<8} {s.name:<24} {s.cells:<7} {s.energy:>10.6f} {s.index:>8d} "
                        f"{'yes' if s.planar else 'no':>6} {s.z_max:>8.4f} {s.symmetry:<12} "
                        f"{'yes' if s.in_paper else 'no':<5} {how}" +
                        (f" (reversal image of state-{s.image_of})" if s.image_of else ""))
        return "\n".join(rows)

    def summary(self) -> dict:
        """The search's counts and costs, with the continuation stage's under ``"continuation"``."""
        out = {**self.search.summary(), "census_wall_time_s": self.wall_time, "states": len(self.states),
               "gamma_deg": math.degrees(self.params["gamma"]), "guesses": self.guesses}
        if self.connected is not None:
            out["continuation"] = self.connected.summary()
        return out

    def save(self, path, *, force: bool = False, prefix: str = "state") -> list[str]:
        """Write every state as a one-point branch ``<prefix>-<k>``; returns the names."""
        problem = self.scene.problem
        values = problem.param_values(self.params)
        analysis = _analysis_kernel(problem, "gamma")
        names = []
        for k, (u, s) in enumerate(self.states, start=1):
            fu, fg = (np.asarray(a) for a in analysis(jnp.asarray(u), problem.inputs(values)))
            t = np.linalg.svd(np.concatenate([fu, fg[:, None]], axis=1))[2][-1]
            t = -t if t[-1] < 0 else t
            measures = {m: float(v) for m, v in problem.eval_measures(jnp.asarray(u), problem.inputs(values)).items()}
            name = f"{prefix}-{k}"
            br = Branch("gamma", tuple(problem.params), tuple(problem.measures), problem.n_unknowns, name=name,
                        description=problem.description, units=problem.units,
                        options={"census": {**s.to_json(), "found_by": (self.found_by or [""] * len(self.states))[k - 1]},
                                 "census_search": self.summary()}, status="complete")
            br.append(Point(np.asarray(u), dict(values), measures, t, 0.0, {}, s.index))
            names.append(save_branch(br, path, name, force=force))
        return names


def _perturbed(problem, u, values, n_singular: int, perturbation: float):
    """``[(label, u +- eps max(1, ||u||) v_j / ||v_j||)]`` along the ``n_singular`` softest
    right singular vectors ``v_j`` of ``F_u(u)`` (RMS norm)."""
    fu, _ = _analysis_kernel(problem, "gamma")(jnp.asarray(u), problem.inputs(values))
    out = []
    scale = perturbation * max(1.0, float(np.sqrt(np.mean(u * u))))
    for j, v in enumerate(np.linalg.svd(np.asarray(fu))[2][::-1][:n_singular]):
        v = v / max(float(np.sqrt(np.mean(v * v))), 1e-300)
        out += [(f"+v{j + 1}", u + scale * v), (f"-v{j + 1}", u - scale * v)]
    return out


def census(n: int = 6, w_over_t: float | None = 8.0, gamma: float = math.radians(60.0), *, a=None, b=None,
           segments: int = 2, steps: int = 8, n_singular: int = 10, perturbation: float = 0.5,
           rounds: int = 2, rotation: bool = True, stability: bool = True, options: DeflationOptions | None = None,
           bases=None, flips: bool = True, connect_depth: int | None = 1, connect_from: float = math.radians(5.0),
           connect_to: float | None = None, max_branches: int = 13, log=None) -> Census:
    """Deflated search for the free ``n``-cell ring's equilibria at ``gamma`` (rad); see the module docstring.

    The all-``I`` and three-loop states are solved first (from themselves); round 1
    searches from their perturbations, deflating them.

    Args:
        n, w_over_t, a, b, segments, steps: the ring (:func:`rodnet.scenes.ring.ring`).
        gamma: the opening angle, rad.
        n_singular: softest directions of ``F_u`` per guess (each gives two guesses).
        perturbation: their relative size ``eps``.
        rounds: search rounds: round 1 from the guesses above, each further round from the
            perturbations of the states the round before found (all found states deflated);
            it stops early after a round that finds nothing.
        rotation: deflate the cell-rotation images too (the mirror images always).
        stability: compute each state's stability index.
        options: :class:`continuation.DeflationOptions` (default: tol 1e-10, 80 iterations
            per search solve, steps cut to RMS length 0.3, capacity 256 so the kernel
            compiles once).
        bases: ``[(label, u)]``, equilibria of ``ring(n, ...)`` at ``gamma`` to use
            instead of the all-``I`` and three-loop states (e.g. a ring with ``O`` cells built
            by a homotopy); solved first and perturbed in round 1 like them.
        flips: run the flip stage after the rounds: deflated Newton (shift
            :data:`FLIP_SHIFT`) from the cell flips of every planar base whose cells read all-``I``
            (:func:`rodnet.scenes.ring_flip.flip_guesses`), then from the half flips
            (:func:`rodnet.scenes.ring_flip.half_flip_guesses`) of those bases and of the
            stable planar states the flips found (without ``stability``, of the bases only).
        connect_depth: levels of branch-point switching of the continuation stage
            (:func:`continuation.connected.connected_solutions`; 0: the found states'
            own branches only), or ``None`` to skip the stage. Its seeds are the bases and
            the rounds' states; the flip stage's states count as known there.
        connect_from: the lowest ``gamma`` (rad) of the continuation stage's traces.
        connect_to: the highest ``gamma`` (rad) of those traces (``None``: ``gamma``, so they
            run below ``gamma`` only); above ``gamma``, every state is traced both ways.
        max_branches: the most half-branch traces of the continuation stage.
        log: ``log(message)`` for progress, or ``None``.
    """
    if connect_depth is not None and not 0.0 < connect_from < gamma:
        raise ValueError(f"census: connect_from = {math.degrees(connect_from):g} deg must lie in (0, gamma = "
                         f"{math.degrees(gamma):g} deg)")
    connect_to = float(gamma) if connect_to is None else float(connect_to)
    if connect_depth is not None and not gamma <= connect_to < math.pi:
        raise ValueError(f"census: connect_to = {math.degrees(connect_to):g} deg must lie in [gamma = "
                         f"{math.degrees(gamma):g}, 180) deg")
    t0 = time.perf_counter()
    _, rig = scene_material(w_over_t, a=a, b=b)
    scene = ring(n, segments=segments, steps=steps, **rig)
    problem = scene.problem
    params = {**rig, "gamma": float(gamma)}
    values = problem.param_values(params)
    options = options or DeflationOptions(tol=1e-10, max_iterations=100, search_max_iterations=80, max_step=0.3,
                                          min_capacity=512)
    if bases is not None:
        bases = [(str(label), _vector(u, problem.n_unknowns, f"base {label!r}")) for label, u in bases]
        if not bases:
            raise ValueError("census: bases is empty; give at least one (label, u) or None for the default guesses")
    else:
        bases = [("I" * n, np.asarray(build_state(n, "I" * n, float(gamma), segments=segments, steps=steps, **rig)))]
        if n % 2 == 0:
            bases.append(("three-loop", np.asarray(scene.start(float(gamma), "three-loop"))))
    if log:
        log(f"guesses built ({time.perf_counter() - t0:.1f} s)")
    t_search = time.perf_counter()
    symmetries = ring_symmetries(scene, rotation=rotation)
    # the bases themselves first (each converges at once), so every later solve deflates them
    result = deflated_search(problem, params, [u for _, u in bases], symmetries=symmetries, options=options)
    found: list[np.ndarray] = list(result.solutions)
    solves: list = list(result.solves)
    names: list[str] = [label for label, _ in bases]
    seeds = bases
    for round_ in range(1, rounds + 1):
        guesses = []
        for label, u in seeds:
            for v_label, g in _perturbed(problem, u, values, n_singular, perturbation):
                guesses.append(g)
                names.append(f"{label} {v_label}")
        result = deflated_search(problem, params, guesses, known=found, symmetries=symmetries, options=options)
        solves += result.solves
        new = list(result.solutions)
        found += new
        if log:
            log(f"round {round_}: {len(guesses)} guesses, {result.n_solves} solves, {len(new)} new, "
                f"{result.wall_time:.1f} s")
        if not new:
            break
        # the bases' perturbations were guesses of round 1
        seeds = [(f"state-{len(found) - len(new) + k + 1}", u) for k, u in enumerate(new)
                 if all(_rms(u, b) > _SAME_TOL for _, b in bases)]
        if not seeds:
            break
    found_by = ["guess" if k < len(bases) else "deflation" for k in range(len(found))]
    n_seeds = len(found)  # the continuation stage's seeds: the bases and the rounds' states
    indices: dict[int, int] = {}  # state number -> stability index, computed once
    if flips:
        flip_solves, flip_found, flip_by = _flip_stage(scene, params, bases, found, symmetries, options,
                                                       stability, indices, names, log)
        solves += flip_solves
        found += flip_found
        found_by += flip_by
    search = SearchResult(tuple(found), (), tuple(solves), time.perf_counter() - t_search)
    connected = None
    if connect_depth is not None:
        def on_new(s):
            if log:
                m = problem.eval_measures(jnp.asarray(s.u), problem.inputs(values))
                log(f"new at {math.degrees(gamma):g} deg on {s.branch}: {cell_pattern(scene, s.u, as_param_dict(values))} "
                    f"epsilon {float(m['epsilon']):.6f} z_max {float(m['z_max']):.4f}")

        connected = connected_solutions(problem, "gamma", float(gamma), found[:n_seeds],
                                        bounds=(float(connect_from), connect_to), params=params,
                                        known=found[n_seeds:], symmetries=symmetries, depth=int(connect_depth),
                                        max_branches=max_branches, newton_tol=options.tol, distinct_tol=options.distinct_tol,
                                        log=log, on_new=on_new, **{**DEFAULT_OPTIONS, "max_points": CONNECT_MAX_POINTS,
                                                                   "ds_min": CONNECT_MIN_STEP})
        for s in connected.solutions:
            found_by.append(f"continuation from state-{s.seed + 1}" +
                            "".join(f" {label}@{math.degrees(lam):.4f}" for label, lam in s.switches))
        if log:
            log(f"continuation: {connected.summary()}")
    states = []
    for number, u in enumerate(list(search.solutions) + ([s.u for s in connected.solutions] if connected else [])):
        s = read_state(scene, u, params, stability=stability, index=indices.get(number))
        for k, (_, t) in enumerate(states, start=1):
            if (t.name, t.index) == (s.name, s.index) and abs(t.energy - s.energy) <= 1e-9 * abs(t.energy) \
                    and not t.image_of:
                s = dataclasses.replace(s, image_of=k)
                break
        states.append((u, s))
    return Census(scene, params, states, search, names, time.perf_counter() - t0, found_by, connected)


def _planar(scene, u, values) -> bool:
    return float(scene.problem.eval_measures(jnp.asarray(u), scene.problem.inputs(values))["z_max"]) < PLANAR_TOL


def _flip_stage(scene, params, bases, found, symmetries, options, stability, indices, names, log):
    """The census's flip stage (see :func:`census`, ``flips``): ``(solves, states, found_by)``.

    The guesses come in groups (one ``I``/``O`` pattern at its ``n`` positions, or the half
    flips of one state); each group is searched deflating the states known when the stage
    began (and the group's own finds), so that what a group finds does not depend on the
    groups before it. A find is kept when it is not within ``distinct_tol`` of an image of
    a state kept before. ``names`` (the guess labels) is extended; ``indices`` gets the
    stability index of every flip state whose index was computed, keyed by its position
    in ``found + states``.
    """
    problem = scene.problem
    values = problem.param_values(params)
    n = int(problem.description["n"])
    flip_options = options.replace(shift=FLIP_SHIFT)
    all_inward = [(label, u) for label, u in bases
                  if _planar(scene, u, values) and cell_pattern(scene, u, as_param_dict(values)) == "I" * n]
    solves, states, found_by = [], [], []
    images = [w for u in found for w in orbit(u, symmetries, tol=options.distinct_tol)]

    def search(groups, stage):
        t, n_solves, known, kept = time.perf_counter(), 0, found + states, []
        for guesses in groups:
            names.extend(label for label, _ in guesses)
            result = deflated_search(problem, params, [g for _, g in guesses], known=known,
                                     symmetries=symmetries, options=flip_options)
            solves.extend(result.solves)
            n_solves += result.n_solves
            labels = [guesses[s.guess][0] for s in result.solves if s.new]
            for label, u in zip(labels, result.solutions):
                if min((_rms(u, w) for w in images), default=math.inf) > options.distinct_tol:
                    images.extend(orbit(u, symmetries, tol=options.distinct_tol))
                    states.append(u)
                    found_by.append(f"deflation from {label}")
                    kept.append((label, u))
        if log:
            log(f"{stage}: {sum(len(g) for g in groups)} guesses in {len(groups)} groups, {n_solves} solves, "
                f"{len(kept)} new, {time.perf_counter() - t:.1f} s")
        return kept

    flip_groups = []
    for label, u in all_inward:
        guesses = flip_guesses(scene, u)
        flip_groups += [[(f"{label} {g_label}", g) for g_label, g in guesses[i:i + n]] for i in range(0, len(guesses), n)]
    flipped = search(flip_groups, "cell flips")
    pressed = []
    for k, (label, u) in enumerate(flipped):
        if not (stability and _planar(scene, u, values)):
            continue
        number = len(found) + k
        indices[number] = int(stability_of(scene, (u, values), elements=64).index)
        if indices[number] == 0:
            pressed.append((f"state-{number + 1}", u))
    search([[(f"{label} {g_label}", g) for g_label, g in half_flip_guesses(scene, u)] for label, u in all_inward + pressed],
           "half flips")
    return solves, states, found_by
