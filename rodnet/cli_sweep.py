"""``rodnet sweep``: many independent traces in parallel, gathered into one file (:mod:`rodnet.sweeps`).

Three ways to say what to run::

    rodnet sweep bigon --over w_over_t=1.2,1.5,2,4,8 --from 1 --to 60 --out b1.h5 --workers 2 --report epsilon
    rodnet sweep --tasks tasks.json --out sweep.h5 --scheduler tcp://10.0.0.5:8786
    rodnet sweep --rerun-failed --out b1.h5 --workers 2

A tasks file is a JSON list of objects ``{"name", "scene": {...}, "param", "from", "to",
"params", "options", "switch", "depth", "locus": {"point", "param2", "from", "to"}}``
with angles in degrees, like every command-line value. Running a sweep again skips
its complete tasks and reruns the failed ones.
"""

from __future__ import annotations

import io
import json
import math
import sys

from continuation.store import load
from rodnet.cli_options import add_scene_options, finite, scene_kwargs
from rodnet.errors import RodnetError
from rodnet.scenes.registry import SCENES, build_scene
from rodnet.sweeps import SweepError, Task, stored_tasks, sweep, validate

__all__ = ["add_sweep_parser", "cmd_sweep", "tasks_from_cli_json"]


def _split_over(text: str):

    name, eq, values = text.partition("=")
    name = name.strip().replace("-", "_")
    if not eq or not name or not values.strip():
        raise SweepError(f"--over {text!r}: expected NAME=V1,V2,... (e.g. w_over_t=1.2,1.5,2)")
    out = []
    for v in values.split(","):
        try:
            x = float(v)
        except ValueError:
            raise SweepError(f"--over {text!r}: {v.strip()!r} is not a number") from None
        if not math.isfinite(x):
            raise SweepError(f"--over {text!r}: {v.strip()!r} is not a finite number")
        out.append(int(x) if name in ("segments", "steps") and x == int(x) else x)
    return name, out


def _parse_locus(text: str):
    """``LABEL:PARAM2=A,B`` -> (label, param2, a, b)."""

    label, colon, rest = text.partition(":")
    param2, eq, rng = rest.partition("=")
    parts = rng.split(",")
    if not (colon and eq and label and param2 and len(parts) == 2):
        raise SweepError(f"--locus {text!r}: expected LABEL:PARAM2=FROM,TO (e.g. B1:w_over_t=1,10)")
    try:
        a, b = (float(x) for x in parts)
    except ValueError:
        raise SweepError(f"--locus {text!r}: FROM and TO must be numbers") from None
    return label, param2.replace("-", "_"), a, b


def _internal(problem, name: str, value: float) -> float:
    return math.radians(value) if problem.units.get(name, "") == "rad" else float(value)


def tasks_from_cli_json(items) -> list:
    """:class:`rodnet.sweeps.Task` s from a tasks file's JSON (angles in degrees)."""

    if not isinstance(items, list) or not items:
        raise SweepError("a tasks file must hold a non-empty JSON list of task objects")
    out = []
    for k, d in enumerate(items):
        if not isinstance(d, dict):
            raise SweepError(f"task {k} of the tasks file is not a JSON object")
        allowed = {"name", "scene", "param", "from", "to", "params", "options", "switch", "depth", "locus"}
        unknown = set(d) - allowed
        if unknown:
            raise SweepError(f"task {d.get('name', k)!r}: unknown keys {sorted(unknown)}; valid keys: {', '.join(sorted(allowed))}")
        missing = {"name", "scene", "from", "to"} - set(d)
        if missing:
            raise SweepError(f"task {d.get('name', k)!r}: missing {', '.join(sorted(missing))}")
        param = d.get("param", "gamma")
        raw = Task(name=d["name"], scene=d["scene"], param=param, start=float(d["from"]), end=float(d["to"]))
        problem = validate(raw).problem
        locus = d.get("locus")
        if locus is not None:
            if not isinstance(locus, dict) or {"point", "param2", "from", "to"} - set(locus):
                raise SweepError(f"task {d['name']!r}: locus needs point, param2, from and to")
            locus = {"point": locus["point"], "param2": locus["param2"],
                     "start": _internal(problem, locus["param2"], locus["from"]),
                     "end": _internal(problem, locus["param2"], locus["to"]),
                     **({"options": locus["options"]} if "options" in locus else {})}
        out.append(Task(
            name=d["name"], scene=d["scene"], param=param,
            start=_internal(problem, param, d["from"]), end=_internal(problem, param, d["to"]),
            params={k_: _internal(problem, k_, v) for k_, v in (d.get("params") or {}).items()},
            options=d.get("options") or {}, switch=d.get("switch", "none"), depth=int(d.get("depth", 1)),
            locus=locus,
        ))
    return out


