"""The ``rodnet`` command line.

Angles are degrees here and in ``info``; files store radians. Every error a
person can cause (a bad option, a missing or foreign file, a missing branch,
an ill-posed network) ends with one line on stderr and exit status 2 — never a
traceback — and no existing file is replaced without ``--force``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import threading
import time
from importlib.metadata import PackageNotFoundError, version

import numpy as np

import continuation as C
import rodnet.stability as stab
from continuation.join import join_halves
from continuation.errors import EngineError
from continuation.store import list_branches, load, save_branch
from continuation.tree import tree_plans
from rodnet.cli_options import (
    CliError,
    add_scene_options,
    check_rigidity_options,
    finite,
    positive_int,
    scene_kwargs,
    value_list,
)
from rodnet.cli_sweep import add_sweep_parser
from rodnet.errors import RodnetError
from rodnet.plot import diagram
from rodnet.progress import BranchProgress
from rodnet.render import render_mode, render_shape
from rodnet.scenes.registry import build_scene, scene_from_description
from rodnet.studies.census import census
from rodnet.study import DEFAULT_OPTIONS, resume_file, trace_tree

__all__ = ["main"]

EXIT_USAGE = 2


class _Formatter(argparse.HelpFormatter):
    """Shows each option's default (unless it has none or states it)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (action.default not in (None, False, argparse.SUPPRESS) and "default" not in text
                and action.option_strings):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: what is wrong and where to read more."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _version() -> str:
    try:
        return version("rodnet")
    except PackageNotFoundError:
        return "unknown"


def _check_domain(problem, name: str, *values_display: float, what: str = "value"):
    """Refuse a value of ``name`` outside the problem's domain of it (degrees for angles)."""
    dom = getattr(problem, "domains", {}).get(name)
    if dom is None:
        return
    lo, hi = (_to_display(problem.units, name, v) for v in dom)
    for v in values_display:
        if not lo <= v <= hi:
            unit = _display_unit(problem.units, name)
            raise CliError(f"{what} {name}={v:g}{unit} is outside the valid range [{lo:g}, {hi:g}]{unit}")


def _to_internal(problem, name: str, value: float) -> float:
    return math.radians(value) if problem.units.get(name, "") == "rad" else value


def _to_display(units: dict, name: str, value: float) -> float:
    return math.degrees(value) if units.get(name, "") == "rad" else value


def _refuse_clobber(path: str, force: bool, what: str = "output file"):
    if os.path.exists(path) and not force:
        raise CliError(f"{what} {path} exists; pass --force to replace it or choose another name")


# -- commands ---------------------------------------------------------------------------------
def cmd_trace(args) -> int:
    kw = scene_kwargs(args)
    scene = build_scene(args.scene, **kw)
    problem = scene.problem
    if args.param not in problem.params:
        raise CliError(f"--param {args.param!r} is not a parameter of {args.scene}; it has: {', '.join(problem.params)}")
    _check_out(args.out, args.force, args.branch)
    unit = _display_unit(problem.units, args.param)
    if getattr(args, "from") == args.to:
        raise CliError(f"--from and --to are both {args.to:g}{unit}; give a range to trace over")
    _check_domain(problem, args.param, getattr(args, "from"), args.to, what="--from/--to")
    a = _to_internal(problem, args.param, getattr(args, "from"))
    b = _to_internal(problem, args.param, args.to)
    options = {}
    if args.at is not None:
        _check_domain(problem, args.param, *args.at, what="--at")
        options["user_values"] = [_to_internal(problem, args.param, v) for v in args.at]
    branches = trace_tree(scene, args.param, a, b, path=args.out, name=args.branch, switch=args.switch,
                          options=options,
                          depth=args.depth, force=args.force, log=lambda m: print(m, file=sys.stderr),
                          stability_elements=args.stability_elements if args.stability else None,
                          stability_every=args.stability_every)
    _print_specials(branches)
    failed = [br for br in branches if br.status.failed]
    for br in failed:
        print(f"failed: {br.name} ({br.status.reason})", file=sys.stderr)
    if args.stability:
        for br in branches:
            print(f"{br.name}: unstable directions {_runs_text(stability_runs(br))} ({br.param}{_unit_suffix(br)})")
    return 0 if not failed else 1


