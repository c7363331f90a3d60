"""Pseudo-arclength continuation with detection and location of special points.

Given an accepted point ``z_a`` with unit tangent ``t_a``, a step ``ds`` predicts
``z_a + ds t_a`` and corrects on the hyperplane ``t_a . (z - z_pred) = 0``
(see :mod:`continuation.kernels`). A step is rejected, and retried with
``ds * shrink``, when the corrector fails or the tangent turns by more than
``max_turn``; after an easy step ``ds`` grows by ``growth``.

The points are evaluated, the test functions read and the special points located by
:mod:`continuation.detect`; this module holds the public API (:func:`trace`,
:func:`continue_branch`, :class:`BranchStart`) and the loop that steps along a branch,
records every point and special point and streams them to a file.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .branch import Branch, Point, SpecialPoint
from .detect import State, Tracer, state_from_arrays, state_to_arrays
from .nullspace import kernel_at
from .options import ContinuationOptions
from .problem import Problem, ProblemError
from .store import BranchWriter

__all__ = ["BranchStart", "trace", "continue_branch", "ContinuationError"]


#: largest and smallest offsets in the continued parameter at which the stability index is
#: evaluated on either side of a special point (``info["stability_sides"]``)
SIDE_MAX = 1e-3
SIDE_MIN = 2e-6
#: below this ratio of the two smallest singular values of F_u a simple point's mode is marked uncertain
UNCERTAIN_KERNEL_RATIO = 10.0


class ContinuationError(RuntimeError):
    """A continuation that cannot start (e.g. the start point does not converge)."""


@dataclasses.dataclass(frozen=True)
class BranchStart:
    """A start point and direction for a new branch.

    Attributes:
        z: ``(n+1,)`` point ``(u, lam)`` on (or at the junction of) the branch.
        direction: ``(n+1,)`` unit direction of the first step.
        param: the continued parameter.
        params: values of all parameters (the continued one is ``z[-1]``).
        parent, parent_point: name of the branch it came from and the row there.
        label: label of the special point it came from (e.g. ``"B1"``).
        on_branch: whether ``z`` already solves ``F = 0`` (so it is recorded as
            the first point) — true for switch points.
        info: extra data (e.g. the reduced-equation solution that gave the direction).
    """

    z: np.ndarray
    direction: np.ndarray
    param: str
    params: dict
    parent: str | None = None
    parent_point: int = -1
    label: str = ""
    on_branch: bool = True
    info: dict = dataclasses.field(default_factory=dict)

    def reversed(self) -> "BranchStart":
        return dataclasses.replace(self, direction=-np.asarray(self.direction))


def _params_of(problem: Problem, param: str, pfixed: dict, z: np.ndarray) -> dict[str, float]:
    values = dict(pfixed)
    values[param] = float(z[-1])
    for i, name in enumerate(problem.free_params):
        values[name] = float(z[problem.n_unknowns - len(problem.free_params) + i])
    return {k: float(values[k]) for k in problem.params}


def _tests_of(tr: Tracer, s: State, next_ds: float) -> dict[str, float]:
    lam = s.eigs
    nearest = float(lam[0].real) if lam.size and np.isfinite(lam[0]) else float("nan")
    neg, pos = tr.counts(s, tr.window(s, s)) if tr.with_eigs else (-1, -1)
    return {
        "fold": float(s.t[-1]),
        "det_sign": s.det_sign,
        "log_abs_det": s.log_abs_det,
        "eig_nearest": nearest,
        "eig_neg": float(neg),
        "eig_pos": float(pos),
        "next_ds": float(next_ds),
    }


def trace(
    problem: Problem,
    start,
    param: str | None = None,
    *,
    params: dict | None = None,
    bounds: tuple[float, float] | None = None,
    direction: int = 1,
    options: ContinuationOptions | None = None,
    callback: Callable[[Branch, int], Any] | None = None,
    writer=None,
    path=None,
    force: bool = False,
    name: str | None = None,
    stability: Callable[[np.ndarray, dict], int] | None = None,
    data: dict | None = None,
    stability_every: int = 1,
    **option_changes,
) -> Branch:
    """Trace a branch of ``F(u, p) = 0`` in the parameter ``param``.

    Args:
        problem: the :class:`Problem`.
        start: an initial guess ``u0`` of shape ``(n,)`` (first corrected by
            Newton at ``lam = params[param]``), or a :class:`BranchStart`
            (e.g. from :func:`continuation.switch`).
        param: the continued parameter (taken from ``start`` when it is a BranchStart).
        params: values of the parameters (defaults: ``problem.params``).
        bounds: ``(lo, hi)`` for the continued parameter; the branch ends
            exactly on a bound with an ``end`` point.
        direction: ``+1`` or ``-1``, sign of the first step in ``lam``
            (ignored for a BranchStart, which carries its direction).
        options: :class:`ContinuationOptions`; keyword arguments override fields.
        callback: ``callback(branch, index)`` after every accepted point. A
            truthy return value ends the branch there (a string is kept as the
            reason, else ``"callback"``): the points already accepted by then
            (at most two more: a point is written once its successor is known)
            are written, the last one becomes an ``end`` point with
            ``info["reason"]``, and the status is ``"complete"`` -- a stopping
            rule of the caller's, not a failure.
        writer: an object with ``append(point)``, ``add_special(sp)``,
            ``set_status(s)`` (e.g. :class:`continuation.store.BranchWriter`),
            called as the branch grows so a killed run keeps what it had.
        path: an HDF5 file to stream the branch into as ``/branches/<name>``
            (with its options, so :func:`continue_branch` can resume it);
            an existing branch of that name is refused unless ``force``.
        name: branch name (required with ``path``).
        stability: optional ``stability(u, params) -> int`` (number of unstable
            directions, ``-1`` unknown) evaluated at every ``stability_every``-th
            point, at every special point and at the points on both sides of
            each one (so a change of stability is bracketed by its special
            point); other points store ``-1``.
        stability_every: ``k >= 1`` (see ``stability``).
        data: values of the problem's ``data`` arrays for this branch (stored
            with the branch options so a resume uses the same).

    Returns:
        The :class:`Branch`, whose ``status`` is ``"complete"`` or ``"failed: <why>"``.
    """
    options = (options or ContinuationOptions()).replace(**option_changes) if option_changes else (options or ContinuationOptions())
    if isinstance(start, BranchStart):
        param = start.param
        values = problem.param_values({k: v for k, v in start.params.items() if k in problem.params})
        problem.check_param(param)
    else:
        if param is None:
            raise ProblemError("trace needs the name of the continued parameter")
        problem.check_param(param)
        values = problem.param_values(params)
        if direction not in (1, -1):
            raise ProblemError(f"direction must be +1 or -1, got {direction!r}")
    for ev in options.events:
        if ev not in problem.measures:
            raise ProblemError(f"event measure {ev!r} is not a measure of this problem; measures: {', '.join(problem.measures)}")
    lo, hi = bounds if bounds is not None else (-math.inf, math.inf)
    if not (lo < hi) or math.isnan(lo) or math.isnan(hi):
        raise ProblemError(f"bounds must satisfy lo < hi, got {bounds!r}")
    stability = _every(stability, stability_every)

    tr = Tracer(problem, param, values, options, data)
    stored_data = {k: np.asarray(v, dtype=np.float64).tolist() for k, v in (data or {}).items()}
    branch = Branch(
        param,
        tuple(problem.params),
        tuple(problem.measures),
        problem.n_unknowns,
        name=name,
        description=problem.description,
        units=problem.units,
        options={**options.to_dict(), "bounds": [lo, hi], **({"data": stored_data} if stored_data else {})},
        parent=start.parent if isinstance(start, BranchStart) else None,
        parent_point=start.parent_point if isinstance(start, BranchStart) else -1,
        problem=problem,
    )

    if path is not None:
        if writer is not None:
            raise ProblemError("give either path or writer, not both")
        if not name:
            raise ProblemError("streaming a branch to a file needs a branch name")
        writer = BranchWriter(path, name, branch, force=force)
        try:
            return _start_and_run(tr, branch, problem, start, values, param, direction, options, (lo, hi),
                                  callback, writer, stability)
        except ContinuationError as error:
            # the file says why the branch has no points, and is not left "running"
            writer.set_status(f"failed: {error}")
            raise
        finally:
            writer.close()
    return _start_and_run(tr, branch, problem, start, values, param, direction, options, (lo, hi),
                          callback, writer, stability)


def _start_and_run(tr, branch, problem, start, values, param, direction, options, bounds, callback, writer,
                   stability) -> Branch:
    n = problem.n_unknowns
    if isinstance(start, BranchStart):
        z0 = np.asarray(start.z, dtype=np.float64)
        d = np.asarray(start.direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        first = tr.evaluate(z0, d, d, max_iter=50)
        if first is None:
            raise ContinuationError("the start point of the branch did not converge")
        if start.on_branch:
            # z0 is the located branch point; [F_z; d^T] is singular there (its kernel holds the
            # parent's tangent), so Newton would drift along the parent branch: keep z0 itself.
            first.z = z0
        # At a branch point B is singular; orient the first step by the given direction.
        first.t = d
        skip_first_detection = True
    else:
        u0 = np.asarray(start, dtype=np.float64)
        if u0.shape != (n,):
            raise ProblemError(f"start has shape {u0.shape}, the problem has {n} unknowns")
        # Newton at fixed lam is the corrector with the hyperplane lam = lam0 (one compiled kernel)
        e_lam = np.zeros(n + 1)
        e_lam[-1] = 1.0
        z_start = np.concatenate([u0, [values[param]]])
        first = tr.evaluate(z_start, e_lam, float(direction) * e_lam, max_iter=50)
        if first is None:
            raise ContinuationError(
                f"Newton did not converge at the start ({param}={values[param]:.6g}): "
                f"max|F| = {tr.residual_norm(z_start):.3e} at the initial guess"
            )
        # re-analyse bordered by its own tangent, as every later point is (eigenvalue counts compare)
        again = tr.evaluate(first.z, first.t, first.t)
        if again is not None:
            again.z = first.z  # the point itself stays exactly on lam = lam0
            first = again
        skip_first_detection = False
    return _run(tr, branch, first, options.ds, bounds, callback, writer, stability, skip_first_detection)


def _every(stability, every):
    """``stability`` tagged with its spacing ``every`` (checked), or ``None``."""
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise ProblemError(f"stability_every must be a positive integer, got {every!r}")
    if stability is None:
        return None
    return (stability, every)


def continue_branch(problem: Problem, branch: Branch, *, writer=None, callback=None, stability=None,
                    stability_every: int = 1, checkpoint: dict | None = None, **option_changes) -> Branch:
    """Continue an interrupted ``branch`` (``status == "running"``) from its file's checkpoint.

    A streamed branch carries, with each accepted point it writes, a checkpoint
    of the loop (see :func:`trace`): the full analysed state of that point
    (tangent, determinant, the eigen- and singular blocks that warm-start the
    next point), the step to try next and the test decisions already taken.
    Continuing from it repeats exactly what the uninterrupted run did next, so
    the resumed branch has the same points, special points and labels.
    ``checkpoint`` defaults to ``writer.checkpoint`` (set by
    :func:`continuation.store.open_for_resume`, which also trims ``branch`` to
    the rows the checkpoint covers). Without one (a file written before
    checkpoints existed) the last stored point is corrected and analysed again
    and the run goes on from there (test decisions at that point may differ).

    Points are appended to ``branch`` (and ``writer``).
    """
    if len(branch) == 0:
        raise ContinuationError(f"branch {branch.name!r} has no points to resume from")
    if checkpoint is None:
        checkpoint = getattr(writer, "checkpoint", None)
    opts = dict(branch.options)
    bounds = tuple(opts.pop("bounds", (-math.inf, math.inf)))
    data = opts.pop("data", None)
    opts["events"] = tuple(opts.get("events", ()))
    options = ContinuationOptions(**{k: v for k, v in opts.items() if k in {f.name for f in dataclasses.fields(ContinuationOptions)}})
    if option_changes:
        options = options.replace(**option_changes)
    last = branch.point(len(branch) - 1)
    tr = Tracer(problem, branch.param, dict(last.params), options, data)
    branch.problem = problem
    stability = _every(stability, stability_every)
    if checkpoint is not None:
        values = checkpoint["values"]
        if int(values["n_points"]) != len(branch):
            raise ContinuationError(
                f"branch {branch.name!r}: its checkpoint covers {values['n_points']} points but {len(branch)} are loaded")
        state = state_from_arrays(checkpoint["arrays"], problem.measures)
        if state.z.shape != (problem.n_unknowns + 1,):
            raise ContinuationError(f"branch {branch.name!r}: its checkpoint does not fit this problem")
        return _run(tr, branch, state, float(values["ds"]), bounds, callback, writer, stability,
                    skip_first_detection=bool(values["skip_first_detection"]), append_first=False,
                    resumed=_Resumed(dip=bool(values["dip"]), checks_done=bool(values["checks_done"]),
                                     stab_next=bool(values["stab_next"])))
    z = np.concatenate([last.u, [last.params[branch.param]]])
    state = tr.evaluate(z, np.asarray(last.tangent), np.asarray(last.tangent))
    if state is None:
        raise ContinuationError(f"the last stored point of branch {branch.name!r} no longer solves the problem")
    state.t = np.asarray(last.tangent)
    ds = float(last.tests.get("next_ds", options.ds))
    return _run(tr, branch, state, ds, bounds, callback, writer, stability, skip_first_detection=False, append_first=False)


@dataclasses.dataclass(frozen=True)
class _Resumed:
    """Loop flags restored from a checkpoint (see :func:`_run`)."""

    dip: bool  # the dip search between the checkpointed point and its successor was run
    checks_done: bool  # the loop's end checks were already made with this point current
    stab_next: bool  # the next recorded point gets its stability evaluated


@dataclasses.dataclass
class _Step:
    """An accepted step from ``a``: the new point, what lies between, and the step sizes."""

    b: State
    found: list  # (sigma, kind, state, multiplicity) between a and b, sorted along the step
    end_value: float | None  # the bound b landed on, if any
    ds: float  # the step that reached b
    next_ds: float  # the step to try from b


def _run(tr: Tracer, branch: Branch, a: State, ds: float, bounds, callback, writer, stability,
         skip_first_detection: bool, append_first: bool = True, resumed: _Resumed | None = None) -> Branch:
    """The continuation loop.

    A point is written once its successor is known (one point of delay): a
    local minimum of ``log|det B|`` at a point deeper than ``det_dip`` on both
    sides marks a likely pair of nearby branch points whose crossings cancel,
    and both intervals beside it are searched (``scan_bps``) before the point
    and the special points before it are written in order.

    Each regular point is written with a checkpoint (when the writer takes
    one): the point's full state, the step to try from it and the loop's
    decisions about it. Restarting the loop from a checkpoint (``resumed``)
    recomputes the unwritten successor exactly as the first run did, with the
    dip search it had decided on, and skips the end checks it had passed.
    """
    problem, param, options = tr.problem, tr.param, tr.options
    lo, hi = bounds
    prefix = {"fold": "F", "bp": "B", "event": "E", "user": "U"}
    counters = {kind: sum(1 for s in branch.special if s.kind == kind) for kind in prefix}

    stab_fn, stab_every = stability if stability is not None else (None, 1)
    stab_next = [stab_fn is not None and resumed is not None and resumed.stab_next]  # the point after a special point is always evaluated
    stop_reason: list[str | None] = [None]  # set by a truthy callback return
    checkpoints = writer is not None and getattr(writer, "takes_checkpoints", False)

    def record(s: State, step: float, next_ds: float, force_stability: bool = False,
               checkpoint: dict | None = None) -> int:
        u = s.z[:-1]
        pv = _params_of(problem, param, tr.pfixed_values, s.z)
        st = -1
        if stab_fn is not None and (force_stability or stab_next[0] or len(branch) % stab_every == 0):
            st = int(stab_fn(u, pv))
            stab_next[0] = False
        point = Point(u=u.copy(), params=pv, measures=dict(s.measures), tangent=s.t.copy(), step=float(step),
                      tests=_tests_of(tr, s, next_ds), stability=st)
        index = branch.append(point)
        if writer is not None:
            if checkpoints and checkpoint is not None:
                values = {**checkpoint, "ds": float(next_ds), "stab_next": bool(stab_next[0]),
                          "n_points": len(branch), "n_special": len(branch.special)}
                writer.append(point, checkpoint={"arrays": state_to_arrays(s, problem.measures), "values": values})
            else:
                writer.append(point)
        if callback is not None:
            verdict = callback(branch, index)
            if verdict and stop_reason[0] is None:
                stop_reason[0] = verdict if isinstance(verdict, str) else "callback"
        return index

    def special(kind: str, s: State, step: float, next_ds: float, multiplicity: int = 1, info=None, label=None,
                index=None, sides=None):
        if sides is not None:
            # the stability index just before and just after the point along the branch: at the
            # point itself an eigenvalue of the second variation is zero and its sign is noise
            info = {**(info or {}), **side_stability(*sides)}
        if label is None:
            counters[kind] += 1
            label = f"{prefix[kind]}{counters[kind]}"
        if stab_fn is not None:
            # both sides of a special point: the point before it (if not yet known) and the next one
            before = len(branch) - 1 if index is None else index - 1
            if before >= 0 and branch.point(before).stability < 0:
                pt = branch.point(before)
                st = int(stab_fn(pt.u, dict(pt.params)))
                branch.set_stability(before, st)
                if writer is not None:
                    writer.set_stability(before, st)
            if index is not None and branch.point(index).stability < 0:
                pt = branch.point(index)
                st = int(stab_fn(pt.u, dict(pt.params)))
                branch.set_stability(index, st)
                if writer is not None:
                    writer.set_stability(index, st)
        if index is None:
            index = record(s, step, next_ds, force_stability=True)
        stab_next[0] = stab_fn is not None
        if kind == "bp" and problem.describe_kernel is not None:
            try:
                vecs = kernel_at(problem, param, s.z, s.t, tr.pfixed, multiplicity, fz=s.fz)
                info = {**(info or {}), **dict(problem.describe_kernel(s.z[:-1], branch.point(index).params, vecs))}
            except Exception as error:  # a description is optional: never lose the point for it
                info = {**(info or {}), "mode": f"undescribed ({type(error).__name__}: {error})"}
            ratio = info.get("kernel_ratio")
            if ratio is not None and ratio < UNCERTAIN_KERNEL_RATIO and "mode" in info:
                info["mode"] = f"{info['mode']} (uncertain: s2/s1 of F_u = {ratio:.2g})"
        sp = SpecialPoint(kind=kind, label=label, index=index, params=branch.point(index).params,
                          measures=dict(s.measures), multiplicity=multiplicity, info=dict(info or {}))
        branch.add_special(sp)
        if writer is not None:
            writer.add_special(sp)
        return sp

    def finish(status: str):
        branch.status = status
        if writer is not None:
            writer.set_status(status)
        return branch

    def detect(a0: State, b: State) -> list:
        """Special points strictly between ``a0`` (sigma = 0) and ``b``, sorted along the step."""
        found = []
        fold = None
        if options.detect_folds and a0.t[-1] * b.t[-1] < 0:
            fold = tr.locate_fold(a0, b)
            found.append((fold.sigma, "fold", fold, 1))
        if options.detect_bps:
            bps = []
            for s_, m in sorted(tr.scan_bps(a0, a0, b, options.det_refine_depth), key=lambda x: x[0].sigma):
                if not tr.genuine(s_, a0, b):
                    continue
                if bps and tr.same_bp(bps[-1][0], s_):
                    # the split search reached the same point from both halves: one point, and
                    # write_specials takes its multiplicity from the kernel of B
                    bps[-1] = (bps[-1][0], max(bps[-1][1], m))
                    continue
                bps.append((s_, m))
            if fold is not None and tr.with_eigs:
                bps = [(tr.onto_fold(s_, fold, a0, b), m) for s_, m in bps]
            found.extend((s_.sigma, "bp", s_, m) for s_, m in bps)
        for ev in options.events:
            if a0.measures[ev] * b.measures[ev] < 0:
                s_ = tr.locate_event(a0, b, ev)
                found.append((s_.sigma, "event", s_, 1))
        for v in options.user_values:
            if (a0.lam - v) * (b.lam - v) < 0:
                s_ = tr.point_at_param(a0, b, v)  # lam = v exactly, by a natural-parameter correction
                if s_ is not None:
                    found.append((s_.sigma, "user", s_, 1))
        return sorted(found, key=lambda x: x[0])

    def dip_extras(left: State, right: State) -> list:
        """Branch points hidden beside a dip of ``log|det B|``, between ``left`` and ``right``."""
        l0 = dataclasses.replace(left, sigma=0.0)
        return [(s_.sigma, "bp", s_, m) for s_, m in
                tr.refine_dip(l0, l0, right, options.det_refine_depth) if tr.genuine(s_, l0, right)]

    def advance(a: State, ds: float, skip: bool):
        """The accepted step from ``a`` (a :class:`_Step`), or the reason the branch fails (a str).

        A failed corrector or a tangent that turns more than ``max_turn`` shrinks
        the step; a step over a bound is landed on it.
        """
        while True:
            # next to a branch point the Jacobian is nearly singular: polish the first step off it
            b = tr.point_at(a, ds, polish=1 if skip else 0)
            # A step is accepted only if the tangent turned less than max_turn and the test
            # functions are resolved: the smallest singular triplets of B can be followed.
            turn_ok = (b is not None and float(a.t @ b.t) >= cos_max
                       and (skip or not tr.with_eigs or tr.singular_match(a, b)[1]))
            if b is None or (not turn_ok and ds > options.ds_min):
                if ds <= options.ds_min * (1 + 1e-12):
                    why = "corrector did not converge" if b is None else "tangent or test functions turned too sharply"
                    return f"failed: {why} at the minimum step ds={options.ds_min:g} from {param}={a.lam:.10g}"
                ds = max(ds * options.shrink, options.ds_min)
                continue
            end_value = None
            if b.lam > hi and a.lam <= hi:
                end_value = hi
            elif b.lam < lo and a.lam >= lo:
                end_value = lo
            if end_value is not None:
                e = tr.point_at_param(a, b, end_value)
                if e is None:
                    ds = max(ds * options.shrink, options.ds_min)
                    if ds <= options.ds_min * (1 + 1e-12):
                        return f"failed: could not land on the bound {param}={end_value:g}"
                    continue
                b = e
            a0 = dataclasses.replace(a, sigma=0.0)  # location families are parametrised from a
            found = [] if skip else detect(a0, b)
            # A fold on a bound (a branch symmetric about the bound, e.g. the bigon at 180 deg)
            # ends the branch there rather than turning it back inside the bounds.
            for f in found:
                if f[1] == "fold" and any(abs(f[2].lam - v) <= 10 * tr.tolerance(f[2]) for v in (lo, hi)):
                    found = [g for g in found if g[0] < f[0]]
                    b = f[2]
                    end_value = min((lo, hi), key=lambda v: abs(v - b.lam))
                    break
            next_ds = min(ds * options.growth, options.ds_max) if b.iterations <= options.easy_iterations else ds
            return _Step(b, found, end_value, ds, next_ds)

    def side_stability(base: State, s_: State, sigmas: list) -> dict:
        """``stability_sides``: the index at ``sigma -+ d`` on the location family from ``base``.

        ``d`` is a tenth of the distance to the nearest other located point or end of the
        step, and at most ``SIDE_MAX`` in the parameter; a branch point whose offset in the
        parameter would be below ``SIDE_MIN`` (the stability model's own resolution) gets
        ``-1`` (unknown) on both sides.
        """
        sigma = s_.sigma
        gaps = [abs(x - sigma) for x in sigmas if abs(x - sigma) > 0.0]
        d = 0.1 * min(gaps) if gaps else 0.1 * abs(sigma)
        slope = abs(float(s_.t[-1]))
        if slope * d > SIDE_MAX:
            d = SIDE_MAX / slope
        out = []
        for offset in (-d, d):
            pt = tr.point_at(base, sigma + offset, polish=1, near=(s_,)) if d > 0 else None
            if pt is None or (slope * d < SIDE_MIN and slope > 1e-3):
                out.append(-1)
                continue
            out.append(int(stab_fn(pt.z[:-1], _params_of(problem, param, tr.pfixed_values, pt.z))))
        return {"stability_sides": out, "side_offset": float(d * slope)}

    def write_specials(found, bracket, ds_used, base: State, end: State):
        """Write the special points ``found`` on the step from ``base`` to ``end``."""
        sigmas = [0.0, end.sigma] + [f[0] for f in found]
        for sigma, kind, s_, mult in found:
            info = {"sigma": sigma, "bracket": bracket}
            if s_.located_within is not None:
                # the width in the parameter of the bracket the location ended with: the point's
                # own error bound, to be compared with locate_tol * max(1, |lam|)
                info["located_within"] = s_.located_within
            if s_.note is not None:
                info["located"] = s_.note
            elif s_.located_within is not None and s_.located_within > tr.tolerance(s_):
                # say so when the bracket could not be closed to the tolerance asked for
                info["located"] = (f"to {s_.located_within:.1e} in {param} only: the bracket did not close to "
                                   f"locate_tol ({tr.tolerance(s_):.1e})")
            if kind == "bp":
                info["det_changes"] = bool(mult % 2 == 1)
                m_sv = tr.sv_multiplicity(s_)
                if m_sv is not None and m_sv != mult:
                    if m_sv > mult and tr.dipping(s_, base, end) < m_sv:
                        # a small singular value that is as small at the ends of the step does
                        # not cross here (a flat strip's nearly singular second mode: w/t = 8's
                        # B1 read as double): the counts stand
                        info["sv_multiplicity"] = m_sv
                    else:
                        # the kernel of B is what a multiplicity means; counts that disagree
                        # (a pair crossing together, one of them unresolved) are overruled
                        info["counted_multiplicity"] = mult
                        mult = m_sv
            if kind == "bp" and mult == 1 and problem.describe_kernel is not None:
                # s_2 / s_1 of F_u: when small the kernel vector (and the mode read from it) mixes
                # with the next singular direction (a close partner point, a flat strip's nearly
                # singular direction); below UNCERTAIN_KERNEL_RATIO the mode is marked uncertain
                info["kernel_ratio"] = tr.kernel_ratio(s_)
            sides = (base, s_, sigmas) if stab_fn is not None and kind in ("bp", "fold") else None
            special(kind, s_, sigma, ds_used, multiplicity=mult, info=info, sides=sides)

    def has_bp(found):
        return any(k == "bp" for _, k, _, _ in found)

    def write_pending():
        """Write the accepted point ``a`` not yet written, with the special points before it."""
        if pending:
            write_specials(*pending[:3], prev, a)
            record(a, pending[2], pending[3])

    def end_here(reason: str) -> Branch:
        """End the branch at its last accepted point: an ``end`` point with ``reason``, complete."""
        write_pending()
        special("end", a, 0.0, ds, label="END", info={"reason": reason}, index=len(branch) - 1)
        return finish("complete")

    first_checkpoint = {"skip_first_detection": bool(skip_first_detection), "dip": False, "checks_done": False}
    if append_first:
        if not (lo <= a.lam <= hi):
            return finish(f"failed: the start {param}={a.lam:.6g} lies outside the bounds [{lo:.6g}, {hi:.6g}]")
        record(a, 0.0, ds, checkpoint=first_checkpoint)
    cos_max = math.cos(options.max_turn)
    # pending: the accepted point not yet written, with what lies between its predecessor and it
    prev: State | None = None  # written predecessor of `a` (sigma family from prev reaches a)
    pending = None  # (found, bracket, step, next_ds) of `a` when `a` is not yet written
    # after a checkpoint: the end checks already passed, and whether the dip search runs on this step
    checks_done = resumed is not None and resumed.checks_done
    dip_now = resumed is not None and resumed.dip
    while True:
        if not checks_done:
            if stop_reason[0] is not None:
                return end_here(stop_reason[0])
            if len(branch) + (1 if pending else 0) >= options.max_points:
                return end_here("max_points")
            reached = next((kind for kind, limit in (("fold", options.max_folds), ("bp", options.max_bps))
                            if limit and counters[kind] >= limit
                            and len(branch) - 1 > next(sp.index for sp in reversed(branch.special) if sp.kind == kind)),
                           None)
            if reached is not None:
                # a point past the k-th fold / branch point is written (its stability too): end with the pending one
                return end_here(f"max_{reached}s")
        checks_done = False
        step = advance(a, ds, skip_first_detection)
        skip_first_detection = False
        if isinstance(step, str):
            write_pending()
            return finish(step)
        b, found_ab, end_value, ds, next_ds = step.b, step.found, step.end_value, step.ds, step.next_ds
        if dip_now:
            # the run that wrote the checkpoint searched this step beside the dip at `a`
            found_ab = sorted(found_ab + dip_extras(a, b), key=lambda x: x[0])
            dip_now = False
        if pending is not None:
            found_pa, bracket_pa, step_pa, next_pa = pending
            # a local minimum of log|det B| at `a`: search both sides for a hidden pair
            dip = options.det_dip
            dip_at_a = (options.detect_bps and prev is not None and not has_bp(found_pa) and not has_bp(found_ab)
                        and a.log_abs_det < prev.log_abs_det - dip and a.log_abs_det < b.log_abs_det - dip)
            if dip_at_a:
                found_pa = sorted(found_pa + dip_extras(prev, a), key=lambda x: x[0])
                found_ab = sorted(found_ab + dip_extras(a, b), key=lambda x: x[0])
            write_specials(found_pa, bracket_pa, step_pa, prev, a)
            record(a, step_pa, next_pa, checkpoint={"skip_first_detection": False, "dip": bool(dip_at_a),
                                                    "checks_done": True})
        if end_value is not None:
            write_specials(found_ab, [a.lam, b.lam], ds, a, b)
            special("end", b, float(b.sigma), ds, label="END", info={"reason": "bound"})
            return finish("complete")
        prev = a
        pending = (found_ab, [a.lam, b.lam], ds, next_ds)
        a = b
        ds = next_ds