def _tasks_from_args(args) -> list:

    if args.scene is None:
        raise SweepError("give a SCENE with --over, or --tasks FILE, or --rerun-failed")
    if args.over is None:
        raise SweepError(f"sweep {args.scene}: say what varies with --over NAME=V1,V2,... (or use --tasks FILE)")
    if getattr(args, "from") is None or args.to is None:
        raise SweepError("--from and --to are required with --over")
    name, values = _split_over(args.over)
    try:
        base = {k: v for k, v in scene_kwargs(args).items() if v is not None}
    except RodnetError as error:  # a CliError, a network file that cannot be read: reported as a sweep error
        raise SweepError(str(error)) from None
    tasks = []
    locus = _parse_locus(args.locus) if args.locus else None
    for v in values:
        try:
            scene = build_scene(args.scene, **{**base, name: v})
        except RodnetError as error:  # an option value the scene refuses
            raise SweepError(f"--over {name}={v:g}: {error}") from None
        problem = scene.problem
        if args.param not in problem.params:
            raise SweepError(f"--param {args.param!r} is not a parameter of {args.scene}; it has: {', '.join(problem.params)}")
        loc = None
        if locus is not None:
            label, param2, a, b = locus
            if param2 not in problem.params:
                raise SweepError(f"--locus: {param2!r} is not a parameter of {args.scene}; it has: {', '.join(problem.params)}")
            loc = {"point": label, "param2": param2, "start": _internal(problem, param2, a),
                   "end": _internal(problem, param2, b)}
        tasks.append(Task(
            name=f"{name}={v:g}", scene={**problem.description, **({"cells": base["cells"]} if "cells" in base else {})},
            param=args.param,
            start=_internal(problem, args.param, getattr(args, "from")), end=_internal(problem, args.param, args.to),
            switch=args.switch, depth=args.depth, locus=loc,
        ))
    return tasks


def _summary(report, tasks, stream=None, measures=()) -> dict:
    stream = stream or sys.stdout

    rows = []
    on_file = load(report.path)
    for t in tasks:
        br = on_file.get(t.name)
        r = report.results.get(t.name)
        status = "complete (skipped)" if t.name in report.skipped else (r.status if r else "?")
        first = None
        if br is not None:
            bps = br.specials("bp")
            if bps:
                v = bps[0].params[br.param]
                first = {"label": bps[0].label, br.param: math.degrees(v) if br.units.get(br.param) == "rad" else v}
                for m in measures:
                    if m not in bps[0].measures:
                        raise SweepError(f"--report {m!r} is not a measure of branch {br.name!r}; it has: "
                                       f"{', '.join(bps[0].measures)}")
                    x = bps[0].measures[m]
                    first[m] = math.degrees(x) if br.units.get(m) == "rad" else x
        rows.append({"task": t.name, "status": status, "points": len(br) if br is not None else 0,
                     "first_bp": first, "seconds": None if r is None else round(r.seconds, 3),
                     "worker": None if r is None else r.worker})
    width = max([4] + [len(r["task"]) for r in rows])
    extra = "".join(f"  {m:>12}" for m in measures)
    print(f"{'task':<{width}}  {'points':>6}  {'first bp':>16}{extra}  {'seconds':>8}  status", file=stream)
    for r in rows:
        fb = r["first_bp"]
        fbs = "-" if not fb else f"{fb['label']} {[v for k, v in fb.items() if k != 'label'][0]:.8g}"
        ms = "".join(f"  {fb[m]:>12.6g}" if fb else f"  {'-':>12}" for m in measures)
        sec = "-" if r["seconds"] is None else f"{r['seconds']:.2f}"
        print(f"{r['task']:<{width}}  {r['points']:>6}  {fbs:>16}{ms}  {sec:>8}  {r['status']}", file=stream)
    return {"file": report.path, "seconds": report.seconds, "tasks": rows}


