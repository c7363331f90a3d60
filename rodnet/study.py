"""Studies: trace a scene's branch, switch at its branch points, store everything.

:func:`trace_tree` is what ``rodnet trace`` and ``rodnet demo`` run: a primary
branch streamed to HDF5 as it is traced (a killed run keeps its points and can
be resumed), then, per ``switch``, the branches born at no, the first or every
located branch point, each traced in both directions from the junction and
stored as a child branch (``parent`` and ``parent_point`` set), recursively to
``depth`` levels.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable

import numpy as np

import continuation as C

__all__ = ["Progress", "trace_tree", "scene_options_for"]

# Continuation settings that work for the strip scenes (steps in the norm of (u, gamma)).
DEFAULT_OPTIONS = dict(ds=0.05, ds_min=1e-6, ds_max=0.5, tol=1e-12, max_points=1500, locate_tol=1e-8)


def scene_options_for(scene) -> dict:
    return dict(DEFAULT_OPTIONS)


class Progress:
    """A one-line progress display on a terminal (points, parameter, step); silent in pipes."""

    def __init__(self, param: str, units: str, stream=None, enabled: bool | None = None):
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.param = param
        self.units = units
        self.last = 0.0

    def __call__(self, branch, index):
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.last < 0.1:
            return
        self.last = now
        p = branch.point(index)
        v = p.params[branch.param]
        if self.units == "rad":
            v = math.degrees(v)
        self.stream.write(f"\r{branch.name or 'branch'}: {index + 1:5d} points  {self.param}={v:10.4f}  ds={p.step:.2e}   ")
        self.stream.flush()

    def done(self, branch):
        if self.enabled:
            self.stream.write(f"\r{branch.name}: {len(branch)} points, {branch.status}".ljust(70) + "\n")
            self.stream.flush()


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
    stability_every: int = 1,
    callback: Callable[[C.Branch, int], None] | None = None,
) -> list[C.Branch]:
    """Trace ``scene`` in ``param`` from ``start_value`` to ``end_value`` and switch at its branch points.

    Args:
        scene: a built scene (``scene.problem``, ``scene.start(value)``).
        param: continued parameter (radians for angles).
        start_value, end_value: the range; the branch starts at ``start_value``.
        path: HDF5 file to stream the branches into (``None``: keep in memory).
        name: name of the primary branch; children are named ``<parent>-<label>``.
        switch: ``"none"``, ``"first"`` or ``"all"`` branch points.
        depth: levels of switching (1: only the primary branch's points).
        force: replace branches of the same names in an existing file.
        stability: optional ``stability(u, params) -> int`` hook (e.g.
            :func:`rodnet.stability.stability_index`), evaluated every
            ``stability_every`` points and on both sides of each special point.
        callback: ``callback(branch, index)`` after every accepted point of every
            branch, besides the progress bar (e.g. progress reports of a sweep worker).

    Returns:
        All traced branches, the primary first.
    """
    if switch not in ("none", "first", "all"):
        raise C.ProblemError(f"--switch must be none, first or all, got {switch!r}")
    problem = scene.problem
    opts = {**scene_options_for(scene), **(options or {})}
    lo, hi = sorted((start_value, end_value))
    direction = 1 if end_value >= start_value else -1
    values = problem.param_values({**(params or {}), param: start_value})
    u0 = scene.start(start_value) if "start" in dir(scene) else None
    units = problem.units.get(param, "")
    bar = Progress(param, units, enabled=progress)
    if callback is not None:
        display = bar

        def bar(branch, index):
            display(branch, index)
            return callback(branch, index)  # a truthy value ends the branch (continuation.trace)

        bar.done = display.done
    primary = C.trace(problem, np.asarray(u0), param, path=path, name=name, force=force, callback=bar,
                      params=values, bounds=(lo, hi), direction=direction, stability=stability,
                      stability_every=stability_every, **opts)
    bar.done(primary)
    out = [primary]
    frontier = [primary]
    for level in range(depth if switch != "none" else 0):
        next_frontier = []
        for parent in frontier:
            bps = parent.specials("bp")
            if switch == "first":
                bps = bps[:1]
            for sp in bps:
                child_name = f"{parent.name}-{sp.label}"
                try:
                    starts = C.switch(parent, sp.label)
                except C.ProblemError as error:
                    if log:
                        log(f"no switch at {parent.name}:{sp.label}: {error}")
                    continue
                for k, st in enumerate(starts):
                    cname = child_name if len(starts) == 1 else f"{child_name}.{k + 1}"
                    child = C.trace_both(problem, st, bounds=(lo, hi), name=cname, stability=stability,
                                         stability_every=stability_every,
                                         callback=bar, **opts)
                    bar.done(child)
                    if path is not None:
                        child.save(path, cname, force=force)
                    out.append(child)
                    next_frontier.append(child)
        frontier = next_frontier
    return out
