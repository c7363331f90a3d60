r"""Solutions at one parameter value reached by continuation from known ones.

Given solutions ``u_1, ..., u_m`` of ``F(u, lam*) = 0`` (for example from a
deflated search, :func:`continuation.deflated_search`), :func:`connected_solutions`
finds the other solutions at ``lam*`` that lie on the branches through them, and
on the branches that cross those at branch points, by continuation alone:

1. every seed ``u_i`` is traced in ``lam`` over ``[lo, hi]`` (both directions from
   ``lam*``, or the one into the interval when ``lam*`` is a bound), with fold
   following and branch-point detection (:func:`continuation.trace`), and a point
   located at ``lam = lam*`` (``user_values``) wherever the branch crosses it;
2. each crossing of ``lam*`` (a located user point, or an end of the branch on the
   bound ``lam*``) is corrected by Newton at ``lam*`` exactly (``max|F| <= tol``) and
   is a solution there; it is *new* when its distance (the RMS norm) to every known
   solution and every image of one under the symmetry group exceeds ``distinct_tol``;
   a known seed met this way lies on a traced branch and is not traced again;
3. at every branch point of a traced branch, up to ``depth`` levels of switching,
   the branches crossing it (:func:`continuation.switch`) are traced in both
   directions the same way. A branch point met again (on the crossing branch, or as
   a symmetry image of one already switched) is switched once; one within
   :data:`BP_SAME_LAM` (relative) in ``lam`` and ``1e-3`` (relative, RMS) in ``u`` of one
   already queued counts as met again (beside a multiple branch point the branches leaving
   it locate the same singular point several times over, ``1e-5`` apart). The two halves of a
   symmetry-breaking pitchfork are images of each other (``g(u0 + h d) = u0 - h d``
   for an element ``g`` of the group, and ``d_lam = 0``): only one is traced.
4. a trace ends where it comes back to a located point it has left (its start, or a
   fold, branch point or crossing of ``lam*`` met at least :data:`CLOSURE_GAP` points
   earlier), or to a symmetry image of one: the branch is closed there (an isola
   through two branch points of its parent, say), or what follows is the image of
   a part already traced, so the rest holds no new solution or branch point. (A branch
   that crosses itself at a branch point is cut at its second passage; the other
   passage is the branch crossing it there, switched at the next level.)

The branches are traced breadth first (every seed, then the branch points they
carry, simple ones before those with a kernel of dimension 2 or more, and so on)
until ``max_branches`` traces have been made. A solution at
``lam*`` on a component of the solution set that no seed's branch tree meets is
not found; the method complements deflation, which finds such components from
guesses but misses solutions far from every guess.

Run the tests with ``pytest tests/test_connected.py``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from .branch import Branch
from .deflation import orbit
from .newton import newton
from .problem import Problem, ProblemError
from .switch import switch
from .trace import ContinuationError, trace

__all__ = ["ConnectedSolution", "ConnectedSearch", "connected_solutions", "CLOSURE_GAP", "BP_SAME_LAM"]

BP_SAME_LAM = 3e-5
"""Relative distance in the parameter within which a branch point (also within ``1e-3`` RMS in
``u``) is one already queued for switching (the repeated locations beside a double branch point
of the 6-bigon ring lie within ``2.4e-5`` of it; two distinct branch points of a ring branch were
seen ``6.2e-5`` apart)."""

CLOSURE_GAP = 3
"""Points a trace must have made since a located point before coming back to it (or to an
image of it) ends the trace: a fold and a branch point located at one place (a pitchfork
seen from its bifurcating side) are not a return."""


@dataclasses.dataclass(frozen=True)
class ConnectedSolution:
    """A solution at ``lam*`` found on a traced branch.

    Attributes:
        u: ``(n,)`` the solution, Newton-corrected at ``lam*``.
        branch: name of the traced branch on which it was met.
        seed: index (from 0) of the seed whose branch tree holds it.
        switches: ``((label, lam), ...)`` the branch points switched at on the way from
            the seed's branch, in order (``(("B1", 0.286),)``: the branch crossing the
            seed's branch at its point ``B1``, at ``lam = 0.286``); ``()``: the seed's own branch.
    """

    u: np.ndarray
    branch: str
    seed: int
    switches: tuple[tuple[str, float], ...]


@dataclasses.dataclass
class ConnectedSearch:
    """The result of :func:`connected_solutions`.

    Attributes:
        solutions: the new solutions at ``lam*``, in the order met.
        branches: every traced (half-)branch, in the order traced.
        switched: ``(branch name, label, lam)`` of every branch point switched at.
        skipped_halves: halves not traced because they are symmetry images of the other.
        truncated: ``max_branches`` was reached before the queue emptied.
        wall_time: seconds.
    """

    solutions: list[ConnectedSolution]
    branches: list[Branch]
    switched: list[tuple[str, str, float]]
    skipped_halves: int
    truncated: bool
    wall_time: float

    def summary(self) -> dict:
        return {"new_solutions": len(self.solutions), "traced_branches": len(self.branches),
                "traced_points": sum(len(b) for b in self.branches), "switched_branch_points": len(self.switched),
                "skipped_symmetric_halves": self.skipped_halves, "truncated": self.truncated,
                "wall_time_s": self.wall_time}


def _rms(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def _specials(branch: Branch, param: str) -> str:
    """``"fold 0.9699, bp 0.2861 (m=2)"``: the folds and branch points of ``branch`` at their ``param`` values."""
    parts = [f"{sp.kind} {float(branch.point(sp.index).params[param]):.6g}"
             + (f" (m={sp.multiplicity})" if sp.kind == "bp" and (sp.multiplicity or 1) > 1 else "")
             for sp in branch.special if sp.kind in ("fold", "bp")]
    ends = [str((sp.info or {}).get("reason")) for sp in branch.special if sp.kind == "end" and
            str((sp.info or {}).get("reason", "")).startswith("closed")]
    return ", ".join(parts + ends) or "no fold or branch point"


def _closure_stop(param: str, symmetries, tol: float, then: Callable | None = None) -> Callable:
    """A :func:`continuation.trace` callback that ends the trace (returns the reason) when a newly
    located point (fold, branch point or user point) lies, in ``param`` to ``1e-5`` (relative)
    and in the RMS norm to ``1e-4`` (relative), on the start point or a located point at least
    :data:`CLOSURE_GAP` rows earlier, or on an image of one under the group; ``then(branch,
    index)`` is called as well (a caller's callback)."""
    marks: list[tuple[int, float, list[np.ndarray], str]] = []  # (row, lam, orbit of u, label)
    seen = 0  # located points of the branch already marked

    def mark(branch, row: int, label: str) -> str | None:
        pt = branch.point(row)
        lam, u = float(pt.params[param]), np.asarray(pt.u)
        scale = max(1.0, float(np.sqrt(np.mean(u * u))))
        for row0, lam0, images, label0 in marks:
            if row - row0 >= CLOSURE_GAP and abs(lam - lam0) <= 1e-5 * max(1.0, abs(lam)) and \
                    min(_rms(u, w) for w in images) <= 1e-4 * scale:
                return f"closed: {label} at {param} = {lam:.10g} is {label0} again or an image of it"
        marks.append((row, lam, orbit(u, symmetries, tol=tol), label))
        return None

    def callback(branch, index):
        nonlocal seen
        if not marks:
            mark(branch, 0, "the start")
        located = [sp for sp in branch.special if sp.kind in ("fold", "bp", "user")]
        verdict = None
        while seen < len(located) and verdict is None:
            sp = located[seen]
            seen += 1
            verdict = mark(branch, sp.index, sp.label)
        other = then(branch, index) if then is not None else None
        return verdict or other

    return callback


def _images_of_each_other(u0, du, symmetries, tol: float) -> bool:
    """Whether ``u0 - h du`` is an image of ``u0 + h du`` (``h`` small) under the group."""
    if not symmetries:
        return False
    h = 1e-3 / max(float(np.sqrt(np.mean(du * du))), 1e-300)
    plus, minus = u0 + h * du, u0 - h * du
    step = 2e-3  # RMS distance between the two probe points
    return any(_rms(w, minus) < 1e-2 * step for w in orbit(plus, symmetries, tol=tol))


def connected_solutions(problem: Problem, param: str, value: float, seeds: Sequence, *, bounds: tuple[float, float],
                        params: dict | None = None, known: Sequence = (), symmetries: Sequence[Callable] = (),
                        depth: int = 1, max_branches: int = 50, newton_tol: float = 1e-10, distinct_tol: float = 1e-6,
                        log: Callable[[str], None] | None = None,
                        on_new: Callable[[ConnectedSolution], None] | None = None, **trace_kwargs) -> ConnectedSearch:
    """Solutions of ``F(u, param = value) = 0`` on the branches through ``seeds`` and their branch points.

    See the module docstring for the method.

    Args:
        problem: the :class:`Problem`.
        param: the continued parameter; ``value`` is ``lam*``.
        seeds: solutions at ``value``, each ``(n,)``; each is traced (unless met on an
            earlier seed's branch) and counts as known.
        bounds: ``(lo, hi)`` with ``lo <= value <= hi``: every trace stays in it.
        params: the other parameter values (``None``: the defaults).
        known: further solutions at ``value`` that are known (not traced).
        symmetries: generators ``g(u) -> u`` of the problem's symmetry group.
        depth: levels of branch-point switching (0: the seeds' branches only).
        max_branches: the largest number of half-branch traces.
        newton_tol: Newton tolerance ``max|F|`` of a crossing's correction at ``value``.
        distinct_tol: RMS distance beyond which a crossing differs from a known solution.
        log: ``log(message)`` after every trace, or ``None``.
        on_new: ``on_new(solution)`` for every new :class:`ConnectedSolution` as it is met, or ``None``.
        trace_kwargs: options of :func:`continuation.trace` (``ds``, ``max_points``, ...).
    """
    lo, hi = (float(b) for b in bounds)
    value = float(value)
    if not lo <= value <= hi or lo == hi:
        raise ProblemError(f"connected_solutions: bounds ({lo:g}, {hi:g}) must satisfy lo <= value = {value:g} <= hi, lo < hi")
    if not isinstance(depth, int) or depth < 0:
        raise ProblemError(f"connected_solutions: depth must be an integer >= 0, got {depth!r}")
    if not isinstance(max_branches, int) or max_branches < 1:
        raise ProblemError(f"connected_solutions: max_branches must be a positive integer, got {max_branches!r}")
    problem.check_param(param)
    symmetries = tuple(symmetries)
    t0 = time.perf_counter()
    values = dict(problem.param_values(params))
    values[param] = value
    user = tuple(trace_kwargs.pop("user_values", ())) + (value,)
    callback = trace_kwargs.pop("callback", None)
    at_value = 1e-9 * max(1.0, abs(value))

    seeds = [np.asarray(u, dtype=np.float64) for u in seeds]
    known_orbits = [orbit(u, symmetries, tol=distinct_tol) for u in list(known) + seeds]
    covered = [False] * len(seeds)  # seed i lies on a branch already traced
    seed_offset = len(known)
    bps_done: list[tuple[float, list[np.ndarray]]] = []
    result = ConnectedSearch([], [], [], 0, False, 0.0)

    def nearest_known(u) -> tuple[int, float]:
        best, where = math.inf, -1
        for k, images in enumerate(known_orbits):
            d = min(_rms(u, w) for w in images)
            if d < best:
                best, where = d, k
        return where, best

    queue: list[tuple] = [("seed", i) for i in range(len(seeds))]

    def process(branch: Branch, path: tuple, level: int):
        """Crossings of ``value`` on ``branch`` and its branch points for the queue; ``path`` is
        ``(seed index, switches)``."""
        result.branches.append(branch)
        rows = sorted({s.index for s in branch.special if s.kind in ("user", "end")} | {0})
        for row in rows:
            pt = branch.point(row)
            if abs(pt.params[param] - value) > at_value:
                continue
            r = newton(problem, pt.u, values, tol=newton_tol, max_iter=20)
            if not bool(r.converged):
                continue
            u = np.asarray(r.u)
            where, dist = nearest_known(u)
            if dist > distinct_tol:
                known_orbits.append(orbit(u, symmetries, tol=distinct_tol))
                result.solutions.append(ConnectedSolution(u, branch.name, path[0], path[1]))
                if on_new:
                    on_new(result.solutions[-1])
            elif seed_offset <= where < seed_offset + len(seeds):
                covered[where - seed_offset] = True
        if level >= depth:
            return
        for sp in branch.specials("bp"):
            pt = branch.point(sp.index)
            lam = float(pt.params[param])
            near = 1e-3 * max(1.0, float(np.sqrt(np.mean(np.asarray(pt.u) ** 2))))
            if any(abs(lam - l0) < BP_SAME_LAM * max(1.0, abs(lam)) and min(_rms(pt.u, w) for w in images) < near
                   for l0, images in bps_done):
                continue
            bps_done.append((lam, orbit(np.asarray(pt.u), symmetries, tol=distinct_tol)))
            queue.append(("bp", branch, sp.label, (path[0], path[1] + ((sp.label, lam),)), level + 1,
                          int(getattr(sp, "multiplicity", 1) or 1)))

    def budget_left() -> bool:
        if len(result.branches) >= max_branches:
            result.truncated = True
            return False
        return True

    def next_item():
        # seeds first, then branch points by level and, within a level, simple ones (kernel
        # of dimension 1) before multiple ones, whose switches are costlier and less certain
        seeds_left = [k for k, q in enumerate(queue) if q[0] == "seed"]
        if seeds_left:
            return queue.pop(seeds_left[0])
        k = min(range(len(queue)), key=lambda j: (queue[j][4], queue[j][5], j))
        return queue.pop(k)

    while queue:
        item = next_item()
        if item[0] == "seed":
            i = item[1]
            if covered[i]:
                continue
            covered[i] = True
            directions = [d for d, inside in ((-1, value > lo), (1, value < hi)) if inside]
            for d in directions:
                if not budget_left():
                    break
                name = f"seed{i + 1}{'-' if d < 0 else '+'}"
                try:
                    b = trace(problem, seeds[i], param, params=values, bounds=(lo, hi), direction=d, name=name,
                              user_values=user, callback=_closure_stop(param, symmetries, distinct_tol, callback),
                              **trace_kwargs)
                except ContinuationError as error:  # a trace that cannot start ends that branch, not the search
                    if log:
                        log(f"{name}: not traced ({error})")
                    continue
                process(b, (i, ()), 0)
                if log:
                    log(f"{name}: {len(b)} points, {b.status}; {_specials(b, param)}; {len(result.solutions)} new so far")
        else:
            _, parent, label, path, level, _ = item
            try:
                starts = switch(parent, label, problem=problem)
            except (ProblemError, np.linalg.LinAlgError) as error:
                if log:
                    log(f"{parent.name} {label}: no switch ({error})")
                continue
            result.switched.append((parent.name, label, float(parent.find(label).params[param])))
            for k, start in enumerate(starts):
                halves = [start, start.reversed()]
                d = np.asarray(start.direction)
                if abs(d[-1]) < 1e-6 * float(np.linalg.norm(d)) and \
                        _images_of_each_other(np.asarray(start.z[:-1]), d[:-1], symmetries, distinct_tol):
                    halves = halves[:1]
                    result.skipped_halves += 1
                for h, half in enumerate(halves):
                    if not budget_left():
                        break
                    name = f"{parent.name}-{label}.{k + 1}{'ab'[h]}"
                    try:
                        b = trace(problem, half, bounds=(lo, hi), name=name, user_values=user,
                                  callback=_closure_stop(param, symmetries, distinct_tol, callback), **trace_kwargs)
                    except ContinuationError as error:
                        if log:
                            log(f"{name}: not traced ({error})")
                        continue
                    process(b, path, level)
                    if log:
                        log(f"{name}: {len(b)} points, {b.status}; {_specials(b, param)}; {len(result.solutions)} new so far")
        if result.truncated:
            break
    result.wall_time = time.perf_counter() - t0
    return result
