"""Pseudo-arclength continuation with detection and location of special points: the public API.

:func:`trace` follows a branch of ``F(u, p) = 0`` from a start guess or a
:class:`BranchStart` to a bound (or a stopping rule); :func:`stepper` gives the same
loop as a :class:`continuation.stepper.Stepper` to drive one step at a time;
:func:`continue_branch` resumes an interrupted branch from its file's checkpoint.
The loop itself is :mod:`continuation.stepper`; the points are evaluated, the test
functions read and the special points located by :mod:`continuation.detect`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .branch import Branch
from .detect import Tracer, state_from_arrays
from .errors import ContinuationError
from .options import ContinuationOptions
from .problem import Problem, ProblemError
from .status import BranchStatus
from .stepper import Resumed, Stepper
from .store import BranchWriter

__all__ = ["BranchStart", "trace", "stepper", "continue_branch", "ContinuationError"]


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


def trace(problem: Problem, start, param: str | None = None, **kwargs) -> Branch:
    """Trace a branch of ``F(u, p) = 0`` in the parameter ``param``.

    Takes the arguments of :func:`stepper` (the start, the continued parameter, the
    other parameters, bounds, options, a callback, a file to stream into, a stability
    hook; see there) and runs its loop to the end.

    Returns:
        The :class:`Branch`, whose ``status`` is ``"complete"`` or ``"failed: <why>"``
        (a :class:`BranchStatus`).
    """
    st = stepper(problem, start, param, **kwargs)
    try:
        return st.run()
    except ContinuationError as error:
        if st.owns_writer:
            # the file says why the branch stopped, and is not left "running"
            st.writer.set_status(BranchStatus.failure(str(error)))
        raise
    finally:
        st.close()


def stepper(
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
) -> Stepper:
    """The continuation loop of :func:`trace` as a :class:`Stepper`, to drive one step at a time.

    The start is corrected and analysed (and recorded as the first point) here; each
    ``stepper.step()`` then makes one accepted step, ``stepper.done`` says when the
    branch has ended and ``stepper.branch`` holds it. With ``path`` the stepper owns the file's writer:
    close it with ``stepper.close()`` or use the stepper as a context manager.
    Raises :class:`ContinuationError` when the start does not converge (a streamed
    branch is then stored as failed, with no points).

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
        A :class:`Stepper` whose ``status`` is ``running`` (or ``failed`` when the start
        lies outside the bounds).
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

    owns_writer = path is not None
    if owns_writer:
        if writer is not None:
            raise ProblemError("give either path or writer, not both")
        if not name:
            raise ProblemError("streaming a branch to a file needs a branch name")
        writer = BranchWriter(path, name, branch, force=force)
    try:
        first, skip_first_detection = _start_state(tr, start, values, param, direction)
        return Stepper(tr, branch, first, options.ds, (lo, hi), callback, writer, stability,
                       skip_first_detection=skip_first_detection, owns_writer=owns_writer)
    except BaseException as error:
        if owns_writer:
            if isinstance(error, ContinuationError):
                # the file says why the branch has no points, and is not left "running"
                writer.set_status(BranchStatus.failure(str(error)))
            writer.close()
        raise


def _start_state(tr: Tracer, start, values: dict, param: str, direction: int):
    """The analysed first point of a branch from ``start``, and whether the first step skips detection."""
    problem = tr.problem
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
    return first, skip_first_detection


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
        resumed = Resumed(dip=bool(values["dip"]), checks_done=bool(values["checks_done"]),
                          stab_next=bool(values["stab_next"]))
        return Stepper(tr, branch, state, float(values["ds"]), bounds, callback, writer, stability,
                       skip_first_detection=bool(values["skip_first_detection"]), append_first=False,
                       resumed=resumed).run()
    z = np.concatenate([last.u, [last.params[branch.param]]])
    state = tr.evaluate(z, np.asarray(last.tangent), np.asarray(last.tangent))
    if state is None:
        raise ContinuationError(f"the last stored point of branch {branch.name!r} no longer solves the problem")
    state.t = np.asarray(last.tangent)
    ds = float(last.tests.get("next_ds", options.ds))
    return Stepper(tr, branch, state, ds, bounds, callback, writer, stability, append_first=False).run()