def cmd_sweep(args) -> int:

    if args.rerun_failed:
        if args.tasks or args.over or args.scene:
            raise SweepError("--rerun-failed takes its tasks from --out; give no SCENE, --over or --tasks")
        tasks, _ = stored_tasks(args.out)
    elif args.tasks:
        if args.scene or args.over:
            raise SweepError("give either --tasks FILE or SCENE --over ..., not both")
        try:
            with open(args.tasks) as fh:
                items = json.load(fh)
        except FileNotFoundError:
            raise SweepError(f"tasks file {args.tasks} does not exist") from None
        except json.JSONDecodeError as error:
            raise SweepError(f"tasks file {args.tasks} is not valid JSON ({error})") from None
        tasks = tasks_from_cli_json(items)
    else:
        tasks = _tasks_from_args(args)
    for m in args.report or ():

        for t in tasks:
            measures = validate(t).problem.measures
            if m not in measures:
                raise SweepError(f"--report {m!r} is not a measure of task {t.name!r}; it has: {', '.join(measures)}")
    report = sweep(tasks, args.out, workers=args.workers, scheduler=args.scheduler, force=args.force)
    if args.json:

        out = _summary(report, tasks, stream=io.StringIO(), measures=args.report or ())
        json.dump(out, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        _summary(report, tasks, measures=args.report or ())
        where = f"Dask at {args.scheduler}" if args.scheduler else (
            "this process" if args.workers == 0 else f"{args.workers} worker process{'es' if args.workers > 1 else ''}")
        print(f"{len(report.results)} run, {len(report.skipped)} skipped, {len(report.failed)} failed "
              f"in {report.seconds:.1f} s on {where} -> {args.out}")
    return 0 if not report.failed else 1


def add_sweep_parser(sub) -> None:
    """Add ``rodnet sweep`` to the command line's subparsers."""
    p = sub.add_parser("sweep", help="many independent traces in parallel (--workers N | --scheduler ADDRESS)")

    p.add_argument("scene", nargs="?", choices=sorted(SCENES), help="scene of every task (with --over)")
    p.add_argument("--over", metavar="NAME=V1,V2,...", help="one task per value of a scene option or parameter")
    p.add_argument("--tasks", metavar="FILE.json", help="a JSON list of tasks (angles in degrees)")
    p.add_argument("--rerun-failed", action="store_true",
                   help="rerun the tasks recorded in --out that are not complete")
    add_scene_options(p)
    p.add_argument("--param", default="gamma", help="continued parameter (default gamma)")
    p.add_argument("--from", type=finite, default=None, help="start value (degrees for angles)")
    p.add_argument("--to", type=finite, default=None, help="end value (degrees for angles)")
    p.add_argument("--switch", choices=["none", "first", "all"], default="none")
    p.add_argument("--depth", type=int, default=1)
    p.add_argument("--locus", metavar="LABEL:PARAM2=FROM,TO", default=None,
                   help="also follow a special point of each primary branch, e.g. B1:w_over_t=1,10")
    p.add_argument("--out", required=True, help="HDF5 file gathering every branch (created or extended)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=1,
                       help="local worker processes (default 1; 0 runs the tasks in this process)")
    where.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="run on a Dask distributed cluster, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--force", action="store_true", help="rerun tasks that are complete in the file too")
    p.add_argument("--report", metavar="MEASURE", action="append",
                   help="also print this measure at each task's first branch point (repeatable; degrees for angles)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_sweep)
