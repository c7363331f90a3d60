"""The continuation loop as an explicit stepper: init, step, done.

:class:`Stepper` holds everything the loop knows between two steps along one branch:
the accepted point ``a`` and its step ``ds``, the point before it, the special points
counted so far, and the point not yet written (one point of delay, below). Each
:meth:`Stepper.step` makes one accepted pseudo-arclength step (shrinking ``ds`` on
rejections), writes what it can, and returns the branch's :class:`BranchStatus`;
:attr:`Stepper.done` says when the branch has ended. :func:`continuation.trace` is
``while not stepper.done: stepper.step()``; a notebook can drive the same loop
itself (:func:`continuation.stepper`)::

    st = continuation.stepper(problem, u0, "gamma", params=p, bounds=(0.0, 3.0))
    while not st.done:
        st.step()
        print(len(st.branch), st.branch.point(-1).params["gamma"])
    st.close()

**One step** from ``a``: predict ``z_a + ds t_a``, correct on the hyperplane
``t_a . (z - z_pred) = 0``; reject (``ds <- max(ds * shrink, ds_min)``) when the
corrector fails, the tangent turns by more than ``max_turn`` or the smallest
singular triplets of the bordered Jacobian cannot be followed; land on a bound that
the step crosses; then detect and locate the special points between ``a`` and the
new point ``b`` (:mod:`continuation.detect`). After an easy step (at most
``easy_iterations`` Newton iterations) ``ds`` grows by ``growth`` up to ``ds_max``.

**One point of delay.** A point is written once its successor is known: a local
minimum of ``log|det B|`` at a point deeper than ``det_dip`` than both neighbours
marks a likely pair of nearby branch points whose crossings cancel, and both
intervals beside it are searched (``refine_dip``) before the point and the special
points before it are written in order.

**Checkpoints.** Each regular point is written with a checkpoint (when the writer
takes one): the point's full analysed state, the step to try from it and the loop's
decisions about it (:class:`Resumed`). A stepper built from a checkpoint recomputes
the unwritten successor exactly as the first run did, with the dip search it had
decided on, and skips the end checks it had passed, so a resumed branch ends with
the same points, special points and labels.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from .branch import Branch, Point, SpecialPoint
from .detect import State, Tracer, state_to_arrays
from .nullspace import kernel_at
from .status import BranchStatus

__all__ = ["Stepper", "Resumed", "AcceptedStep", "SIDE_MAX", "SIDE_MIN", "UNCERTAIN_KERNEL_RATIO"]


#: largest and smallest offsets in the continued parameter at which the stability index is
#: evaluated on either side of a special point (``info["stability_sides"]``)
SIDE_MAX = 1e-3
SIDE_MIN = 2e-6
#: below this ratio of the two smallest singular values of F_u a simple point's mode is marked uncertain
UNCERTAIN_KERNEL_RATIO = 10.0

#: label prefix of each kind of special point the loop numbers (F1, B2, E1, U3)
LABEL_PREFIX = {"fold": "F", "bp": "B", "event": "E", "user": "U"}


@dataclasses.dataclass(frozen=True)
class Resumed:
    """Loop decisions restored from a checkpoint.

    Attributes:
        dip: the dip search between the checkpointed point and its successor was run.
        checks_done: the loop's end checks were already made with this point current.
        stab_next: the next recorded point gets its stability evaluated.
    """

    dip: bool
    checks_done: bool
    stab_next: bool


@dataclasses.dataclass(frozen=True)
class AcceptedStep:
    """An accepted step from ``a``: the new point, what lies between, and the step sizes.

    Attributes:
        b: the new point.
        found: ``(sigma, kind, state, multiplicity)`` of each special point strictly
            between ``a`` (``sigma = 0``) and ``b``, sorted along the step.
        end_value: the bound ``b`` landed on, if any.
        ds: the step that reached ``b``.
        next_ds: the step to try from ``b``.
    """

    b: State
    found: list
    end_value: float | None
    ds: float
    next_ds: float


def params_of(problem, param: str, pfixed: dict, z: np.ndarray) -> dict[str, float]:
    """All parameter values at the point ``z = (u, lam)`` (free parameters read from ``u``)."""
    values = dict(pfixed)
    values[param] = float(z[-1])
    for i, name in enumerate(problem.free_params):
        values[name] = float(z[problem.n_unknowns - len(problem.free_params) + i])
    return {k: float(values[k]) for k in problem.params}


def tests_of(tr: Tracer, s: State, next_ds: float) -> dict[str, float]:
    """The test-function values stored with a point (``Point.tests``)."""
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


class Stepper:
    """Pseudo-arclength continuation of one branch, one accepted step per :meth:`step`.

    Args:
        tracer: the :class:`continuation.detect.Tracer` (problem, continued parameter,
            fixed parameter values, options).
        branch: the :class:`Branch` the points are appended to (empty for a new branch;
            the stored points for a resumed one).
        first: the analysed state of the first point (a new branch) or of the
            checkpointed last point (a resumed one).
        ds: the step to try first.
        bounds: ``(lo, hi)`` of the continued parameter.
        callback: ``callback(branch, index)`` after every recorded point; a truthy
            return ends the branch (see :func:`continuation.trace`).
        writer: a :class:`continuation.store.BranchWriter` (or anything with its
            ``append``, ``add_special``, ``set_stability``, ``set_status``), or ``None``.
        stability: ``(stability(u, params) -> int, every)`` or ``None``.
        skip_first_detection: no detection on the first step (it starts at a branch point).
        append_first: record ``first`` as the branch's first point (a new branch).
        resumed: the loop decisions of a checkpoint (a resumed branch), else ``None``.
        owns_writer: :meth:`close` closes ``writer`` (a writer opened for this branch's file).

    After construction :attr:`status` is ``running`` unless the start lies outside the
    bounds (then ``failed``).
    """

    def __init__(self, tracer: Tracer, branch: Branch, first: State, ds: float, bounds: tuple[float, float],
                 callback: Callable | None = None, writer=None, stability: tuple[Callable, int] | None = None,
                 *, skip_first_detection: bool = False, append_first: bool = True, resumed: Resumed | None = None,
                 owns_writer: bool = False):
        self.tracer = tracer
        self.branch = branch
        self.callback = callback
        self.writer = writer
        self.owns_writer = owns_writer  # close() closes the writer (one opened for a path)
        self.lo, self.hi = bounds
        self.counters = {kind: sum(1 for s in branch.special if s.kind == kind) for kind in LABEL_PREFIX}
        self.stab_fn, self.stab_every = stability if stability is not None else (None, 1)
        # the point after a special point always gets its stability evaluated
        self.stab_next = self.stab_fn is not None and resumed is not None and resumed.stab_next
        self.stop_reason: str | None = None  # set by a truthy callback return
        self.checkpoints = writer is not None and getattr(writer, "takes_checkpoints", False)
        self.cos_max = math.cos(tracer.options.max_turn)
        self.a = first  # the current accepted point
        self.ds = float(ds)  # the step to try from it
        self.prev: State | None = None  # the written predecessor of `a` (its sigma family reaches a)
        # (found, bracket, step, next_ds) of `a` while `a` is not yet written
        self.pending: tuple | None = None
        # after a checkpoint: the end checks already passed, and whether the dip search runs on this step
        self.checks_done = resumed is not None and resumed.checks_done
        self.dip_now = resumed is not None and resumed.dip
        self.skip_first_detection = bool(skip_first_detection)
        self.status = BranchStatus.RUNNING
        if append_first:
            lo, hi, lam = self.lo, self.hi, first.lam
            if not (lo <= lam <= hi):
                self._finish(BranchStatus.failure(
                    f"the start {tracer.param}={lam:.6g} lies outside the bounds [{lo:.6g}, {hi:.6g}]"))
                return
            self._record(first, 0.0, self.ds, checkpoint={"skip_first_detection": self.skip_first_detection,
                                                          "dip": False, "checks_done": False})

    # -- the loop ---------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """Whether the branch has ended (its status is ``complete`` or ``failed``)."""
        return self.status.done

    def step(self) -> BranchStatus:
        """Make one accepted step and write what it settles; returns the branch's status.

        Before the step the stopping rules are checked (a callback's stop, ``max_points``,
        ``max_folds`` / ``max_bps``); one of them ends the branch, complete, at the point
        in hand. A step that fails at the minimum step size ends it, failed.
        """
        if self.done:
            return self.status
        options = self.tracer.options
        if not self.checks_done:
            if self.stop_reason is not None:
                return self._end_here(self.stop_reason)
            if len(self.branch) + (1 if self.pending else 0) >= options.max_points:
                return self._end_here("max_points")
            reached = self._limit_reached()
            if reached is not None:
                # a point past the k-th fold / branch point is written (its stability too): end with the pending one
                return self._end_here(f"max_{reached}s")
        self.checks_done = False
        a = self.a
        step = self._advance(a, self.ds, self.skip_first_detection)
        self.skip_first_detection = False
        if isinstance(step, BranchStatus):
            self._write_pending()
            return self._finish(step)
        b, found_ab, end_value, ds, next_ds = step.b, step.found, step.end_value, step.ds, step.next_ds
        if self.dip_now:
            # the run that wrote the checkpoint searched this step beside the dip at `a`
            found_ab = sorted(found_ab + self._dip_extras(a, b), key=lambda x: x[0])
            self.dip_now = False
        if self.pending is not None:
            found_pa, bracket_pa, step_pa, next_pa = self.pending
            prev = self.prev
            # a local minimum of log|det B| at `a`: search both sides for a hidden pair
            dip = options.det_dip
            dip_at_a = (options.detect_bps and prev is not None and not _has_bp(found_pa) and not _has_bp(found_ab)
                        and a.log_abs_det < prev.log_abs_det - dip and a.log_abs_det < b.log_abs_det - dip)
            if dip_at_a:
                found_pa = sorted(found_pa + self._dip_extras(prev, a), key=lambda x: x[0])
                found_ab = sorted(found_ab + self._dip_extras(a, b), key=lambda x: x[0])
            self._write_specials(found_pa, bracket_pa, step_pa, prev, a)
            self._record(a, step_pa, next_pa, checkpoint={"skip_first_detection": False, "dip": bool(dip_at_a),
                                                          "checks_done": True})
        if end_value is not None:
            self._write_specials(found_ab, [a.lam, b.lam], ds, a, b)
            self._special("end", b, float(b.sigma), ds, label="END", info={"reason": "bound"})
            return self._finish(BranchStatus.COMPLETE)
        self.prev = a
        self.pending = (found_ab, [a.lam, b.lam], ds, next_ds)
        self.a = b
        self.ds = next_ds
        return self.status

    def run(self) -> Branch:
        """Step until the branch ends; returns it."""
        while not self.done:
            self.step()
        return self.branch

    def close(self) -> None:
        """Close the writer if the stepper opened it (a path was given); the file stays readable."""
        if self.owns_writer and self.writer is not None:
            self.writer.close()

    def __enter__(self) -> "Stepper":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _limit_reached(self) -> str | None:
        """``"fold"`` / ``"bp"`` when ``max_folds`` / ``max_bps`` special points are written and
        a point past the last of them too, else ``None``."""
        options, branch = self.tracer.options, self.branch
        for kind, limit in (("fold", options.max_folds), ("bp", options.max_bps)):
            if limit and self.counters[kind] >= limit:
                last = next(sp.index for sp in reversed(branch.special) if sp.kind == kind)
                if len(branch) - 1 > last:
                    return kind
        return None

    def _finish(self, status: BranchStatus) -> BranchStatus:
        self.status = status
        self.branch.status = status
        if self.writer is not None:
            self.writer.set_status(status)
        return status

    def _end_here(self, reason: str) -> BranchStatus:
        """End the branch at its last accepted point: an ``end`` point with ``reason``, complete."""
        self._write_pending()
        self._special("end", self.a, 0.0, self.ds, label="END", info={"reason": reason}, index=len(self.branch) - 1)
        return self._finish(BranchStatus.COMPLETE)

    def _write_pending(self) -> None:
        """Write the accepted point ``a`` not yet written, with the special points before it."""
        if self.pending:
            self._write_specials(*self.pending[:3], self.prev, self.a)
            self._record(self.a, self.pending[2], self.pending[3])

    # -- one step -----------------------------------------------------------------------
    def _advance(self, a: State, ds: float, skip: bool) -> AcceptedStep | BranchStatus:
        """The accepted step from ``a``, or the failed status that ends the branch.

        A failed corrector or a tangent that turns more than ``max_turn`` shrinks
        the step; a step over a bound is landed on it.
        """
        tr, options = self.tracer, self.tracer.options
        lo, hi, param = self.lo, self.hi, tr.param
        while True:
            # next to a branch point the Jacobian is nearly singular: polish the first step off it
            b = tr.point_at(a, ds, polish=1 if skip else 0, chord=True)
            # A step is accepted only if the tangent turned less than max_turn and the test
            # functions are resolved: the smallest singular triplets of B can be followed.
            turn_ok = (b is not None and float(a.t @ b.t) >= self.cos_max
                       and (skip or not tr.with_eigs or tr.singular_match(a, b)[1]))
            if b is None or (not turn_ok and ds > options.ds_min):
                if ds <= options.ds_min * (1 + 1e-12):
                    why = "corrector did not converge" if b is None else "tangent or test functions turned too sharply"
                    return BranchStatus.failure(f"{why} at the minimum step ds={options.ds_min:g} from {param}={a.lam:.10g}")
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
                        return BranchStatus.failure(f"could not land on the bound {param}={end_value:g}")
                    continue
                b = e
            a0 = dataclasses.replace(a, sigma=0.0)  # location families are parametrised from a
            found = [] if skip else self._detect(a0, b)
            # A fold on a bound (a branch symmetric about the bound, e.g. the bigon at 180 deg)
            # ends the branch there rather than turning it back inside the bounds.
            for f in found:
                if f[1] == "fold" and any(abs(f[2].lam - v) <= 10 * tr.tolerance(f[2]) for v in (lo, hi)):
                    found = [g for g in found if g[0] < f[0]]
                    b = f[2]
                    end_value = min((lo, hi), key=lambda v: abs(v - b.lam))
                    break
            next_ds = min(ds * options.growth, options.ds_max) if b.iterations <= options.easy_iterations else ds
            return AcceptedStep(b, found, end_value, ds, next_ds)

    def _detect(self, a0: State, b: State) -> list:
        """Special points strictly between ``a0`` (sigma = 0) and ``b``, sorted along the step."""
        tr, options = self.tracer, self.tracer.options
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
                    # _write_specials takes its multiplicity from the kernel of B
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

    def _dip_extras(self, left: State, right: State) -> list:
        """Branch points hidden beside a dip of ``log|det B|``, between ``left`` and ``right``."""
        tr = self.tracer
        l0 = dataclasses.replace(left, sigma=0.0)
        return [(s_.sigma, "bp", s_, m) for s_, m in
                tr.refine_dip(l0, l0, right, tr.options.det_refine_depth) if tr.genuine(s_, l0, right)]

    # -- writing ------------------------------------------------------------------------
    def _record(self, s: State, step: float, next_ds: float, force_stability: bool = False,
                checkpoint: dict | None = None) -> int:
        """Append the point ``s`` to the branch (and the writer, with its checkpoint); its index."""
        tr, branch, writer = self.tracer, self.branch, self.writer
        u = s.z[:-1]
        pv = params_of(tr.problem, tr.param, tr.pfixed_values, s.z)
        st = -1
        if self.stab_fn is not None and (force_stability or self.stab_next or len(branch) % self.stab_every == 0):
            st = int(self.stab_fn(u, pv))
            self.stab_next = False
        point = Point(u=u.copy(), params=pv, measures=dict(s.measures), tangent=s.t.copy(), step=float(step),
                      tests=tests_of(tr, s, next_ds), stability=st)
        index = branch.append(point)
        if writer is not None:
            if self.checkpoints and checkpoint is not None:
                values = {**checkpoint, "ds": float(next_ds), "stab_next": bool(self.stab_next),
                          "n_points": len(branch), "n_special": len(branch.special)}
                writer.append(point, checkpoint={"arrays": state_to_arrays(s, tr.problem.measures), "values": values})
            else:
                writer.append(point)
        if self.callback is not None:
            verdict = self.callback(branch, index)
            if verdict and self.stop_reason is None:
                self.stop_reason = verdict if isinstance(verdict, str) else "callback"
        return index

    def _evaluate_stability(self, index: int) -> None:
        """Evaluate and store the stability index of recorded point ``index`` if unknown."""
        pt = self.branch.point(index)
        if pt.stability < 0:
            st = int(self.stab_fn(pt.u, dict(pt.params)))
            self.branch.set_stability(index, st)
            if self.writer is not None:
                self.writer.set_stability(index, st)

    def _special(self, kind: str, s: State, step: float, next_ds: float, multiplicity: int = 1, info=None,
                 label=None, index=None, sides=None) -> SpecialPoint:
        """Record the special point ``s`` (and its point, unless ``index`` names a recorded one)."""
        tr, branch, problem = self.tracer, self.branch, self.tracer.problem
        if sides is not None:
            # the stability index just before and just after the point along the branch: at the
            # point itself an eigenvalue of the second variation is zero and its sign is noise
            info = {**(info or {}), **self._side_stability(*sides)}
        if label is None:
            self.counters[kind] += 1
            label = f"{LABEL_PREFIX[kind]}{self.counters[kind]}"
        if self.stab_fn is not None:
            # both sides of a special point: the point before it (if not yet known) and the next one
            before = len(branch) - 1 if index is None else index - 1
            if before >= 0:
                self._evaluate_stability(before)
            if index is not None:
                self._evaluate_stability(index)
        if index is None:
            index = self._record(s, step, next_ds, force_stability=True)
        self.stab_next = self.stab_fn is not None
        if kind == "bp" and problem.describe_kernel is not None:
            try:
                vecs = kernel_at(problem, tr.param, s.z, s.t, tr.pfixed, multiplicity, fz=s.fz)
                info = {**(info or {}), **dict(problem.describe_kernel(s.z[:-1], branch.point(index).params, vecs))}
            except Exception as error:  # a description is optional: never lose the point for it
                info = {**(info or {}), "mode": f"undescribed ({type(error).__name__}: {error})"}
            ratio = info.get("kernel_ratio")
            if ratio is not None and ratio < UNCERTAIN_KERNEL_RATIO and "mode" in info:
                info["mode"] = f"{info['mode']} (uncertain: s2/s1 of F_u = {ratio:.2g})"
        sp = SpecialPoint(kind=kind, label=label, index=index, params=branch.point(index).params,
                          measures=dict(s.measures), multiplicity=multiplicity, info=dict(info or {}))
        branch.add_special(sp)
        if self.writer is not None:
            self.writer.add_special(sp)
        return sp

    def _side_stability(self, base: State, s_: State, sigmas: list) -> dict:
        """``stability_sides``: the index at ``sigma -+ d`` on the location family from ``base``.

        ``d`` is a tenth of the distance to the nearest other located point or end of the
        step, and at most ``SIDE_MAX`` in the parameter; a branch point whose offset in the
        parameter would be below ``SIDE_MIN`` (the stability model's own resolution) gets
        ``-1`` (unknown) on both sides.
        """
        tr = self.tracer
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
            out.append(int(self.stab_fn(pt.z[:-1], params_of(tr.problem, tr.param, tr.pfixed_values, pt.z))))
        return {"stability_sides": out, "side_offset": float(d * slope)}

    def _write_specials(self, found, bracket, ds_used, base: State, end: State) -> None:
        """Write the special points ``found`` on the step from ``base`` to ``end``."""
        tr, problem, param = self.tracer, self.tracer.problem, self.tracer.param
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
            sides = (base, s_, sigmas) if self.stab_fn is not None and kind in ("bp", "fold") else None
            self._special(kind, s_, sigma, ds_used, multiplicity=mult, info=info, sides=sides)


def _has_bp(found) -> bool:
    return any(k == "bp" for _, k, _, _ in found)
