"""Studies: trace a scene's branch, switch at its branch points, store everything.

:func:`trace_tree` is what ``rodnet trace`` and ``rodnet demo`` run: a primary
branch, then, per ``switch``, the branches born at no, the first or every
located branch point, each traced in both directions from the junction and
stored as a child branch (``parent`` and ``parent_point`` set), recursively to
``depth`` levels (:mod:`continuation.tree`). Every branch streams to the HDF5
file point by point with the tree's plan, and :func:`resume_file` (``rodnet
resume``) continues a killed run to the end an uninterrupted one reaches.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

import continuation as C
from continuation import tree
from continuation.store import list_branches, load, open_for_resume
from rodnet.progress import BranchProgress
from rodnet.scenes.registry import scene_from_description
from rodnet.scenes.scene import DEFAULT_OPTIONS  # the strip scenes' continuation settings, re-exported
from rodnet.stability import stability_index

__all__ = ["DEFAULT_OPTIONS", "Progress", "trace_tree", "resume_file", "stability_hook"]

Progress = BranchProgress
"""The branch progress display (:class:`rodnet.progress.BranchProgress`) under the name this module has exported."""


def stability_hook(scene, elements: int):
    """The stability hook of ``rodnet trace --stability`` at ``elements`` elements per strip
    (two resolutions, ``elements // 2`` and ``elements``, extrapolated)."""
    return stability_index(scene, elements=(max(elements // 2, 2), elements))


def trace_tree(
    scene,
    param: str,
    start_value: float,
    end_value: float,
    *,
    path=None,
    name: str = "main",
    switch: str = "none",
    depth: int = 1,
    force: bool = False,
    params: dict | None = None,
    options: dict | None = None,
    progress: bool | None = None,
    log: Callable[[str], None] | None = None,
    stability: Callable | None = None,
    stability_elements: int | None = None,
    stability_every: int = 1,
    callback: Callable[[C.Branch, int], None] | None = None,
) -> list[C.Branch]:
    """Trace ``scene`` in ``param`` from ``start_value`` to ``end_value`` and switch at its branch points.

    The tree (:func:`continuation.tree.trace_tree`) streams every branch to
    ``path``, children included, and stores its plan there, so
    :func:`resume_file` continues it after a kill to the same end.

    Args:
        scene: a built scene (``scene.problem``, ``scene.start(value)``).
        param: continued parameter (radians for angles).
        start_value, end_value: the range; the branch starts at ``start_value``.
        path: HDF5 file to stream the branches into (``None``: keep in memory).
        name: name of the primary branch; children are named ``<parent>-<label>``.
        switch: ``"none"``, ``"first"`` or ``"all"`` branch points.
        depth: levels of switching (1: only the primary branch's points).
        force: replace branches of the same names in an existing file.
        stability_elements: evaluate the number of unstable directions with
            :func:`stability_hook` at this many elements per strip (resumable).
        stability: or any ``stability(u, params) -> int`` hook (a resume must be given it again).
        stability_every: evaluate the hook every this many points (and on both sides
            of each special point).
        callback: ``callback(branch, index)`` after every accepted point of every
            branch, besides the progress bar (e.g. progress reports of a sweep worker).

    Returns:
        All traced branches, the primary first.
    """
    if switch not in ("none", "first", "all"):
        raise C.ProblemError(f"--switch must be none, first or all, got {switch!r}")
    if stability is not None and stability_elements is not None:
        raise C.ProblemError("give stability or stability_elements, not both")
    problem = scene.problem
    opts = {**DEFAULT_OPTIONS, **(options or {})}
    lo, hi = sorted((start_value, end_value))
    direction = 1 if end_value >= start_value else -1
    values = problem.param_values({**(params or {}), param: start_value})
    spec = None
    if stability_elements is not None:
        spec = {"elements": int(stability_elements)}
        stability = stability_hook(scene, int(stability_elements))
    elif stability is not None:
        spec = {"custom": getattr(stability, "__name__", "hook")}
    plan = tree.TreePlan(name=name, param=param, bounds=(float(lo), float(hi)), direction=direction,
                         params={k: float(v) for k, v in values.items()}, switch=switch, depth=depth,
                         options=opts, stability_every=stability_every, stability=spec,
                         description=dict(problem.description))
    bar, done = _displays(problem, param, progress, callback)
    return tree.trace_tree(problem, lambda: np.asarray(scene.start(start_value)), plan, path=path, force=force,
                           stability=stability, callback=bar, on_done=done, log=log)


def _displays(problem, param, progress, callback):
    """The per-point callback (progress bar and ``callback``) and the per-branch report."""
    display = BranchProgress(param, problem.units.get(param, ""), enabled=progress)

    def bar(branch, index):
        display(branch, index)
        return callback(branch, index) if callback is not None else None  # truthy: ends the branch

    return bar, lambda branch, how: display.done(branch)


def resume_file(path, branch: str | None = None, *, progress: bool | None = None,
                log: Callable[[str], None] | None = None,
                stability: Callable | None = None) -> list[tuple[C.Branch, str]]:
    """Continue what a killed run left in ``path``: every tree and every running branch, or only ``branch``.

    A tree (written by :func:`trace_tree` with a path) is continued whole: its
    running branches from their checkpoints, its children not yet started
    traced. A ``branch`` that belongs to a tree (its primary, a child
    ``main-B2`` or a half ``main-B2~forward``) resumes that tree. Any other
    running branch is continued alone.

    Returns:
        ``(branch, how)`` for every branch looked at, ``how`` one of ``"resumed"``,
        ``"traced"`` (had not started) or ``"stored"`` (was already finished).
    """

    plans = tree.tree_plans(path)
    names = list_branches(path)
    if branch is not None:
        owner = next((p for p in plans if tree.belongs(branch, p)), None)
        if owner is None and branch not in names:
            raise C.ProblemError(
                f"{path} has no branch {branch!r} and no tree it belongs to; branches: {', '.join(names) or 'none'}")
        chosen_trees = [owner] if owner is not None else []
        lone = [] if owner is not None else [branch]
    else:
        chosen_trees = list(plans)
        lone = [n for n in names if not any(tree.belongs(n, p) for p in plans)]
    out: list[tuple[C.Branch, str]] = []
    for name in chosen_trees:
        plan = plans[name]
        if plan.finished:  # nothing to rebuild: the stored branches
            tree.resume_tree(None, path, name, on_done=lambda b, how: out.append((b, how)))
            continue
        description = plan.description or _tree_description(path, plan, names)
        scene = scene_from_description(description)
        hook = stability
        if plan.stability is not None and hook is None:
            if "elements" not in plan.stability:
                raise C.ProblemError(f"tree {name!r} was traced with a stability hook of its own "
                                     f"({plan.stability}); resume it from Python with stability=...")
            hook = stability_hook(scene, int(plan.stability["elements"]))
        start_value = plan.bounds[0] if plan.direction > 0 else plan.bounds[1]
        bar, done = _displays(scene.problem, plan.param, progress, None)
        tree.resume_tree(scene.problem, path, name, start=lambda: np.asarray(scene.start(start_value)),
                         stability=hook, callback=bar, log=log,
                         on_done=lambda b, how: (done(b, how), out.append((b, how))))
    for name in lone:
        br, writer = open_for_resume(path, name)
        try:
            if br.status != "running":
                out.append((br, "stored"))
                continue
            scene = scene_from_description(br.description)
            bar, _ = _displays(scene.problem, br.param, progress, None)
            hook = stability
            if hook is None and np.any(br.stability >= 0):
                raise C.ProblemError(f"branch {name!r} was traced with a stability hook; resume it from Python "
                                     "with stability=... (or trace it as a tree, which stores its hook)")
            C.continue_branch(scene.problem, br, writer=writer, callback=bar, stability=hook)
        finally:
            writer.close()
        out.append((load(path, name), "resumed"))
    return out


def _tree_description(path, plan, names):
    """The scene description of a tree: its primary's, or (primary not begun) the plan's."""
    for n in names:
        if tree.belongs(n, plan.name):
            return load(path, n).description
    raise C.ProblemError(f"tree {plan.name!r} in {path} has no branch begun; trace it again")
