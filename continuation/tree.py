"""A tree of branches streamed to one file: a primary branch and those switched onto at its branch points.

:func:`trace_tree` traces a primary branch from a start guess, then, per
``switch`` (``"none"``, ``"first"`` or ``"all"``), the branches that cross it at
its located branch points (:func:`continuation.switch`), each in both
directions from the junction, recursively to ``depth`` levels. A child born at
the branch point ``B2`` of ``main`` is named ``main-B2`` (``main-B2.1``,
``main-B2.2``, ... when the point gives several directions).

With a ``path`` every branch streams to the file point by point, with the
checkpoints :func:`continuation.continue_branch` resumes from:

* the primary as ``<name>``;
* a child's two halves as ``<child>~forward`` and ``<child>~backward``; once
  both are done they are joined (:func:`continuation.join.join_halves`) into
  ``<child>`` and the halves deleted;
* the plan of the tree (parameter, bounds, switching, options) as the file
  attribute ``tree-<name>`` (:func:`continuation.store.write_file_attribute`),
  written before the first point.

:func:`resume_tree` reads the plan and runs the same procedure over the file:
a running branch is continued from its checkpoint, a finished one is read
back, a child not yet started is traced. Branch switching always reads the
parent back from the file, so an uninterrupted run and a resumed one switch
from bit-identical data and end with the same branches, points, special
points and labels.

A child half whose start does not converge is stored as a failed branch
(status ``"failed: <why>"``, no points) and the tree goes on.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from .branch import Branch
from .join import join_halves
from .problem import Problem, ProblemError
from .status import BranchStatus
from .store import (
    StoreError,
    delete_branch,
    delete_file_attribute,
    list_branches,
    list_file_attributes,
    load,
    open_for_resume,
    read_file_attribute,
    save_branch,
    write_file_attribute,
)
from .switch import switch as switch_at
from .trace import BranchStart, ContinuationError, continue_branch, trace

__all__ = ["TreePlan", "trace_tree", "resume_tree", "tree_plans", "belongs", "half_names", "PLAN_PREFIX"]

#: file attribute key of a tree's plan: ``PLAN_PREFIX + <primary name>``
PLAN_PREFIX = "tree-"
_SWITCH = ("none", "first", "all")


@dataclasses.dataclass(frozen=True)
class TreePlan:
    """What a tree traces; stored with the file so that it can be resumed.

    Attributes:
        name: the primary branch.
        param: the continued parameter.
        bounds: ``(lo, hi)`` of ``param`` for every branch of the tree.
        direction: ``+1`` or ``-1``, the primary's first step in ``param``.
        params: values of all parameters at the primary's start.
        switch: ``"none"``, ``"first"`` or ``"all"`` branch points of each branch.
        depth: levels of switching (1: the primary's points only).
        options: continuation options (keyword arguments of :func:`continuation.trace`).
        stability_every: spacing of the stability hook's evaluations.
        stability: a JSON description of the stability hook, for the caller to
            rebuild it on resume (``None``: no hook).
        description: the problem's description (:attr:`Problem.description`), for
            the caller to rebuild the problem on resume.
        finished: set (in the file) once every branch of the tree is done.
    """

    name: str
    param: str
    bounds: tuple[float, float]
    direction: int
    params: dict
    switch: str = "none"
    depth: int = 1
    options: dict = dataclasses.field(default_factory=dict)
    stability_every: int = 1
    stability: Any = None
    description: dict = dataclasses.field(default_factory=dict)
    finished: bool = False

    def __post_init__(self):
        if self.switch not in _SWITCH:
            raise ProblemError(f"switch must be one of {', '.join(_SWITCH)}, got {self.switch!r}")
        if not isinstance(self.depth, int) or self.depth < 1:
            raise ProblemError(f"depth must be a positive integer, got {self.depth!r}")
        if self.direction not in (1, -1):
            raise ProblemError(f"direction must be +1 or -1, got {self.direction!r}")

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["bounds"] = [float(self.bounds[0]), float(self.bounds[1])]
        return d

    @classmethod
    def from_json(cls, d: dict) -> TreePlan:
        d = dict(d)
        d["bounds"] = tuple(d["bounds"])
        return cls(**d)


def belongs(branch: str, tree: str) -> bool:
    """Whether a branch name belongs to the tree whose primary is ``tree`` (itself, a child, a half)."""
    return branch == tree or branch.startswith(tree + "-")


def half_names(child: str) -> tuple[str, str]:
    """The stored names of a child's forward and backward halves while it is traced."""
    return f"{child}~forward", f"{child}~backward"


def tree_plans(path) -> dict[str, TreePlan]:
    """The plans of the trees stored in ``path``, by primary name."""
    out = {}
    for key in list_file_attributes(path):
        if key.startswith(PLAN_PREFIX):
            plan = TreePlan.from_json(read_file_attribute(path, key))
            out[plan.name] = plan
    return out


def trace_tree(problem: Problem, start, plan: TreePlan, *, path=None, force: bool = False,
               stability: Callable | None = None, callback: Callable | None = None,
               on_done: Callable[[Branch, str], None] | None = None,
               log: Callable[[str], None] | None = None) -> list[Branch]:
    """Trace the tree of ``plan`` from the guess ``start`` (``(n,)``) of the primary branch.

    Args:
        problem: the :class:`Problem`.
        start: the primary's start guess, corrected by Newton at ``plan.params``.
        plan: the :class:`TreePlan`.
        path: HDF5 file to stream every branch into (``None``: in memory only).
        force: replace branches of the same names in an existing file.
        stability: ``stability(u, params) -> int`` (see :func:`continuation.trace`).
        callback: ``callback(branch, index)`` after every accepted point of every branch.
        on_done: ``on_done(branch, how)`` once a branch of the tree is finished
            (``how``: ``"traced"``).
        log: receives one line per branch point where switching found no direction.

    Returns:
        All branches of the tree, the primary first, in the order they were traced.
    """
    if path is None:
        return _run_tree(problem, plan, path=None, start=start, force=force, resume=False, stability=stability,
                         callback=callback, on_done=on_done, log=log)
    created = not os.path.exists(path)
    write_file_attribute(path, PLAN_PREFIX + plan.name, plan.to_json())
    try:
        return _run_tree(problem, plan, path=path, start=start, force=force, resume=False, stability=stability,
                         callback=callback, on_done=on_done, log=log)
    except Exception:
        # the primary could not begin (e.g. its start did not converge): leave no plan of a tree
        # that has nothing to resume, and no file that holds nothing else
        if plan.name not in list_branches(path):
            if created and not list_branches(path):
                os.remove(path)
            else:
                delete_file_attribute(path, PLAN_PREFIX + plan.name)
        elif load(path, plan.name).status.failed:
            # stored as failed with its reason: nothing is left to resume
            write_file_attribute(path, PLAN_PREFIX + plan.name, dataclasses.replace(plan, finished=True).to_json())
        raise


def resume_tree(problem: Problem, path, name: str, *, start: Callable[[], np.ndarray] | None = None,
                stability: Callable | None = None, callback: Callable | None = None,
                on_done: Callable[[Branch, str], None] | None = None,
                log: Callable[[str], None] | None = None) -> list[Branch]:
    """Continue the tree ``name`` stored in ``path`` to the end its plan describes.

    Running branches continue from their checkpoints, finished ones are read
    back, missing ones are traced; ``on_done(branch, how)`` says which
    (``how``: ``"resumed"``, ``"traced"`` or ``"stored"``). ``start()`` gives the
    primary's guess, needed only if the primary had not a single point.
    ``stability`` must be given when the plan has a stability hook.
    """
    plan = read_file_attribute(path, PLAN_PREFIX + name)
    if plan is None:
        raise StoreError(f"{path} holds no tree named {name!r}; trees: {', '.join(tree_plans(path)) or 'none'}")
    plan = TreePlan.from_json(plan)
    if plan.finished:
        # nothing left to do: the branches as stored, without rebuilding anything
        out = []
        for name_ in list_branches(path):
            if belongs(name_, plan.name):
                branch = load(path, name_)
                branch.problem = problem
                if on_done:
                    on_done(branch, "stored")
                out.append(branch)
        return out
    if plan.stability is not None and stability is None:
        raise ProblemError(f"tree {name!r} was traced with a stability hook ({plan.stability}); pass it to resume")
    return _run_tree(problem, plan, path=path, start=start, force=False, resume=True, stability=stability,
                     callback=callback, on_done=on_done, log=log)


def _run_tree(problem, plan: TreePlan, *, path, start, force, resume, stability, callback, on_done, log):
    on_done = on_done or (lambda branch, how: None)
    trace_kw = dict(stability=stability, stability_every=plan.stability_every, callback=callback, **plan.options)
    existing = set(list_branches(path)) if (path is not None and resume) else set()

    def stream(name: str, begin, **kw) -> tuple[Branch, str]:
        """One branch streamed to ``path`` as ``name`` (or kept in memory), resumed if it was begun."""
        if path is None:
            return begin(None, name=name, **kw), "traced"
        if name in existing:
            branch, writer = open_for_resume(path, name)
            try:
                if branch.status == "running" and len(branch):
                    continue_branch(problem, branch, writer=writer, stability=stability,
                                    stability_every=plan.stability_every, callback=callback)
                    how = "resumed"
                else:
                    how = "stored"
            finally:
                writer.close()
            if how == "resumed" or branch.status != "running":
                return load(path, name), how
            # begun but not one point committed: trace it again
        begin(path, name=name, force=True if name in existing else force, **kw)
        return load(path, name), "traced"

    def primary_begin(p, **kw):
        u0 = start() if callable(start) else start
        if u0 is None:
            raise ContinuationError(f"the primary branch {plan.name!r} has no stored point and no start guess")
        return trace(problem, np.asarray(u0, dtype=np.float64), plan.param, path=p, params=plan.params,
                     bounds=plan.bounds, direction=plan.direction, **kw, **trace_kw)

    primary, how = stream(plan.name, primary_begin)
    primary.problem = problem
    on_done(primary, how)
    out = [primary]
    frontier = [primary]
    for _level in range(plan.depth if plan.switch != "none" else 0):
        next_frontier = []
        for parent in frontier:
            bps = parent.specials("bp")
            if plan.switch == "first":
                bps = bps[:1]
            for sp in bps:
                child_name = f"{parent.name}-{sp.label}"
                try:
                    starts = switch_at(parent, sp.label)
                except ProblemError as error:
                    if log:
                        log(f"no switch at {parent.name}:{sp.label}: {error}")
                    continue
                for k, st in enumerate(starts):
                    cname = child_name if len(starts) == 1 else f"{child_name}.{k + 1}"
                    child, how = _child(problem, st, cname, path, existing, force, stream, trace_kw, plan)
                    child.problem = problem
                    on_done(child, how)
                    out.append(child)
                    next_frontier.append(child)
        frontier = next_frontier
    if path is not None:
        write_file_attribute(path, PLAN_PREFIX + plan.name, dataclasses.replace(plan, finished=True).to_json())
    return out


def _child(problem, st: BranchStart, cname: str, path, existing, force, stream, trace_kw, plan):
    """The child ``cname`` from the switch start ``st``: both halves, joined (see the module docstring)."""
    fwd_name, bwd_name = half_names(cname)
    if path is not None and cname in existing:
        for half in (fwd_name, bwd_name):  # a kill between the join and the clean-up leaves them
            if half in existing:
                delete_branch(path, half)
        return load(path, cname), "stored"

    def half_begin(start):
        def begin(p, **kw):
            try:
                return trace(problem, start, path=p, bounds=plan.bounds, **kw, **trace_kw)
            except ContinuationError as error:
                # a half that cannot start is a failed branch without points; the tree goes on
                failed = Branch(start.param, tuple(problem.params), tuple(problem.measures), problem.n_unknowns,
                                name=kw.get("name", cname), description=problem.description, units=problem.units,
                                parent=start.parent, parent_point=start.parent_point,
                                status=BranchStatus.failure(str(error)), problem=problem)
                return failed
        return begin

    forward, how_f = stream(fwd_name, half_begin(st))
    backward, how_b = stream(bwd_name, half_begin(st.reversed()))
    joined = join_halves(backward, forward, name=cname)
    joined.parent, joined.parent_point = st.parent, st.parent_point
    hows = {how_f, how_b}
    how = "traced" if hows == {"traced"} else "stored" if hows == {"stored"} else "resumed"
    if path is not None:
        save_branch(joined, path, cname, force=True if force or cname in existing else False)
        delete_branch(path, fwd_name)
        delete_branch(path, bwd_name)
        joined = load(path, cname)
    return joined, how
