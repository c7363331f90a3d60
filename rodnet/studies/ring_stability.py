r"""Stable intervals of the 6-bigon ring's states (paper Fig. SixBigonRingstableAll).

The paper inferred stability from experiments and from the types of the
bifurcations; here it is computed. For a named state (:func:`rodnet.scenes.ring_states.build_state`)
:func:`state_branch` builds it at ``gamma_start``, traces its branch in
``gamma`` downwards to ``lo`` and upwards to ``hi`` (with fold and branch-point
detection), and evaluates the index of the second variation
(:func:`rodnet.stability.stability_index`) every ``stability_every`` points and
on both sides of every special point. The index only changes where ``F_u`` is
singular, so a change of index between two evaluated points that bracket a
located special point happens *at* that point.

:func:`stable_intervals` turns a branch into the ``gamma``-intervals of index 0
along the branch (in branch order), each end named by the special point that
bounds it -- ``"fold 18.07"`` -- or, where the index changed between two
evaluated points with no located special point between them, by the bracket
(``width > 0``: then the change is not resolved and the interval is reported
with its uncertainty).

The interval that matters for a state is the one containing its start point
(:func:`state_interval`): the branch traced down from ``gamma_start`` and the
one traced up share it. T2 and T3 are one state each across supercritical
pitchforks (the paper's naming): their upward leg stops at the pitchfork and is
followed onto the stable branch leaving it (:func:`stable_successor`, legs
``up2``, ``up3``), whose stable run continues the interval.

The computed intervals are printed by ``benchmarks/ring_stability.py``; T2's is in
docs/findings/ring-stability.md.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time

import numpy as np

import continuation as C
from continuation.store import list_branches, load, save_branch
from rodnet.scenes.ring import ring
from rodnet.scenes.ring_states import build_state
from rodnet.stability import stability_index
from rodnet.study import DEFAULT_OPTIONS

__all__ = ["RING_ELEMENTS", "PAPER_STABLE", "Bound", "Interval", "state_branch", "stable_intervals", "state_interval"]

RING_ELEMENTS = (32, 64)
"""Stability resolutions (elements per strip, Richardson pair) for the 6-ring at w/t = 8.