def _check_out(path: str, force: bool, branch: str):
    """An existing file may gain branches, but an existing branch is never replaced without --force."""
    if os.path.exists(path):
        names = list_branches(path)  # StoreError for a foreign or broken file
        if branch in names and not force:
            raise CliError(f"branch {branch!r} already exists in {path}; pass --force to replace it or use --branch")


def _print_specials(branches, stream=None):
    stream = stream or sys.stdout
    rows = []
    for br in branches:
        for sp in br.special:
            if sp.kind == "end":
                continue
            x = _to_display(br.units, br.param, sp.params[br.param])
            ms = {k: _to_display(br.units, k, v) for k, v in sp.measures.items()}
            rows.append((br.name, sp.label, sp.kind, sp.multiplicity, br.param, x, ms, sp.info.get("mode", "")))
    if not rows:
        print("no special points", file=stream)
        return
    mnames = [k for k in rows[0][6] if k in ("alpha", "epsilon", "theta")] or list(rows[0][6])[:3]
    head = (f"{'branch':<18} {'label':<6} {'kind':<5} {'mult':>4} {'param':<10} {'value':>14} "
            + " ".join(f"{m:>12}" for m in mnames) + "  mode")
    print(head, file=stream)
    for name, label, kind, mult, param, x, ms, mode in rows:
        unit = "deg" if branches[0].units.get(param, "") == "rad" else ""
        print(f"{name:<18} {label:<6} {kind:<5} {mult:>4} {param + ('/' + unit if unit else ''):<10} {x:>14.8f} "
              + " ".join(f"{ms.get(m, float('nan')):>12.6f}" for m in mnames) + f"  {mode}", file=stream)


def _unit_suffix(br) -> str:
    return _display_unit(br.units, br.param)


def _display_unit(units: dict, name: str) -> str:
    """`` deg`` for an angle (shown in degrees), else nothing."""
    return " deg" if units.get(name, "") == "rad" else ""


def stability_runs(br) -> list[dict]:
    """Runs of equal index along the branch, bounded by its located points:
    ``[{"index", "from", "to", "min", "max", "points"}]`` in branch order (display units).

    The index is known at the points where it was evaluated and, at a special point
    traced with stability, just before and just after it (``info["stability_sides"]``;
    at the point itself an eigenvalue is zero). A run extends to the special point
    where the index changes, so consecutive runs share that point's parameter value;
    where the index changes between two evaluated points without a located point
    between them, each run ends at its last evaluated point. ``points`` counts the
    evaluations in the run. (A branch that turns back has runs whose ``from``/``to``
    do not bound it.)
    """
    stab = br.stability
    x = br.params[br.param] if len(br) else []
    sides = {sp.index: sp.info["stability_sides"] for sp in br.special
             if sp.kind in ("bp", "fold") and len(sp.info.get("stability_sides", ())) == 2}
    runs: list[dict] = []

    def extend(k: int, v: float, counted: bool, bounded: bool = False):
        if runs and runs[-1]["index"] == k and not runs[-1].get("_closed"):
            r = runs[-1]
            r["to"], r["min"], r["max"] = v, min(r["min"], v), max(r["max"], v)
        else:
            if runs and not bounded:
                runs[-1]["_closed"] = True
            runs.append({"index": k, "from": v, "to": v, "min": v, "max": v, "points": 0})
        runs[-1]["points"] += int(counted)

    for i in range(len(br)):
        v = _to_display(br.units, br.param, float(x[i]))
        if i in sides:
            before, after = (int(k) for k in sides[i])
            if before >= 0:
                extend(before, v, True)
            if after >= 0:
                # the next run starts at the located point
                if runs and runs[-1]["index"] != after:
                    runs[-1]["_closed"] = True
                extend(after, v, True, bounded=True)
            continue
        if stab[i] >= 0:
            extend(int(stab[i]), v, True)
    for r in runs:
        r.pop("_closed", None)
    return runs


def _runs_text(runs) -> str:
    return ", ".join(f"{r['index']} on [{r['min']:.6g}, {r['max']:.6g}]" for r in runs) or "unknown"


