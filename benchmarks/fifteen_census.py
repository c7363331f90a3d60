"""Deflation census and deflated continuation of the 15-bigon ring with one O cell (w/t = 8).

Looks for equilibria of the free 15-cell ring that continuation from the known branches does
not reach, and for a fold or branch point near the paper's point 4 (155.4 deg, issue 5).

Bases (the states the guesses are made from), M = 2 segments, 8 Dopri8 steps, 852 unknowns:

* ``single``: the planar one-O single loop, ``build_state(15, ONE_O_CELL, 150 deg)`` (load
  homotopy from the circle, then continued in gamma);
* ``A``: the planar seven-offset-loop state (the paper's triangle by its description),
  ``seven_offset_loops`` from the all-I seven-loop ``marked/d_7-loop_end`` of
  benchmarks/results/fifteen_cascade.npz, built at 160 deg;

each continued in gamma (``continue_to``) to every angle used below. ``--skip-a`` leaves A out.

Parts:

* ``census``: :func:`rodnet.studies.census.census` with these bases at each ``--census-at``
  angle: the bases solved first, then ``rounds`` rounds from the states moved by
  ``+- eps max(1, ||u||) v_j / ||v_j||`` (eps 0.5) along the ``--n-singular`` softest right
  singular vectors of F_u; mirror and cell-rotation orbits deflated. Each state is read by its
  cells, symmetry and energy, and (not for a reversal image) its stability index with
  ``--stability-elements`` elements per strip (``rodnet.stability``).
* ``dc``: :func:`continuation.deflated_continuation` over the grid ``--dc-from`` ..
  ``--dc-to`` step ``--dc-step`` (deg) from the bases at the first value, then every found
  branch (rotation/reversal images left out: same name and energy as an earlier one) traced in
  both directions over the grid's range with the usual fold and branch-point detection
  (:func:`continuation.trace_found`, ``rodnet.study.DEFAULT_OPTIONS``).

Deflation options: power 2, shift 1, RMS norm, ``tol`` 1e-10 on max|F|, 100 iterations per
continuation solve and ``--search-iterations`` per search solve, steps cut to RMS length 0.3,
``distinct_tol`` ``--distinct-tol``.

Run:  python benchmarks/fifteen_census.py [--parts census dc] [--census-at 150 155 160]
          [--dc-from 140 --dc-to 170 --dc-step 3] [--n-singular 3] [--dc-n-singular 1] [--rounds 1]
          [--search-iterations 30]
          [--out benchmarks/results/fifteen_census.json]

Prints a table per part and writes the JSON (states' readings, solve counts, residuals,
special points) and ``.npz`` files of the states beside it; the bases are kept in
``<out>_bases.npz`` (or ``--bases``) and read from there on a later run. Measured values, with the command:
docs/findings/2026-12-22-fifteen-census.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import continuation as C
from continuation.deflation import DeflationOptions, _analysis_kernel, deflated_continuation, trace_found
from continuation.problem import as_param_dict
from continuation.trace import BranchStart
from rodnet.scenes.ring import ring
from rodnet.scenes.ring_symmetry import ring_symmetries
from rodnet.stability import stability as stability_of
from rodnet.studies.census import census, read_state
from rodnet.studies.fifteen import ONE_O_CELL, PAPER_ONE_O, continue_to, seven_offset_loops
from rodnet.study import DEFAULT_OPTIONS

HERE = os.path.dirname(os.path.abspath(__file__))
NPZ = os.path.join(HERE, "results", "fifteen_cascade.npz")
W_OVER_T = 8.0
POINT_4 = PAPER_ONE_O["4"]


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def build_bases(angles_deg, skip_a: bool = False) -> dict:
    """``{label: {angle_deg: u}}`` for the bases continued to every angle in ``angles_deg``."""
    from rodnet.scenes.ring_states import build_state

    scene = ring(15, W_OVER_T)
    angles = sorted(set(float(a) for a in angles_deg))
    out = {}
    t = time.perf_counter()
    u = np.asarray(build_state(15, ONE_O_CELL, math.radians(150.0), w_over_t=W_OVER_T))
    log(f"base single: built at 150 deg ({time.perf_counter() - t:.0f} s)")
    seeds = {"single": (u, 150.0)}
    if not skip_a:
        t = time.perf_counter()
        data = np.load(NPZ)
        uA = seven_offset_loops(data["marked/d_7-loop_end/u"], float(data["marked/d_7-loop_end/gamma"]), log=log)
        log(f"base A: built at 160 deg ({time.perf_counter() - t:.0f} s)")
        seeds["A"] = (np.asarray(uA), 160.0)
    for label, (u0, g0) in seeds.items():
        out[label] = {}
        t = time.perf_counter()
        # walk outward from the build angle so that each continuation is short
        for side in ([a for a in angles if a >= g0], [a for a in reversed(angles) if a < g0]):
            u, g = u0, g0
            for a in side:
                u = continue_to(scene, u, math.radians(g), math.radians(a), w_over_t=W_OVER_T)
                out[label][a] = u
                u, g = u, a
        log(f"base {label}: continued to {angles} ({time.perf_counter() - t:.0f} s)")
    return out


def options(args, n_singular: int) -> DeflationOptions:
    return DeflationOptions(tol=1e-10, max_iterations=100, search_max_iterations=args.search_iterations, max_step=0.3,
                            distinct_tol=args.distinct_tol, min_capacity=512, n_singular=n_singular,
                            perturbation=0.5)


def max_residual(problem, u, values) -> float:
    return float(np.max(np.abs(np.asarray(problem.residual(jnp.asarray(u), as_param_dict(values))))))


def run_census(args, bases, out: dict) -> list[dict]:
    rows = out.setdefault("census", [])
    for g in args.census_at:
        t = time.perf_counter()
        c = census(15, W_OVER_T, math.radians(g), n_singular=args.n_singular, rounds=args.rounds, stability=False,
                   options=options(args, args.n_singular), bases=[(f"{k}@{g:g}", bases[k][float(g)]) for k in bases], connect_depth=None,
                   log=log)
        problem = c.scene.problem
        values = problem.param_values(c.params)
        t_search = time.perf_counter() - t
        states = []
        for k, (u, s) in enumerate(c.states, start=1):
            seconds = 0.0
            if args.stability_elements and not s.image_of:
                t1 = time.perf_counter()
                s = dataclasses.replace(s, index=int(stability_of(c.scene, (u, values), elements=args.stability_elements).index))
                seconds = time.perf_counter() - t1
                c.states[k - 1] = (u, s)
            states.append({"state": f"state-{k}", **s.to_json(), "max_residual": max_residual(problem, u, values),
                           "stability_seconds": seconds})
            log(f"state-{k}: {s.name}, index {s.index} ({seconds:.0f} s), epsilon {s.energy:.6f}")
        summary = c.summary()
        log(f"census at {g:g} deg: {len(c.states)} states, {summary['newton_solves']} solves, "
            f"{summary['newton_iterations']} iterations, {time.perf_counter() - t:.0f} s\n{c.table()}")
        rows.append({"gamma_deg": float(g), "summary": summary, "states": states,
                     "seconds": time.perf_counter() - t, "search_and_reading_seconds": t_search,
                     "solves": [{"guess": s.guess, "reason": s.reason, "iterations": s.iterations,
                                 "residual": s.residual_norm} for s in c.search.solves]})
        json.dump(out, open(args.out, "w"), indent=1)  # after every angle, so a stopped run keeps its results
        np.savez(os.path.splitext(args.out)[0] + f"_census_{g:g}.npz", **{f"state-{k}": u for k, (u, _) in
                                                                           enumerate(c.states, start=1)})
    return rows


def run_dc(args, bases) -> dict:
    scene = ring(15, W_OVER_T)
    problem = scene.problem
    grid_deg = np.arange(args.dc_from, args.dc_to + 1e-9, args.dc_step)
    t = time.perf_counter()
    res = deflated_continuation(problem, "gamma", np.radians(grid_deg), [bases[k][float(args.dc_from)] for k in bases],
                                params={"w_over_t": W_OVER_T}, symmetries=ring_symmetries(scene), options=options(args, args.dc_n_singular))
    t_dc = time.perf_counter() - t
    summary = res.summary()
    log(f"deflated continuation {grid_deg[0]:g}..{grid_deg[-1]:g} step {args.dc_step:g}: {summary['branches']} branches, "
        f"{summary['newton_solves']} solves ({summary['continue_solves']} continue, {summary['search_solves']} search), "
        f"{summary['newton_iterations']} iterations, {t_dc:.0f} s; counts {summary['counts']}")
    # read every found branch at its first grid value (name, index, energy)
    readings, keep = [], []
    for i, b in enumerate(res.branches):
        g = float(np.radians(grid_deg[b.first]))
        s = read_state(scene, b.u[0], {"w_over_t": W_OVER_T, "gamma": g}, stability=False)
        values = problem.param_values({"w_over_t": W_OVER_T, "gamma": g})
        image = next((j for j, (r, bj) in enumerate(zip(readings, res.branches))
                      if bj.first <= b.first <= bj.last and r["name"] == s.name and
                      abs(float(problem.eval_measures(jnp.asarray(bj.u[b.first - bj.first]), as_param_dict(values))["epsilon"])
                          - s.energy) <= 1e-7 * abs(s.energy)), None)
        readings.append({"branch": f"D{i + 1}", "origin": b.origin, "first_deg": float(grid_deg[b.first]),
                         "last_deg": float(grid_deg[b.last]), **s.to_json(),
                         "max_residual": max_residual(problem, b.u[0], values),
                         "image_of": None if image is None else f"D{image + 1}"})
        if image is None:
            keep.append(i)
            if args.dc_stability and args.stability_elements:
                s = dataclasses.replace(s, index=int(stability_of(scene, (b.u[0], values),
                                                                  elements=args.stability_elements).index))
                readings[-1]["index"] = s.index
        log(f"D{i + 1}: {b.origin}, {grid_deg[b.first]:g}..{grid_deg[b.last]:g} deg, {s.name}, index {s.index}, "
            f"epsilon {s.energy:.6f}" + ("" if image is None else f" (image of D{image + 1})"))
    traced = []
    if args.trace:
        kept = dataclasses.replace(res, branches=[res.branches[i] for i in keep])
        t = time.perf_counter()
        opts = {**DEFAULT_OPTIONS}
        for (branch, through) in trace_found(kept, bounds=(math.radians(args.dc_from), math.radians(args.dc_to)), **opts):
            sp = [{"kind": s.kind, "gamma_deg": math.degrees(s.params["gamma"]), "multiplicity": s.multiplicity,
                   "epsilon": float(branch.measures["epsilon"][s.index])}
                  for s in branch.special if s.kind in ("bp", "fold")]
            traced.append({"branch": branch.name, "through": [f"D{keep[j] + 1}" for j in through], "points": len(branch),
                           "status": branch.status, "specials": sp,
                           "gamma_range_deg": [float(np.degrees(branch.params["gamma"]).min()),
                                               float(np.degrees(branch.params["gamma"]).max())],
                           "z_max_max": float(np.max(branch.measures["z_max"]))})
            near = [s for s in sp if abs(s["gamma_deg"] - POINT_4) < 5.0]
            log(f"traced {branch.name} (through {traced[-1]['through']}): {len(branch)} points, {branch.status}; "
                f"specials {[(s['kind'], round(s['gamma_deg'], 4)) for s in sp]}; within 5 deg of {POINT_4}: {near or 'none'}")
        log(f"traces: {time.perf_counter() - t:.0f} s")
    np.savez(os.path.splitext(args.out)[0] + "_dc.npz",
             **{f"D{i + 1}/u": np.asarray(b.u) for i, b in enumerate(res.branches)},
             **{f"D{i + 1}/gamma_deg": grid_deg[b.first:b.last + 1] for i, b in enumerate(res.branches)})
    return {"grid_deg": grid_deg.tolist(), "summary": summary, "seconds": t_dc, "branches": readings, "traced": traced,
            "solves": [{"stage": s.stage, "grid_deg": float(grid_deg[s.grid_index]), "reason": s.reason,
                        "iterations": s.iterations, "residual": s.residual_norm} for s in res.solves]}


def run_retrace(args) -> list[dict]:
    """Trace the deflated continuation's solution ``D<i>@<deg>`` (from ``<out>_dc.npz`` of an earlier
    ``dc`` run, ``--dc-out``) in both directions over ``--dc-from .. --dc-to`` with the usual detection,
    and say which stored solutions of every branch the trace passes through (user points at the grid
    values, RMS distance below 1e-6). A branch of deflated continuation is a sequence of solutions on
    consecutive grid values; past a fold between two values it may continue on another branch, which
    :func:`continuation.trace_found` (tracing from each branch's first solution) does not trace."""
    scene = ring(15, W_OVER_T)
    problem = scene.problem
    stored = dict(np.load(os.path.splitext(args.dc_out)[0] + "_dc.npz"))
    labels = sorted({k.split("/")[0] for k in stored})
    grid = sorted({float(g) for lab in labels for g in stored[f"{lab}/gamma_deg"]})
    rows = []
    for item in args.retrace:
        lab, deg = item.split("@")
        gammas = list(stored[f"{lab}/gamma_deg"])
        u = stored[f"{lab}/u"][gammas.index(float(deg))]
        values = {"w_over_t": W_OVER_T, "gamma": math.radians(float(deg))}
        fu, fg = (np.asarray(a) for a in _analysis_kernel(problem, "gamma")(jnp.asarray(u), problem.inputs(problem.param_values(values))))
        t = np.linalg.svd(np.concatenate([fu, fg[:, None]], axis=1))[2][-1]
        t = -t if t[-1] < 0 else t
        start = BranchStart(np.concatenate([u, [values["gamma"]]]), t, "gamma", problem.param_values(values), on_branch=False,
                            label=item)
        t0 = time.perf_counter()
        branch = C.trace_both(problem, start, bounds=(math.radians(args.dc_from), math.radians(args.dc_to)),
                              user_values=tuple(math.radians(g) for g in grid), name=f"retrace {item}", **DEFAULT_OPTIONS)
        through = []
        for sp in branch.specials("user"):
            g = math.degrees(sp.params["gamma"])
            for other in labels:
                gs = [float(x) for x in stored[f"{other}/gamma_deg"]]
                k = next((j for j, x in enumerate(gs) if abs(x - g) < 1e-6), None)
                if k is not None and float(np.sqrt(np.mean((branch.point(sp.index).u - stored[f"{other}/u"][k]) ** 2))) < 1e-6:
                    through.append(f"{other}@{g:g}")
        sp = [{"kind": s.kind, "gamma_deg": math.degrees(s.params["gamma"]), "multiplicity": s.multiplicity,
               "epsilon": float(branch.measures["epsilon"][s.index]), "z_max": float(branch.measures["z_max"][s.index])}
              for s in branch.special if s.kind in ("bp", "fold")]
        rows.append({"start": item, "points": len(branch), "status": branch.status, "through": sorted(set(through)),
                     "specials": sp, "gamma_range_deg": [float(np.degrees(branch.params["gamma"]).min()),
                                                         float(np.degrees(branch.params["gamma"]).max())],
                     "z_max_range": [float(np.min(branch.measures["z_max"])), float(np.max(branch.measures["z_max"]))],
                     "seconds": time.perf_counter() - t0})
        log(f"retraced {item}: {len(branch)} points, {branch.status}, gamma {rows[-1]['gamma_range_deg']}, through "
            f"{rows[-1]['through']}; specials {[(s['kind'], round(s['gamma_deg'], 4)) for s in sp]} "
            f"({rows[-1]['seconds']:.0f} s)")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=["census", "dc"], choices=["census", "dc", "retrace"])
    ap.add_argument("--retrace", nargs="+", default=[], metavar="D<i>@<deg>",
                    help="part retrace: solutions of an earlier dc run (--dc-out) to trace")
    ap.add_argument("--dc-out", default=os.path.join(HERE, "results", "fifteen_census_dc.json"))
    ap.add_argument("--census-at", nargs="+", type=float, default=[150.0, 155.0, 160.0])
    ap.add_argument("--dc-from", type=float, default=140.0)
    ap.add_argument("--dc-to", type=float, default=170.0)
    ap.add_argument("--dc-step", type=float, default=3.0)
    ap.add_argument("--dc-stability", action="store_true", help="stability index of each found branch's first state")
    ap.add_argument("--stability-elements", type=int, default=32,
                    help="elements per strip of the census states' stability index (0: not computed)")
    ap.add_argument("--no-trace", dest="trace", action="store_false")
    ap.add_argument("--n-singular", type=int, default=3)
    ap.add_argument("--dc-n-singular", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--search-iterations", type=int, default=30)
    ap.add_argument("--distinct-tol", type=float, default=1e-4)
    ap.add_argument("--skip-a", action="store_true")
    ap.add_argument("--bases", default=None, help="the bases' .npz (default <out>_bases.npz): read if it has them, else written")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "fifteen_census.json"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.parts == ["retrace"]:
        out = {"command": "python benchmarks/fifteen_census.py " + " ".join(os.sys.argv[1:]), "load_start": os.getloadavg(),
               "retrace": run_retrace(args), "load_end": os.getloadavg(), "wall_s": time.perf_counter() - t0}
        json.dump(out, open(args.out, "w"), indent=1)
        log(f"done in {out['wall_s']:.0f} s -> {args.out}")
        return
    angles = (list(args.census_at) if "census" in args.parts else []) + ([args.dc_from] if "dc" in args.parts else [])
    cache = args.bases or os.path.splitext(args.out)[0] + "_bases.npz"
    stored = dict(np.load(cache)) if os.path.exists(cache) else {}
    wanted = ["single"] + ([] if args.skip_a else ["A"])
    if all(f"{k}/{a:g}" in stored for k in wanted for a in angles):
        bases = {k: {float(a): stored[f"{k}/{a:g}"] for a in angles} for k in wanted}
        log(f"bases read from {cache}")
    else:
        bases = build_bases(angles, skip_a=args.skip_a)
        np.savez(cache, **{**stored, **{f"{k}/{a:g}": u for k, by in bases.items() for a, u in by.items()}})
    out = {"command": "python benchmarks/fifteen_census.py " + " ".join(os.sys.argv[1:]), "args": vars(args),
           "load_start": os.getloadavg(), "unknowns": ring(15, W_OVER_T).problem.n_unknowns,
           "jax": jax.__version__}
    if "census" in args.parts:
        run_census(args, bases, out)
    if "dc" in args.parts:
        out["dc"] = run_dc(args, bases)
    out["load_end"] = os.getloadavg()
    out["wall_s"] = time.perf_counter() - t0
    json.dump(out, open(args.out, "w"), indent=1)
    log(f"done in {out['wall_s']:.0f} s -> {args.out}")


if __name__ == "__main__":
    main()