The strips are stiff in bending (``a`` large), so the discrete eigenvalues' ``O(h^2)``
error is large: on IOIOIO at 19.063 deg the lowest raw eigenvalue is -0.479, -0.092,
-0.0027, +0.0067 at 16, 32, 64, 128 elements. The (16, 32) pair put the index on the
wrong side of a branch point by up to 0.5 deg (IIIIIO at 124.13, IOIOOI at 104.43);
(32, 64) agreed with the located points at every check, and (64, 128) puts the zero of
the lowest eigenvalue of IOIOIO at 19.0466 deg, on its branch point.
"""

PAPER_STABLE = {  # state: stable gamma intervals (deg) printed in Fig. SixBigonRingstableAll
    "IIIIII": [(0.0, 180.0)],
    "three-loop": [(48.46, 180.0)],
    "IIIIIO": [(16.0, 98.78), (124.16, 180.0)],
    "IIIIIO_1,2": [(98.21, 124.16)],
    "IOIIIO": [(22.73, 180.0)],
    "ISIIIO": [(53.11, 180.0)],
    "IIOIIO": [(13.35, 180.0)],
    "IOIOIO": [(18.07, 180.0)],
    "IOIOOI": [(104.4, 180.0)],
    "IOOIOO": [(33.8, 180.0)],
    "T2": [(10.8, 180.0)],
    "T3": [(0.0017, 180.0)],
}


@dataclasses.dataclass(frozen=True)
class Bound:
    """One end of a stable interval.

    Attributes:
        gamma: the end (rad): the located special point's ``gamma``, or the middle of
            the bracket when none was located inside it.
        width: ``0`` when a located point lies between the evaluated points where the
            index changed; the distance it was moved to the located point otherwise
            (see :func:`_bound`); the bracket's width for ``"bracket"`` (rad).
        what: ``"fold"``, ``"bp"`` (with its multiplicity, ``"bp x2"``), ``"end"`` (the
            branch reached its bound or stopped) or ``"bracket"``.
        label: the special point's label (``""`` for ``"end"``/``"bracket"``).
        index_beyond: the index on the far side (``-1`` at an end of the branch).
    """

    gamma: float
    width: float
    what: str
    label: str = ""
    index_beyond: int = -1

    @property
    def gamma_deg(self) -> float:
        return math.degrees(self.gamma)

    def _deg_text(self) -> str:
        text = f"{self.gamma_deg:.4f}"
        return text[1:] if text == "-0.0000" else text  # an end at gamma = 0 reached from above

    def text(self) -> str:
        if self.what == "bracket":
            return f"{self._deg_text()}+-{math.degrees(self.width) / 2:.2g} (bracket)"
        if self.what == "end":
            return f"{self._deg_text()} (end)"
        moved = f", index seen {math.degrees(self.width):.2g} deg off" if self.width > 0 else ""
        return f"{self._deg_text()} ({self.what} {self.label}{moved})"


@dataclasses.dataclass(frozen=True)
class Interval:
    """A stretch of a branch with index 0 between point indices ``first..last``."""

    lower: Bound
    upper: Bound
    first: int
    last: int

    def contains_point(self, i: int) -> bool:
        return self.first <= i <= self.last

    def deg(self) -> tuple[float, float]:
        return (self.lower.gamma_deg, self.upper.gamma_deg)


def _what(sp) -> str:
    return sp.kind if not (sp.kind == "bp" and sp.multiplicity > 1) else f"bp x{sp.multiplicity}"


def _bound(branch, known: list[int], k_in: int, k_out: int | None) -> Bound:
    """The end of a stable run between the evaluated points ``known[k_in]`` (index 0) and
    ``known[k_out]`` (index > 0; ``None``: the run reaches the end of the branch).

    The index can only change where ``F_u`` is singular (a Jacobi field), so the change
    is put at a located fold or branch point: one between the two evaluated points;
    failing that, one with multiplicity equal to the change between the evaluated
    points just outside them -- next to a zero eigenvalue the discrete index
    (:mod:`rodnet.stability`, ``O(h^2)`` eigenvalues) can fall on the wrong side of
    the exact singular point, by a few hundredths of a degree on the ring's stiff
    strips; ``Bound.width`` then records the distance by which it was moved. With no
    such point the bracket itself is returned (``what = "bracket"``).
    """
    g = np.asarray(branch.params[branch.param])
    i_in = known[k_in]
    if k_out is None:
        # a branch stopped just past its k-th fold or branch point (options max_folds, max_bps)
        # ends there as a state: a pair that rejoins its parent at a pitchfork exists up to it
        end = branch.special[-1] if branch.special else None
        reason = (end.info or {}).get("reason", "") if end is not None and end.kind == "end" else ""
        kind = {"max_folds": "fold", "max_bps": "bp"}.get(reason)
        last = [sp for sp in branch.special if sp.kind == kind] if kind else []
        if last:
            return Bound(float(last[-1].params[branch.param]), 0.0, _what(last[-1]), last[-1].label)
        return Bound(float(g[i_in]), 0.0, "end")
    i_out = known[k_out]
    stab = np.asarray(branch.stability)
    change = abs(int(stab[i_out]) - int(stab[i_in]))
    lo, hi = sorted((i_in, i_out))
    specials = [sp for sp in branch.special if sp.kind in ("fold", "bp")]
    inside = [sp for sp in specials if lo <= sp.index <= hi]
    idx = int(stab[i_out])
    if inside:
        # several special points in one bracket: the index is 0 up to the first of them
        # seen from the stable side -- the one where it leaves 0
        sp = min(inside, key=lambda s: abs(s.index - i_in))
        return Bound(float(sp.params[branch.param]), 0.0, _what(sp), sp.label, idx)
    step = 1 if k_out > k_in else -1
    outer_in = known[k_in - step] if 0 <= k_in - step < len(known) else i_in
    outer_out = known[k_out + step] if 0 <= k_out + step < len(known) else i_out
    wlo, whi = sorted((outer_in, outer_out))
    near = [sp for sp in specials if wlo <= sp.index <= whi and sp.multiplicity == change]
    mid = 0.5 * float(g[i_in] + g[i_out])
    if near:
        sp = min(near, key=lambda s: abs(float(s.params[branch.param]) - mid))
        gs = float(sp.params[branch.param])
        moved = max(0.0, min(abs(gs - g[i_in]), abs(gs - g[i_out]))) if not (lo <= sp.index <= hi) else 0.0
        return Bound(gs, float(moved), _what(sp), sp.label, idx)
    return Bound(mid, abs(float(g[i_out] - g[i_in])), "bracket", "", idx)


def stable_intervals(branch) -> list[Interval]:
    """The runs of index 0 along ``branch`` (branch order), with their bounds.

    Only points whose index was evaluated (``stability >= 0``) count, and not the rows
    of located folds and branch points themselves: there the second variation has a
    zero eigenvalue and its discrete count says nothing.
    """
    stab = np.asarray(branch.stability)
    singular = {sp.index for sp in branch.special if sp.kind in ("fold", "bp")}
    known = [i for i in range(len(branch)) if stab[i] >= 0 and i not in singular]
    out: list[Interval] = []
    k = 0
    while k < len(known):
        if stab[known[k]] != 0:
            k += 1
            continue
        start = k
        while k + 1 < len(known) and stab[known[k + 1]] == 0:
            k += 1
        lower = _bound(branch, known, start, start - 1) if start > 0 else Bound(
            float(branch.params[branch.param][known[start]]), 0.0, "end")
        upper = _bound(branch, known, k, k + 1 if k + 1 < len(known) else None)
        out.append(Interval(lower, upper, known[start], known[k]))
        k += 1
    return out


def state_branch(name: str, *, gamma_start_deg: float, lo_deg: float, hi_deg: float, w_over_t: float = 8.0,
                 segments: int = 2, steps: int = 8, stability_every: int = 8, elements: tuple = RING_ELEMENTS,
                 options: dict | None = None, log=None, done: dict | None = None, on_leg=None) -> dict:
    """Build state ``name`` at ``gamma_start_deg`` and trace it down to ``lo_deg`` and up to
    ``hi_deg`` with the stability index.

    ``done``: legs already traced (``{leg: Branch}``, e.g. loaded from a file), used as they
    are; the state is built only when ``down`` or ``up`` is missing. ``on_leg(leg, branch)``
    is called as soon as each new leg is traced (to store it).

    Returns ``{"name", "down", "up", "up2", ..., "u0", "seconds": {"build", "down", "up", ...}}``;
    ``down``/``up`` are :class:`continuation.Branch` (``None`` where the start is
    already at that bound). A state in :data:`FOLLOW_STABLE` is the same state past the
    supercritical pitchforks where its upward leg ends: ``up2`` (``up3``, ...) is the stable
    branch leaving each of them upwards (:func:`stable_successor`), traced to ``hi_deg``.
    """
    scene = ring(6, w_over_t, segments=segments, steps=steps)
    g0, lo, hi = (math.radians(v) for v in (gamma_start_deg, lo_deg, hi_deg))
    done = dict(done or {})
    first = [(leg, bounds, direction) for leg, bounds, direction in (("down", (lo, g0), -1), ("up", (g0, hi), 1))
             if bounds[0] < bounds[1]]
    t0 = time.perf_counter()
    u0 = None
    if any(leg not in done for leg, *_ in first):
        u0 = build_state(6, BUILT_AS.get(name, name), g0, w_over_t=w_over_t, segments=segments, steps=steps)
    seconds = {"build": time.perf_counter() - t0}
    hook = stability_index(scene, elements=elements)
    opts = {**DEFAULT_OPTIONS, "max_points": 400, **(options or {})}
    # downwards a state ends at the fold where it is born: the way back is another state
    params = scene.problem.param_values({"gamma": g0, "w_over_t": w_over_t})
    out = {"name": name, "u0": u0, "seconds": seconds, **{leg: None for leg in LEGS}, **done}
    for leg, bounds, direction in first:
        if leg in done:
            continue
        t0 = time.perf_counter()
        out[leg] = C.trace(scene.problem, np.asarray(u0), "gamma", params=params, bounds=bounds,
                           direction=direction, name=f"{name}-{leg}", stability=hook,
                           stability_every=stability_every,
                           **{"max_folds": 1 if leg == "down" else 0, **opts, **LEG_LIMITS.get(name, {}).get(leg, {})})
        seconds[leg] = time.perf_counter() - t0
        if on_leg:
            on_leg(leg, out[leg])
        if log:
            log(f"{name} {leg}: {len(out[leg])} points, {out[leg].status}, {seconds[leg]:.0f} s")
    follow = FOLLOW_STABLE.get(name, 0)
    for k in range(follow):
        prev, leg = out[LEGS[k + 1]], LEGS[k + 2]
        if prev is None or leg in done:
            continue
        t0 = time.perf_counter()
        out[leg] = stable_successor(scene, prev, hook, hi, name=f"{name}-{leg}", stability_every=stability_every,
                                    options={**opts, "max_bps": 1 if k + 1 < follow else opts.get("max_bps", 0)})
        seconds[leg] = time.perf_counter() - t0
        if on_leg:
            on_leg(leg, out[leg])
        if log:
            log(f"{name} {leg}: {len(out[leg])} points, {out[leg].status}, {seconds[leg]:.0f} s")
    return out


def state_interval(result: dict) -> tuple[Bound | None, Bound | None]:
    """The stable interval through the start point of :func:`state_branch`'s ``result``:
    ``(lower, upper)`` bounds, ``None`` for a side where the start point is unstable.

    The lower bound is the far end of the ``down`` run (traced downwards); the upper bound
    that of the last upward piece of :func:`interval_pieces` (``up`` or a followed leg)."""
    pieces = interval_pieces(result)
    lower = next((iv.upper for leg, iv in pieces if leg == "down"), None)
    upper = next((iv.upper for leg, iv in reversed(pieces) if leg != "down"), None)
    return lower, upper


def interval_pieces(result: dict) -> list[tuple[str, Interval]]:
    """The pieces ``(leg, run)`` of the stable interval through the start of :func:`state_branch`'s
    ``result``, in the order of :data:`LEGS`: the runs of ``down`` and ``up`` through the
    start, then, while the last piece ends at a branch point, the first run of the next
    followed leg (:func:`_first_run`): a state followed through a supercritical pitchfork
    goes on along the stable branch leaving it upwards."""
    pieces = []
    for leg in ("down", "up"):
        br = result.get(leg)
        if br is not None:
            pieces += [(leg, iv) for iv in stable_intervals(br) if iv.contains_point(0)]
    last = next((iv for leg, iv in reversed(pieces) if leg == "up"), None)
    for leg in LEGS[2:]:
        nxt = result.get(leg)
        if nxt is None or last is None or not last.upper.what.startswith("bp"):
            break
        last = _first_run(nxt)
        if last is None:
            break
        pieces.append((leg, last))
    return pieces


STATE_RANGES = {  # state: (gamma_start, lo, hi) in deg -- the start inside the paper's stable interval
    "IIIIII": (30.0, 1.0, 180.0),
    "three-loop": (60.0, 40.0, 180.0),
    "IIIIIO": (60.0, 10.0, 180.0),
    "IIIIIO_1,2": (110.0, 90.0, 180.0),
    "IOIIIO": (60.0, 15.0, 180.0),
    "ISIIIO": (90.0, 40.0, 180.0),
    "IIOIIO": (60.0, 8.0, 180.0),
    "IOIOIO": (60.0, 12.0, 180.0),
    "IOIOOI": (130.0, 90.0, 180.0),
    "IOOIOO": (90.0, 25.0, 180.0),
    "T2": (60.0, 5.0, 180.0),
    "T3": (30.0, 0.0, 180.0),
}
"""Where :func:`six_ring_states` starts each of the twelve states and how far it traces them."""

BUILT_AS = {"IIIIIO_1,2": "IIIIIO_1"}
"""The name :func:`rodnet.scenes.ring_states.build_state` builds for a study state: the mirror pair
``IIIIIO_1,2`` shares one curve in (gamma, epsilon) and one stability, so one half is traced."""

LEG_LIMITS = {"IIIIIO_1,2": {"up": {"max_bps": 1}}, "T2": {"up": {"max_bps": 1}}, "T3": {"up": {"max_bps": 1}}}
"""Extra trace options per state and leg: the pair ``IIIIIO_1,2`` rejoins ``IIIIIO`` at the
supercritical branch point (124.13 deg at w/t = 8), which is also its turning point in gamma;
past it the trace would run back down along the mirror half, so the upward leg ends there."""


FOLLOW_STABLE = {"T2": 1, "T3": 2}
"""State: through how many supercritical pitchforks its upward leg is followed (legs ``up2``,
``up3``). The paper names each of T2 and T3 one state across pitchforks where a stable pair
merges into a stable branch or a stable branch splits into stable pairs: T2's mirror pair
(built at 60 deg) rejoins planar ``IIIIOO`` at pitchfork 5 (77.89 deg at w/t = 8); T3's
``C_2``-symmetric branch (built at 30 deg) splits at pitchfork 6 (46.58 deg) and each pair
rejoins planar ``IIIOOO`` at pitchfork 7 (83.14 deg). The legs before the last stop at their
branch point (:data:`LEG_LIMITS`)."""

LEGS = ("down", "up", "up2", "up3")
"""The legs of a :func:`state_branch` result, in the order they are stored and drawn."""


def _first_run(branch):
    """The stable run a followed leg's interval continues into: its first run, provided every
    evaluated point before it (past the start row, the branch point itself) lies within
    :data:`JOIN_WINDOW` of the start -- there the discrete index is ambiguous."""
    stab = np.asarray(branch.stability)
    g = np.asarray(branch.params[branch.param])
    runs = stable_intervals(branch)
    if not runs:
        return None
    before = [i for i in range(1, runs[0].first) if stab[i] >= 0]
    return runs[0] if all(abs(g[i] - g[0]) <= JOIN_WINDOW for i in before) else None


JOIN_WINDOW = math.radians(0.05)
"""How far (rad) from the branch point a followed leg may still show index 1 and join. The
index at :data:`RING_ELEMENTS` is ambiguous next to a pitchfork: on T3's pair leaving pitchfork 6
(46.5826 deg) it reads 1 for the first 7 points, up to 0.003 deg away, and 0 beyond."""


def stable_successor(scene, branch, hook, hi: float, *, name: str, stability_every: int, options: dict):
    """The branch that leaves ``branch``'s last branch point upwards in ``gamma`` with index 0,
    traced to ``hi`` (rad) with the stability hook; :class:`continuation.ContinuationError` if
    none does.

    At a supercritical pitchfork stability passes from the branch that loses it to the one
    that gains it. Each half of each direction from :func:`continuation.switch` is probed by a short trace (:data:`PROBE_POINTS`) with the index at every
    point; the first half whose probe ends above the branch point with index 0 is traced.
    """
    bps = branch.specials("bp")
    if not bps:
        raise C.ContinuationError(f"{branch.name} ended without a branch point to follow ({branch.status})")
    sp = bps[-1]
    g_bp = float(sp.params[branch.param])
    seen = []
    for start in C.switch(branch, sp.label, problem=scene.problem):
        for half in (start, start.reversed()):
            # a pair born at a supercritical pitchfork leaves it with d gamma / ds = 0 (it turns
            # there), so a half is judged by where its probe goes, not by its first tangent
            probe = C.trace(scene.problem, half, bounds=(g_bp - math.radians(1.0), hi), name=f"{name}-probe",
                            stability=hook, stability_every=1, detect_bps=False,
                            **{**options, "max_points": PROBE_POINTS, "max_bps": 0})
            rise = float(probe.params[branch.param][-1]) - g_bp
            seen.append((round(math.degrees(rise), 6), int(probe.stability[-1])))
            if rise > 0.0 and probe.stability[-1] == 0:
                return C.trace(scene.problem, half, bounds=(g_bp - math.radians(1.0), hi), name=name, stability=hook,
                               stability_every=stability_every, **{**options, "max_folds": 0})
    raise C.ContinuationError(f"no stable branch leaves {branch.name}'s branch point {sp.label} "
                              f"({math.degrees(g_bp):.4f} deg) upwards: the halves' probes (rise in deg, index) "
                              f"{seen}")


PROBE_POINTS = 12
"""Points of each probe trace in :func:`stable_successor` (the index at the last one decides)."""


def six_ring_states(names=tuple(STATE_RANGES), *, path=None, log=None, **kwargs) -> dict[str, dict]:
    """:func:`state_branch` for each of ``names`` over :data:`STATE_RANGES`, keyed by name.

    With ``path`` (HDF5) each state's legs are stored as ``<name>-down``, ``<name>-up``
    (``<name>-up2``, ...) as soon as each is traced, and legs already in the file are
    loaded instead of recomputed (an interrupted run resumes from its last stored leg).
    """
    out = {}
    stored = set(list_branches(path)) if path is not None and os.path.exists(path) else set()
    for name in names:
        start, lo, hi = STATE_RANGES[name]
        legs = {leg: f"{name}-{leg}" for leg in LEGS[:2 + FOLLOW_STABLE.get(name, 0)]}
        done = {leg: load(path, key) for leg, key in legs.items() if key in stored}
        if len(done) == len(legs):
            out[name] = {"name": name, "u0": None, "seconds": {}, **{leg: None for leg in LEGS}, **done}
            if log:
                log(f"{name}: loaded from {path}")
            continue

        def save(leg, branch, legs=legs):
            if path is not None:
                save_branch(branch, path, legs[leg], force=True)

        out[name] = state_branch(name, gamma_start_deg=start, lo_deg=lo, hi_deg=hi, log=log, done=done,
                                 on_leg=save, **kwargs)
    return out


def interval_table(results: dict[str, dict]) -> list[dict]:
    """One row per state: the computed stable runs of both legs (deg, with their bounding
    points) beside the paper's intervals."""
    rows = []
    for name, res in results.items():
        runs = []
        pieces = interval_pieces(res)
        for leg in LEGS:
            br = res.get(leg)
            if br is None:
                continue
            g = np.degrees(np.asarray(br.params["gamma"]))
            upward = leg != "down"
            for iv in stable_intervals(br):
                seg = g[iv.first : iv.last + 1]
                runs.append({"leg": leg, "lower": iv.lower if upward else iv.upper,
                             "upper": iv.upper if upward else iv.lower,
                             "min": float(seg.min()), "max": float(seg.max()),
                             # a piece of the interval through the start (on a followed leg: joined to it)
                             "contains_start": (leg, iv) in pieces})
        rows.append({"state": name, "runs": runs, "paper": PAPER_STABLE.get(name, [])})
    return rows


def format_intervals(results: dict[str, dict]) -> str:
    """A printed table: per state, the computed stable interval through its start (each end
    named by its located point), the paper's interval, and further stable runs."""
    lines = [f"{'state':<11} {'computed stable interval through the start (deg)':<64} {'paper (deg)':<26} other stable runs"]
    rows = {r["state"]: r for r in interval_table(results)}
    for name, res in results.items():
        lower, upper = state_interval(res)
        text = f"[{lower.text() if lower else '-'}, {upper.text() if upper else '-'}]"
        paper = " U ".join(f"[{a:g}, {b:g}]" for a, b in PAPER_STABLE.get(name, []))
        others = [f"[{r['lower'].text()}, {r['upper'].text()}] ({r['leg']})" for r in rows[name]["runs"]
                  if not r["contains_start"]]
        lines.append(f"{name:<11} {text:<64} {paper:<26} {'; '.join(others)}")
    return "\n".join(lines)