def cmd_info(args) -> int:
    branches = load(args.file)
    out = {"branches": []}
    for name, br in branches.items():
        specials = []
        for sp in br.special:
            specials.append({
                "kind": sp.kind, "label": sp.label, "index": sp.index, "multiplicity": sp.multiplicity,
                "params": {k: _to_display(br.units, k, v) for k, v in sp.params.items()},
                "measures": {k: _to_display(br.units, k, v) for k, v in sp.measures.items()},
                **({"mode": sp.info["mode"]} if "mode" in sp.info else {}),
                # the width of the bracket the point was located in (its error bound), and how it
                # was located when not by its own test function
                **({"located_within": _to_display(br.units, br.param, sp.info["located_within"])}
                   if "located_within" in sp.info else {}),
                **({"located": sp.info["located"]} if "located" in sp.info else {}),
            })
        stab = br.stability
        out["branches"].append({
            "name": name, "param": br.param, "points": len(br), "status": br.status,
            "parent": br.parent or None, "parent_point": br.parent_point,
            "range": [_to_display(br.units, br.param, float(v)) for v in
                      ((br.params[br.param].min(), br.params[br.param].max()) if len(br) else (math.nan, math.nan))],
            "stability_known": int((stab >= 0).sum()),
            "stability": stability_runs(br),
            "special": specials,
        })
    if args.json:
        json.dump(out, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    for b in out["branches"]:
        parent = f"  parent {b['parent']}[{b['parent_point']}]" if b["parent"] else ""
        lo, hi = b["range"]
        unit = _unit_suffix(branches[b["name"]])
        where = f"{b['points']} points, {b['param']} in [{lo:.6g}, {hi:.6g}]{unit}" if b["points"] else "no points"
        print(f"{b['name']}: {where}, {b['status']}{parent}")
        if b["stability"]:
            print(f"   unstable directions ({b['stability_known']} points known): {_runs_text(b['stability'])}{unit}")
        for sp in b["special"]:
            value = sp["params"][b["param"]]
            extra = f" x{sp['multiplicity']}" if sp["kind"] == "bp" and sp["multiplicity"] > 1 else ""
            mode = f"  {sp['mode']}" if sp.get("mode") else ""
            within = f" (+-{sp['located_within']:.1e})" if sp.get("located_within") else ""
            print(f"   {sp['label']:<6} {sp['kind']:<5}{extra:<3} {b['param']} = {value:.8g}{unit}{within}{mode}")
            if sp.get("located"):
                print(f"          {sp['located']}")
    unfinished = _unfinished(args.file, out["branches"])
    if unfinished:
        print(f"interrupted ({', '.join(unfinished)}): `rodnet resume {args.file}` continues it")
    return 0


def _unfinished(path, branches) -> list[str]:
    """Branches still running and trees whose plan is not carried out to the end (names)."""
    names = [b["name"] for b in branches if b["status"] == "running"]
    for plan in tree_plans(path).values():
        if plan.name not in {b["name"] for b in branches}:
            names.append(f"tree {plan.name}, not begun")
        elif not plan.finished and plan.name not in names:
            names.append(f"tree {plan.name}, not finished")
    return names


def cmd_plot(args) -> int:
    import matplotlib  # imported here: the Agg backend (no display) is chosen before pyplot is loaded

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    _refuse_clobber(args.out, args.force)
    branches = load(args.file)
    names = args.branch or list(branches)
    missing = [n for n in names if n not in branches]
    if missing:
        raise CliError(f"{args.file} has no branch {missing[0]!r}; it has: {', '.join(branches)}")
    sel = [branches[n] for n in names]
    for name in (args.x, args.y):
        sel[0].values(name)  # a LabelError (an error of input) for a name the branch lacks
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    diagram(sel, args.x, args.y, ax=ax)
    fig.tight_layout()
    fig.savefig(args.out, dpi=130)
    print(f"wrote {args.out}")
    return 0


def _point_at(branch, at: str):
    """Row of ``branch`` for ``--at LABEL`` or ``--at NAME=VALUE[#K]`` (degrees for angles).

    ``NAME=VALUE`` picks the stored point nearest the K-th place (along the branch,
    default the first) where ``NAME`` passes ``VALUE``; a value the branch never
    reaches is refused with its range, and a value passed several times is named.
    """
    if "=" not in at:
        return branch.find(at).index, None
    name, _, value = at.partition("=")
    value, _, which = value.partition("#")
    try:
        v = float(value)
    except ValueError:
        raise CliError(f"--at {at!r}: {value!r} is not a number") from None
    try:
        k = int(which) if which else 1
    except ValueError:
        raise CliError(f"--at {at!r}: after '#' comes the number of the crossing (1, 2, ...)") from None
    vals = branch.values(name)
    unit = _display_unit(branch.units, name)
    v_int = math.radians(v) if unit else v
    lo, hi = float(np.min(vals)), float(np.max(vals))
    tol = 1e-9 * max(1.0, abs(v_int))
    if not (lo - tol <= v_int <= hi + tol):
        raise CliError(f"--at {at!r}: branch {branch.name!r} has {name} only in "
                       f"[{_to_display(branch.units, name, lo):.6g}, {_to_display(branch.units, name, hi):.6g}]{unit}")
    located = [sp.index for sp in branch.special
               if sp.kind == "user" and name in sp.params and abs(sp.params[name] - v_int) <= tol]
    d = vals - v_int
    # the places where the branch passes v: the intervals [i, i+1] whose ends straddle it
    places = [i for i in range(len(d) - 1) if d[i] == 0.0 or d[i] * d[i + 1] < 0] or [int(np.argmin(np.abs(d)))]
    if len(d) and d[-1] == 0.0 and (len(d) - 1) not in places:
        places.append(len(d) - 1)
    if not 1 <= k <= len(places):
        raise CliError(f"--at {at!r}: branch {branch.name!r} passes {name}={v:g}{unit} {len(places)} time(s)")
    i = places[k - 1]
    if i + 1 < len(d) and abs(d[i + 1]) < abs(d[i]):
        i += 1
    if len(located) == len(places):  # the trace located the point there (--at): use it
        i = sorted(located)[k - 1]
    if len(places) > 1:
        rows = ", ".join(f"#{j + 1} near row {p}" for j, p in enumerate(places))
        print(f"branch {branch.name!r} passes {name}={v:g}{unit} {len(places)} times ({rows}); "
              f"using #{k} (choose with --at {name}={value}#K)", file=sys.stderr)
    return i, (name, v_int)


def cmd_render(args) -> int:
    import matplotlib  # imported here: the Agg backend (no display) is chosen before pyplot is loaded

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    _refuse_clobber(args.out, args.force)
    br = load(args.file, args.branch)
    index, target = _point_at(br, args.at)
    scene = scene_from_description(br.description)
    pt = br.point(index)
    u, params = pt.u, dict(pt.params)
    if target is not None and target[0] in params and target[0] == br.param:
        # solve exactly at the requested parameter value, from the nearest stored point
        trial = dict(params)
        trial[target[0]] = target[1]
        res = C.newton(scene.problem, u, trial)
        if bool(res.converged):
            u, params = np.asarray(res.u), trial
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")
    title = ", ".join(f"{k}={_to_display(br.units, k, v):.4g}" for k, v in params.items())
    if args.mode is not None:
        res = stab.stability(scene, (u, params), n_modes=max(args.mode, 1))
        render_mode(scene, (u, params), res, args.mode - 1, ax=ax,
                    title=f"{br.name}: {title}\nmode {args.mode}: eigenvalue {res.eigenvalues[args.mode - 1]:.4g}, "
                          f"index {res.index}")
    else:
        render_shape(scene, u, params, ax=ax, title=f"{br.name}: {title}")
    fig.savefig(args.out, dpi=130)
    print(f"wrote {args.out}")
    return 0


def cmd_locus(args) -> int:
    br = load(args.file, args.branch)
    scene = scene_from_description(br.description)
    problem = scene.problem
    br.problem = problem
    if args.param2 not in problem.params:
        raise CliError(f"--param2 {args.param2!r} is not a parameter of this scene; it has: {', '.join(problem.params)}")
    sp = br.find(args.point)
    a = _to_internal(problem, args.param2, getattr(args, "from"))
    b = _to_internal(problem, args.param2, args.to)
    out = args.out or args.file
    name = args.name or f"{br.name}-{args.point}-locus"
    _check_out(out, args.force, name)
    start_v = sp.params[args.param2]
    lo, hi = sorted((a, b))
    branches = []
    for direction in (1, -1):
        opts = {k: v for k, v in DEFAULT_OPTIONS.items()}
        part = C.locus(br, args.point, args.param2, bounds=(lo, hi), direction=direction,
                       callback=BranchProgress(args.param2, problem.units.get(args.param2, "")),
                       second_derivatives=args.method, **opts)
        branches.append(part)

    joined = join_halves(branches[1], branches[0], name=name)
    joined.parent, joined.parent_point = br.name, sp.index
    save_branch(joined, out, name, force=args.force)
    p1 = br.param
    print(f"locus of {br.name}:{args.point} in ({p1}, {args.param2}): {len(joined)} points, {joined.status} "
          f"(started at {args.param2}={_to_display(problem.units, args.param2, start_v):.6g}) -> {out}:{name}")
    return 0


def cmd_resume(args) -> int:
    done = resume_file(args.file, args.branch, log=lambda m: print(m, file=sys.stderr))
    if all(how == "stored" for _, how in done):
        print(f"{args.file}: nothing to resume (every branch is finished: "
              f"{', '.join(f'{br.name} {br.status}' for br, _ in done) or 'none'})")
        return 0
    words = {"resumed": "resumed", "traced": "traced (had not started)", "stored": "already finished"}
    for br, how in done:
        print(f"{br.name}: {words[how]}; {len(br)} points, {br.status}")
    _print_specials([br for br, _ in done])
    failed = [br.name for br, _ in done if br.status.failed]
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 0 if not failed else 1


def cmd_demo(args) -> int:
    import matplotlib  # imported here: the Agg backend (no display) is chosen before pyplot is loaded

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    os.makedirs(args.out, exist_ok=True)
    h5 = os.path.join(args.out, "bigon.h5")
    png = os.path.join(args.out, "bigon.png")
    for path in (h5, png):
        _refuse_clobber(path, args.force)
    if args.force and os.path.exists(h5):
        os.remove(h5)
    t0 = time.perf_counter()
    scene = build_scene("bigon", w_over_t=2.0)
    # the pictures' sampling kernel compiles on a second thread while the trace runs (XLA
    # compiles without holding the GIL): from an empty cache it would otherwise come after
    g0 = math.radians(1.0)
    drawer = threading.Thread(target=scene.centerlines, args=(scene.start(g0), scene.params(gamma=g0)), daemon=True)
    drawer.start()
    branches = trace_tree(scene, "gamma", g0, math.radians(180.0), path=h5, name="main",
                          switch="all", depth=1, log=lambda m: print(m, file=sys.stderr))
    elapsed = time.perf_counter() - t0
    drawer.join()
    fig = plt.figure(figsize=(11, 7.5))
    ax1 = fig.add_subplot(2, 3, (1, 2))
    ax2 = fig.add_subplot(2, 3, 3)
    diagram(branches, "gamma", "alpha", ax=ax1)
    diagram(branches, "gamma", "epsilon", ax=ax2, legend=False)
    ax1.set_title("bigon, w/t = 2: tangent angle")
    ax2.set_title("elastic energy")
    shown = []
    primary = branches[0]
    for br, target in ((primary, 30.0), *((child, at) for child, at in zip(branches[1:3], (90.0, 120.0)))):
        g = np.degrees(br.params["gamma"])
        half = br.measures["alpha"] >= 0  # the alpha >= 0 half of a switched branch
        i = int(np.argmin(np.where(half, np.abs(g - target), np.inf)))
        shown.append((br, i))
    for k, (br, i) in enumerate(shown):
        ax = fig.add_subplot(2, 3, 4 + k, projection="3d")
        pt = br.point(i)
        render_shape(scene, pt.u, pt.params, ax=ax,
                     title=f"{br.name} at γ = {math.degrees(pt.params['gamma']):.1f}°")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    _print_specials(branches)
    print(f"traced {sum(len(b) for b in branches)} points on {len(branches)} branches in {elapsed:.1f} s; "
          f"wrote {h5} and {png}")
    return 0


# -- parser -----------------------------------------------------------------------------------
def cmd_discover(args) -> int:
    if args.scene != "ring":
        raise CliError(f"discover knows the ring scene only, not {args.scene!r}")
    check_rigidity_options(args)
    if args.singular < 0:
        raise CliError(f"--singular {args.singular}: give 0 or more directions")
    n = args.n if args.n is not None else 6
    if n < 2:
        raise CliError(f"--n {n}: a ring has at least 2 cells")
    w = args.w_over_t if args.w_over_t is not None or args.a is not None else 8.0
    if not 0.0 < args.at < 180.0:
        raise CliError(f"--at {args.at:g} deg: gamma must lie in (0, 180) deg")
    if os.path.exists(args.out):
        taken = [b for b in list_branches(args.out) if b.startswith(f"{args.prefix}-")]  # StoreError for a foreign file
        if taken and not args.force:
            raise CliError(f"{args.out} already holds {', '.join(taken)}; pass --force to replace them or use --prefix")
    if args.connect_depth < 0:
        raise CliError(f"--connect-depth {args.connect_depth}: give 0 or more levels of branch-point switching")
    if not 0.0 < args.connect_from < args.at:
        raise CliError(f"--connect-from {args.connect_from:g} deg: it must lie in (0, --at = {args.at:g}) deg")
    connect_to = args.at if args.connect_to is None else args.connect_to
    if not args.at <= connect_to < 180.0:
        raise CliError(f"--connect-to {connect_to:g} deg: it must lie in [--at = {args.at:g}, 180) deg")
    result = census(n, w, math.radians(args.at), a=args.a, b=args.b, segments=args.segments or 2,
                    steps=args.steps or 8, n_singular=args.singular, rounds=args.rounds,
                    stability=not args.no_stability, flips=not args.no_flips,
                    connect_depth=None if args.no_continuation else args.connect_depth,
                    connect_from=math.radians(args.connect_from), connect_to=math.radians(connect_to),
                    max_branches=args.max_branches,
                    log=lambda m: print(m, file=sys.stderr))
    names = result.save(args.out, force=args.force, prefix=args.prefix)
    print(result.table())
    summ = result.summary()
    print(f"{len(names)} states written to {args.out}; {summ['newton_solves']} Newton solves "
          f"({summ['newton_iterations']} iterations), search {summ['wall_time_s']:.1f} s, "
          f"census {summ['census_wall_time_s']:.1f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="rodnet", description="Continuation of equilibria of elastic strip networks.")
    ap.add_argument("--version", action="version", version=f"rodnet {_version()}")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="the w/t = 2 bigon diagram -> bigon.h5, bigon.png")
    p.add_argument("--out", default=".", help="output directory (default: current)")
    p.add_argument("--force", action="store_true", help="replace existing bigon.h5 / bigon.png")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("trace", help="trace a branch of a scene, optionally switching at branch points")
    p.add_argument("scene", choices=["bigon", "column", "ring", "hinged-arm", "network"], help="scene to build")
    p.add_argument("--file", default=None, help="network scene: the network description (JSON or TOML)")
    add_scene_options(p)
    p.add_argument("--ends", choices=["clamped-free", "clamped-sliding"], default=None,
                   help="column scene: the supports (default clamped-free)")
    p.add_argument("--param", default="gamma", help="continued parameter")
    p.add_argument("--from", type=finite, required=True, help="start value (degrees for angles)")
    p.add_argument("--to", type=finite, required=True, help="end value (degrees for angles)")
    p.add_argument("--switch", choices=["none", "first", "all"], default="none",
                   help="trace the branches crossing at no, the first or every located branch point")
    p.add_argument("--depth", type=positive_int, default=1, help="levels of branch switching")
    p.add_argument("--at", type=value_list, default=None, metavar="V1,V2,...",
                   help="locate a point exactly at each of these values of --param on every branch that passes "
                        "it (user points U1, U2, ...; degrees for angles)")
    p.add_argument("--out", required=True, help="HDF5 file (created or extended)")
    p.add_argument("--branch", default="main", help="name of the primary branch (children: <name>-B1, ...)")
    p.add_argument("--force", action="store_true", help="replace branches of the same name")
    p.add_argument("--stability", action="store_true",
                   help="store the number of unstable directions (rodnet.stability) along every branch")
    p.add_argument("--stability-every", type=positive_int, default=1,
                   help="evaluate stability every K points (and always beside special points)")
    p.add_argument("--stability-elements", type=positive_int, default=64,
                   help="elements per strip of the stability test (with half of them for extrapolation)")
    p.set_defaults(func=cmd_trace)

    p = sub.add_parser("info", help="branches, status and special points of a file")
    p.add_argument("file")
    p.add_argument("--json", action="store_true", help="print one JSON object (angles in degrees) instead of text")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("plot", help="bifurcation diagram of stored branches")
    p.add_argument("file")
    p.add_argument("--x", default="gamma", help="parameter or measure on the horizontal axis")
    p.add_argument("--y", default="alpha", help="parameter or measure on the vertical axis")
    p.add_argument("--branch", action="append", help="branch to draw (repeatable; default all)")
    p.add_argument("--out", required=True)
    p.add_argument("--force", action="store_true", help="replace an existing output file or branch")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("render", help="3-D rendering of a stored equilibrium")
    p.add_argument("file")
    p.add_argument("--branch", required=True)
    p.add_argument("--at", required=True, help="a special point label (B1) or NAME=VALUE[#K] (gamma=90, degrees; #K: the K-th crossing)")
    p.add_argument("--mode", type=positive_int, default=None,
                   help="draw the K-th lowest mode of the second variation (rodnet.stability) instead")
    p.add_argument("--out", required=True)
    p.add_argument("--force", action="store_true", help="replace an existing output file or branch")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("locus", help="two-parameter continuation of a fold or pitchfork")
    p.add_argument("file")
    p.add_argument("--branch", required=True)
    p.add_argument("--point", required=True, help="label of the special point, e.g. B1")
    p.add_argument("--param2", required=True, help="second parameter, e.g. w_over_t")
    p.add_argument("--from", type=finite, required=True)
    p.add_argument("--to", type=finite, required=True)
    p.add_argument("--out", default=None, help="file for the locus (default: the input file)")
    p.add_argument("--name", default=None, help="locus branch name (default <branch>-<point>-locus)")
    p.add_argument("--method", choices=("host", "forward", "differences"), default="host",
                   help="host: continuation on the host from the branch's compiled step kernel (default; "
                        "nothing new compiled); forward / differences: trace the compiled augmented problem "
                        "with exact / differenced derivatives of F_u")
    p.add_argument("--force", action="store_true", help="replace an existing output file or branch")
    p.set_defaults(func=cmd_locus)

    p = sub.add_parser("discover", help="census of equilibria at one gamma by deflation -> one-point branches",
                       description="Defaults: 6 cells, w/t = 8, 2 segments, 8 Runge-Kutta steps.")
    p.add_argument("scene", choices=["ring"], help="scene (the free bigon ring)")
    add_scene_options(p, cells=False)
    p.add_argument("--at", type=finite, required=True, help="gamma, degrees")
    p.add_argument("--singular", type=int, default=10,
                   help="softest directions of F_u per guess (each gives two perturbed guesses)")
    p.add_argument("--rounds", type=positive_int, default=2,
                   help="search rounds (each after the first starts from the states the last one found)")
    p.add_argument("--no-stability", action="store_true", help="skip the stability index of each state")
    p.add_argument("--no-flips", action="store_true",
                   help="skip the flip stage (guesses with cells of the all-I state bent outward, and half "
                        "bent: S cells)")
    p.add_argument("--connect-depth", type=int, default=1,
                   help="continuation stage: trace every state found in gamma, switching at its branch points "
                        "this many levels deep, and keep every crossing of --at (default 1)")
    p.add_argument("--connect-from", type=finite, default=5.0,
                   help="lowest gamma (degrees) of the continuation stage's traces (default 5)")
    p.add_argument("--connect-to", type=finite, default=None,
                   help="highest gamma (degrees) of those traces (default --at: they run below it only; "
                        "above it every state is traced both ways)")
    p.add_argument("--max-branches", type=positive_int, default=13,
                   help="most half-branch traces of the continuation stage (default 13: the 6-ring at "
                        "60 deg then finishes in minutes; more traces reach further from the found states)")
    p.add_argument("--no-continuation", action="store_true", help="deflation only: skip the continuation stage")
    p.add_argument("--out", required=True, help="HDF5 file (created or extended)")
    p.add_argument("--prefix", default="state", help="branch names <prefix>-1, <prefix>-2, ...")
    p.add_argument("--force", action="store_true", help="replace branches of the same names")
    p.set_defaults(func=cmd_discover)

    p = sub.add_parser("resume", help="continue what a killed run left in a file (every tree, children included)")
    p.add_argument("file")
    p.add_argument("--branch", default=None,
                   help="resume only this branch (a tree's primary or child resumes its whole tree; default: all)")
    p.set_defaults(func=cmd_resume)

    add_sweep_parser(sub)
    return ap


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # the engine's errors of input (continuation.errors) beside rodnet's (rodnet.errors)
    input_errors = (RodnetError, EngineError)
    try:
        code = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return code
    except input_errors as error:
        # an error of input is one line; any other exception is a bug and keeps its traceback
        message = error.args[0] if isinstance(error, KeyError) and error.args else str(error)
        print(f"rodnet {args.command}: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:
        # the reader of stdout went away (`rodnet info f.h5 | head -1`): what it wanted it has
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print(f"rodnet {args.command}: interrupted; stored points are kept (rodnet resume continues a branch)",
              file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
