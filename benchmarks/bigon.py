"""Refinement study of the single bigon (paper section 5): B1 and B2 of the planar w/t = 2 bigon.

Table A: the located branch points B1 (paper 45.5 deg) and B2 (paper 91.1 deg)
of the planar branch, traced from 1 to 180 deg, against the resolution of the
shooting discretisation -- segments per strip M in {2, 4, 8} x Dopri8 steps per
segment in {4, 8, 16}, plus one Tsit5 row (M = 4, 32 steps) -- every trace with
locate_tol = 1e-12 and tol = 1e-12. For each setting: the number of unknowns,
gamma(B1) and gamma(B2) in degrees (10 significant digits), their change
against the finest setting (M = 8, 16 Dopri8 steps), the compile time (first
trace minus a warm one) and the warm time of the whole planar branch with
detection (median of 3). A closing line says which digits of the paper's
45.5 and 91.1 are converged.

Table B: the default setting (M = 4, 8 Dopri8 steps and the continuation
options ``rodnet.study.DEFAULT_OPTIONS``, what ``rodnet demo`` and ``rodnet
trace`` use): compile time, warm time, points, branch points found and the
error of gamma(B1) against the finest setting of Table A. It runs in two fresh
processes sharing an empty, private persistent compilation cache: the first
pays the full compilation, the second shows what a later process pays.

B2 is taken as the first branch point above 60 deg (the labels of a branch
count every branch point, so a setting that found an extra or a missing point
would shift them). Every located branch point is checked afterwards: the
smallest singular value of F_u there is ~1e-16 at a genuine one; a point where
F_u is regular is printed with '!' and a warning (a false detection).

The digits called converged are those fixed by both the spread over all
settings and the location tolerance (1e-12 max(1, gamma) rad).

By default the persistent compilation cache is switched off in this process
(``RODNET_JAX_CACHE=off``) so that Table A's compile column is a cold XLA
compile; ``--cache`` keeps the user's cache (the column then shows cache loads).

Run:  python benchmarks/bigon.py [--quick] [--cache]
      (--quick: 4 settings; run times: docs/findings/run-times.md)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

W_OVER_T = 2.0
G0_DEG, G1_DEG = 1.0, 180.0
PAPER = {"B1": 45.5, "B2": 91.1}

FULL = [("dopri8", M, n) for M in (2, 4, 8) for n in (4, 8, 16)] + [("tsit5", 4, 32)]
QUICK = [("dopri8", 2, 8), ("dopri8", 4, 8), ("dopri8", 8, 16), ("tsit5", 4, 32)]
FINEST = ("dopri8", 8, 16)
STUDY_OPTIONS = dict(ds=0.05, ds_max=0.5, locate_tol=1e-12, tol=1e-12)


def _trace_planar(C, scene, options):
    """The planar w/t = 2 branch from 1 to 180 deg with detection; returns (branch, wall s, CPU s)."""
    g0, g1 = math.radians(G0_DEG), math.radians(G1_DEG)
    u0 = scene.start(g0)
    t0, c0 = time.perf_counter(), time.process_time()
    branch = C.trace(scene.problem, u0, "gamma", params={"gamma": g0, "w_over_t": W_OVER_T},
                     bounds=(g0, g1), name="planar", **options)
    return branch, time.perf_counter() - t0, time.process_time() - c0


def _sigma_min(scene, branch):
    """Smallest singular value of F_u at each located branch point (~0 at a genuine one)."""
    import numpy as np

    from continuation.problem import as_param_dict

    jac = scene.jitted("jacobian", scene.problem.jacobian)
    out = []
    for s in branch.specials("bp"):
        pt = branch.point(s.index)
        J = np.asarray(jac(np.asarray(pt.u), as_param_dict(pt.params)))
        out.append(float(np.linalg.svd(J, compute_uv=False)[-1]))
    return out


def _bps_deg(branch):
    return [math.degrees(s.params["gamma"]) for s in branch.specials("bp")]


def _b1_b2(bps):
    b1 = bps[0] if bps else math.nan
    b2 = next((g for g in bps if g > 60.0), math.nan)
    return b1, b2


def measure(solver, M, steps, options, repeats=3):
    """Build the scene, trace once cold and ``repeats`` times warm; a dict of results."""
    import numpy as np

    import continuation as C
    from rodnet.scenes import build_scene

    scene = build_scene("bigon", w_over_t=W_OVER_T, segments=M, steps=steps, solver=solver)
    branch, first, _ = _trace_planar(C, scene, options)
    warm, warm_cpu = [], []
    for _ in range(repeats):
        again, t, c = _trace_planar(C, scene, options)
        warm.append(t)
        warm_cpu.append(c)
        if _bps_deg(again) != _bps_deg(branch):
            raise RuntimeError(f"{solver} M={M} steps={steps}: a repeated trace located other branch points")
    bps = _bps_deg(branch)
    b1, b2 = _b1_b2(bps)
    warm_s = statistics.median(warm)
    return dict(solver=solver, M=M, steps=steps, n=scene.problem.n_unknowns, b1=b1, b2=b2, bps=bps,
                sigma_min=_sigma_min(scene, branch), points=len(branch), status=branch.status,
                compile_s=first - warm_s, warm_s=warm_s, warm_cpu_s=statistics.median(warm_cpu),
                planar_alpha_max=float(np.max(np.abs(branch.measures["alpha"]))))


def _sig(x, digits=10):
    return "nan" if not math.isfinite(x) else f"{x:.{digits - 1 - int(math.floor(math.log10(abs(x))))}f}"


def _converged_decimals(spread, resolution):
    """Decimals (in degrees) fixed by a spread of ``spread`` and a resolution ``resolution`` (deg)."""
    worst = max(spread, resolution)
    return max(0, min(12, int(math.floor(-math.log10(2.0 * worst)))))


def _load():
    try:
        return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg()) + f" on {os.cpu_count()} cores"
    except OSError:
        return "load average unknown"


def table_a(settings, use_cache):
    print(f"Table A: planar w/t = {W_OVER_T:g} bigon, gamma {G0_DEG:g} -> {G1_DEG:g} deg, "
          f"options {STUDY_OPTIONS}; persistent compilation cache {'on' if use_cache else 'off'}; {_load()}")
    rows = []
    for solver, M, steps in settings:
        print(f"  ... {solver} M={M} steps={steps}", file=sys.stderr, flush=True)
        rows.append(measure(solver, M, steps, STUDY_OPTIONS))
    ref = next(r for r in rows if (r["solver"], r["M"], r["steps"]) == FINEST)
    head = (f"{'solver':>7} {'M':>2} {'steps':>5} {'n':>4} {'gamma(B1) deg':>14} {'dB1 vs finest':>14} "
            f"{'gamma(B2) deg':>14} {'dB2 vs finest':>14} {'#bp':>4} {'pts':>4} {'compile s':>10} "
            f"{'warm s':>7} {'warm CPU s':>10}")
    print(head)
    print("-" * len(head))
    for r in rows:
        tag = " (finest)" if r is ref else ""
        print(f"{r['solver']:>7} {r['M']:>2} {r['steps']:>5} {r['n']:>4} {_sig(r['b1']):>14} {r['b1'] - ref['b1']:>14.2e} "
              f"{_sig(r['b2']):>14} {r['b2'] - ref['b2']:>14.2e} {len(r['bps']):>4} {r['points']:>4} "
              f"{r['compile_s']:>10.2f} {r['warm_s']:>7.3f} {r['warm_cpu_s']:>10.3f}{tag}")
    print("  (n: unknowns; compile s: first trace minus the median of 3 warm traces; warm s / warm CPU s: median "
          "wall / process CPU time of a whole planar trace with detection; wall times on shared cores vary with the "
          "load, compare the CPU column)")
    for r in rows:
        if r["status"] != "complete" or r["planar_alpha_max"] > 1e-10:
            print(f"  WARNING: {r['solver']} M={r['M']} steps={r['steps']}: status {r['status']!r}, "
                  f"max|alpha| = {r['planar_alpha_max']:.1e}")
    # every located branch point, checked: sigma_min(F_u) at it is ~0 only at a genuine one
    print("  branch points (deg) [sigma_min(F_u) there]; '!' marks a point where F_u is far from singular:")
    for r in rows:
        items = [f"{g:.5f}[{sv:.0e}]{'!' if sv > 1e-6 else ''}" for g, sv in zip(r["bps"], r["sigma_min"])]
        print(f"    {r['solver']:>7} M={r['M']} steps={r['steps']:<3} " + "  ".join(items))
    spurious = [(r, g, sv) for r in rows for g, sv in zip(r["bps"], r["sigma_min"]) if sv > 1e-6]
    if spurious:
        print(f"  WARNING: {len(spurious)} located branch point(s) where F_u is regular (spurious detections): "
              + "; ".join(f"{r['solver']} M={r['M']} steps={r['steps']} at {g:.5f} deg (sigma_min {sv:.1e})"
                          for r, g, sv in spurious))
    # which digits are converged: spread over the settings, and the location tolerance (rad -> deg)
    concl = []
    for key, paper in PAPER.items():
        k = key.lower()
        vals = [r[k] for r in rows if math.isfinite(r[k])]
        spread = max(abs(v - ref[k]) for v in vals)
        fine = [r[k] for r in rows if r["solver"] == "dopri8" and r["M"] >= 4 and r["steps"] >= 8]
        spread_fine = max(abs(v - ref[k]) for v in fine) if fine else 0.0
        loc = math.degrees(STUDY_OPTIONS["locate_tol"] * max(1.0, math.radians(ref[k])))
        dec = _converged_decimals(spread, loc)
        print(f"  {key}: finest {ref[k]:.12f} deg; all {len(vals)} settings within {spread:.1e} deg of it "
              f"(M >= 4, >= 8 Dopri8 steps: {spread_fine:.1e}); location tolerance {loc:.1e} deg "
              f"-> {dec} decimals converged: {ref[k]:.{dec}f} deg (paper {paper})")
        concl.append((key, paper, ref[k], dec, round(ref[k], 1) == paper))
    ok = all(c[4] for c in concl)
    print(("Conclusion: every digit of the paper's 45.5 and 91.1 is converged" if ok else
           "Conclusion: the paper's digits are NOT all reproduced") + " -- "
          + ", ".join(f"{key} = {v:.{dec}f} deg ({dec} decimals, {len(f'{v:.{dec}f}') - 1} significant digits, "
                      f"converged at every setting)" for key, paper, v, dec, _ in concl))
    return rows, ref


def _child_table_b(repeats):
    """Run in a fresh process: the default setting; prints one JSON line."""
    t_import = time.perf_counter()
    import continuation as C
    from rodnet.scenes import build_scene
    from rodnet.study import DEFAULT_OPTIONS

    import_s = time.perf_counter() - t_import
    scene = build_scene("bigon", w_over_t=W_OVER_T)  # M = 4, 8 Dopri8 steps: the scene defaults
    branch, first, _ = _trace_planar(C, scene, DEFAULT_OPTIONS)
    warm = [_trace_planar(C, scene, DEFAULT_OPTIONS)[1:] for _ in range(repeats)]
    bps = _bps_deg(branch)
    desc = scene.problem.description
    print(json.dumps(dict(import_s=import_s, first_s=first, warm_s=statistics.median(w for w, _ in warm),
                          warm_cpu_s=statistics.median(c for _, c in warm), points=len(branch),
                          status=branch.status, bps=bps, n=scene.problem.n_unknowns, M=desc["segments"],
                          steps=desc["steps"], solver=desc["solver"])))


def table_b(ref_b1):
    from rodnet.study import DEFAULT_OPTIONS

    print()
    print(f"Table B: the default setting (scene defaults, continuation options rodnet.study.DEFAULT_OPTIONS = "
          f"{DEFAULT_OPTIONS}), planar w/t = {W_OVER_T:g} branch {G0_DEG:g} -> {G1_DEG:g} deg with detection; "
          f"each row a fresh process, both sharing one new persistent compilation cache; {_load()}")
    runs = []
    with tempfile.TemporaryDirectory(prefix="rodnet-bench-cache-") as cache:
        env = {**os.environ, "RODNET_JAX_CACHE": cache}
        for label in ("empty cache", "warm cache"):
            out = subprocess.run([sys.executable, os.path.abspath(__file__), "--table-b-child"], env=env,
                                 capture_output=True, text=True, check=True)
            runs.append((label, json.loads(out.stdout.strip().splitlines()[-1])))
    head = (f"{'process':>12} {'solver':>7} {'M':>2} {'steps':>5} {'n':>4} {'compile s':>10} {'warm s':>7} "
            f"{'warm CPU s':>10} {'points':>6} {'#bp':>4} {'gamma(B1) deg':>14} {'dB1 vs finest':>14}  "
            f"branch points (deg)")
    print(head)
    print("-" * len(head))
    for label, r in runs:
        b1 = r["bps"][0] if r["bps"] else math.nan
        print(f"{label:>12} {r['solver']:>7} {r['M']:>2} {r['steps']:>5} {r['n']:>4} "
              f"{r['first_s'] - r['warm_s']:>10.2f} {r['warm_s']:>7.3f} {r['warm_cpu_s']:>10.3f} {r['points']:>6} "
              f"{len(r['bps']):>4} {_sig(b1):>14} {b1 - ref_b1:>14.2e}  {', '.join(f'{g:.4f}' for g in r['bps'])}")
    print(f"  (compile s = first trace minus the median of 3 warm traces; the location tolerance of these options "
          f"is {math.degrees(DEFAULT_OPTIONS['locate_tol']):.1e} deg at B1)")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="4 settings instead of 10 (a smoke run)")
    ap.add_argument("--cache", action="store_true", help="keep the persistent compilation cache on in Table A")
    ap.add_argument("--table-b-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.table_b_child:
        _child_table_b(3)
        return
    if not args.cache:
        os.environ["RODNET_JAX_CACHE"] = "off"  # read when rodnet is first imported (below)
    t0 = time.perf_counter()
    _, ref = table_a(QUICK if args.quick else FULL, args.cache)
    table_b(ref["b1"])
    print(f"\n(total {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
