"""Batched Newton solves against a loop of single solves; sweep wall time against workers;
the alpha(gamma, w/t) map of the bigon with the B1 locus.

Part ``grid`` (the default scene: M = 4 segments, 8 Dopri8 steps, n = 109):

1. Seeds: the buckled (alpha > 0) branch born at B1 of the planar bigon,
   traced to 180 deg at a few w/t (``rodnet.studies.bigon.buckled_from_b1``).
2. A (gamma, w/t) grid -- 64 x 64 by default, gamma in [1, 180] deg, w/t
   log-spaced in [1.2, 8] -- seeded from them
   (``continuation.batch.seeds_from_branches``; below B1, where no buckled
   branch exists, the exact planar start), solved to max|F| <= 1e-10.
3. Points per second on a fixed subset of the grid's seeds (median of
   ``--repeats`` runs, compile time -- the first call minus the median -- apart):
   a Python loop of ``continuation.newton`` (one compiled call per point)
   against ``continuation.batch.batch_newton`` with Newton's iterates
   (``refresh="always"``) and with LU reuse (``refresh="lazy"``), per chunk size.
4. The whole grid solved once by the batched solver; the figure
   ``alpha_map.png``: alpha in degrees over (gamma, w/t), the B1 locus
   (``continuation.locus`` from the planar branch at w/t = 2) and the
   lateral-buckling estimate drawn on it.

Part ``sweep``: the planar bigon for w/t in {1.2, 1.5, 2, 4, 8} with every
branch point in [1, 180] deg, and the buckled branch born at its B1
(``rodnet.sweep``, one task per w/t; ``--quick``: the planar branch only, up
to a little past B1) with 0 (in this process), 1 and 2 worker processes, each
into a fresh file: wall time, and the largest difference of every branch and
of gamma(B1) against the serial run.

Everything goes to ``--out`` (default ``out/``): ``batch.json`` with every
number and ``alpha_map.png``.

Run:  python benchmarks/batch.py [--quick] [--part grid|sweep|all] [--out DIR]
      (--quick: a 16 x 16 grid and 3 seeds)

Measured values: docs/findings/batch.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

DEG = math.pi / 180
SWEEP_W = (8.0, 4.0, 2.0, 1.5, 1.2)  # the task with the most branch points first (longest first)


def _timed(fn, repeats):
    """``(first, median of the others, result)`` wall times of ``fn()``."""
    t0 = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t0
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return first, statistics.median(ts), out


def part_grid(args, report):
    import jax

    import continuation as C
    from continuation.batch import batch_newton, seeds_from_branches
    from rodnet.grid import solve_grid
    from rodnet.scenes import build_scene
    from rodnet.studies.bigon import approx_lateral_buckling, bp_loci, buckled_from_b1

    scene = build_scene("bigon")
    problem = scene.problem
    size = 16 if args.quick else args.grid
    seed_w = (1.2, 2.0, 8.0) if args.quick else (1.2, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)
    gammas = np.linspace(1.0, 180.0, size) * DEG
    ws = np.geomspace(1.2, 8.0, size)

    t0 = time.perf_counter()
    seeds = [buckled_from_b1(scene, w, to_deg=180.0)[0] for w in seed_w]
    t_seeds = time.perf_counter() - t0
    print(f"seeds: buckled branches at w/t = {', '.join(f'{w:g}' for w in seed_w)} "
          f"({sum(len(s) for s in seeds)} points) in {t_seeds:.1f} s", flush=True)

    u0, seeded = seeds_from_branches(seeds, "gamma", gammas, "w_over_t", ws)
    planar = np.stack([np.asarray(scene.start(g)) for g in gammas])
    for wi, gi in zip(*np.nonzero(~seeded)):
        u0[wi, gi] = planar[gi]
    flat_u = u0.reshape(-1, problem.n_unknowns)
    flat_g, flat_w = np.tile(gammas, size), np.repeat(ws, size)

    # timing subset: the same points for every method
    rng = np.random.default_rng(0)
    sub = np.sort(rng.choice(len(flat_u), size=min(args.subset, len(flat_u)), replace=False))
    su, sg, sw = flat_u[sub], flat_g[sub], flat_w[sub]
    rows = []

    def loop():
        out = [C.newton(problem, su[i], {"gamma": sg[i], "w_over_t": sw[i]}, tol=1e-10) for i in range(len(sub))]
        jax.block_until_ready(out[-1].u)
        return out

    first, med, singles = _timed(loop, args.repeats)
    rows.append({"method": "loop of continuation.newton", "chunk": 1, "compile_s": first - med, "median_s": med,
                 "points_per_s": len(sub) / med,
                 "jacobians_per_point": float(np.mean([int(r.iterations) for r in singles])),  # one per iteration
                 "converged": int(sum(bool(r.converged) for r in singles))})
    ref = np.stack([np.asarray(r.u) for r in singles])
    ok = np.array([bool(r.converged) for r in singles])
    for refresh in ("always", "lazy", "broyden"):
        for chunk in args.chunks:
            first, med, res = _timed(lambda: batch_newton(problem, su, {"gamma": sg, "w_over_t": sw}, tol=1e-10,
                                                          chunk=chunk, refresh=refresh), args.repeats)
            both = ok & res.converged
            diff = float(np.max(np.abs(res.u[both] - ref[both]))) if both.any() else float("nan")
            rows.append({"method": f"batch_newton refresh={refresh}", "chunk": chunk, "compile_s": first - med,
                         "median_s": med, "points_per_s": len(sub) / med, "jacobians_per_point": res.jacobians,
                         "converged": int(res.converged.sum()), "max_du_vs_loop": diff})
            print(f"  {rows[-1]['method']:<28} chunk {chunk:>3}: {rows[-1]['points_per_s']:8.1f} points/s", flush=True)
    base = rows[0]["points_per_s"]
    print(f"\nPoints per second on {len(sub)} grid points (median of {args.repeats}; compile apart), "
          f"n = {problem.n_unknowns}:")
    print(f"{'method':<30} {'chunk':>5} {'points/s':>9} {'speed-up':>8} {'Jac/pt':>6} {'compile s':>9} "
          f"{'converged':>9} {'max|du| vs loop':>15}")
    for r in rows:
        print(f"{r['method']:<30} {r['chunk']:>5} {r['points_per_s']:>9.1f} {r['points_per_s'] / base:>8.2f} "
              f"{r['jacobians_per_point']:>6.2f} {r['compile_s']:>9.1f} {r['converged']:>5}/{len(sub):<3} "
              f"{r.get('max_du_vs_loop', 0.0):>15.2e}")

    best = max(rows[1:], key=lambda r: r["points_per_s"])
    refresh = best["method"].split("=")[1]
    grid = solve_grid(scene, "gamma", gammas, "w_over_t", ws, seeds, tol=1e-10, chunk=best["chunk"], refresh=refresh)
    alpha = np.degrees(grid.measures["alpha"])
    print(f"\n{size} x {size} grid: {grid.converged.sum()}/{grid.converged.size} converged in {grid.seconds:.1f} s "
          f"({grid.converged.size / grid.seconds:.1f} points/s, refresh={refresh}, chunk {best['chunk']}); "
          f"seeded from branches: {grid.seeded.sum()}; buckled (|alpha| > 0.1 deg): {(np.abs(alpha) > 0.1).sum()} "
          f"(alpha < 0, the mirror half: {(alpha < -0.1).sum()}); "
          f"{grid.jacobians:.2f} Jacobians per point")

    t0 = time.perf_counter()
    locus = bp_loci(scene, ("B1",), w_range=(1.2, 8.0), to_deg=60.0)["B1"]
    t_locus = time.perf_counter() - t0
    print(f"B1 locus: {len(locus)} points, {locus.status}, {t_locus:.1f} s")
    png = os.path.join(args.out, "alpha_map.png")
    np.savez(os.path.join(args.out, "alpha_map.npz"), gamma=gammas, w_over_t=ws, alpha=grid.measures["alpha"],
             epsilon=grid.measures["epsilon"], converged=grid.converged, locus_gamma=locus.params["gamma"],
             locus_w_over_t=locus.params["w_over_t"])
    _figure(gammas, ws, alpha, grid.converged, locus, approx_lateral_buckling, png)
    print(f"wrote {png}")
    report["grid"] = {"n_unknowns": problem.n_unknowns, "grid": [size, size], "subset": int(len(sub)),
                      "repeats": args.repeats, "rows": rows, "seed_w": list(seed_w), "seed_seconds": t_seeds,
                      "grid_seconds": grid.seconds, "grid_converged": int(grid.converged.sum()),
                      "grid_refresh": refresh, "grid_chunk": best["chunk"], "locus_seconds": t_locus}


def _figure(gammas, ws, alpha, converged, locus, approx, png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    # |alpha|: the buckled pair (+alpha, -alpha) are mirror images of equal energy; a point
    # next to B1 may land on either half
    a = np.where(converged, np.abs(alpha), np.nan)
    mesh = ax.pcolormesh(np.degrees(gammas), ws, a, shading="nearest", cmap="viridis", vmin=0.0)
    fig.colorbar(mesh, ax=ax, label=r"tangent angle $|\alpha|$ (deg)")
    ax.plot(np.degrees(locus.params["gamma"]), locus.params["w_over_t"], "w-", lw=2.2, label="B1 locus (continuation)")
    wl = np.geomspace(ws[0], ws[-1], 200)
    ax.plot(approx(wl, 1), wl, "--", color="tab:orange", lw=1.5, label=r"lateral buckling $\pi\sqrt{a}/b$")
    ax.set_yscale("log")
    ticks = [t for t in (1.2, 1.5, 2, 3, 4, 6, 8) if ws[0] <= t <= ws[-1]]
    ax.set_yticks(ticks)
    ax.set_yticklabels([f"{t:g}" for t in ticks])
    ax.minorticks_off()
    ax.set_xlim(np.degrees(gammas[0]), np.degrees(gammas[-1]))
    ax.set_ylim(ws[0], ws[-1])
    ax.set_xlabel(r"intersection angle $\gamma$ (deg)")
    ax.set_ylabel("w/t")
    ax.set_title(r"bigon: $|\alpha|(\gamma, w/t)$ of the stable state (batched Newton)")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    fig.tight_layout()
    fig.savefig(png, dpi=130)
    plt.close(fig)


def sweep_tasks(quick=False, segments=4, steps=8):
    """One task per w/t: the planar branch from 1 to 180 deg with every branch point located,
    and the buckled branch born at B1 (both halves, switch "first"); ``quick``: the planar
    branch only, to a little past the lateral-buckling estimate of B1."""
    from rodnet.studies.bigon import approx_lateral_buckling
    from rodnet.sweeps import Task

    tasks = []
    for w in SWEEP_W:
        end = 180.0
        if quick and w >= 1.6:
            end = min(180.0, 1.3 * float(approx_lateral_buckling(w, 1)) + 2.0)
        tasks.append(Task(name=f"w_over_t={w:g}", scene={"scene": "bigon", "w_over_t": w, "segments": segments,
                                                         "steps": steps},
                          param="gamma", start=1.0 * DEG, end=end * DEG, switch="none" if quick else "first"))
    return tasks


def part_sweep(args, report):
    import tempfile

    from continuation.store import load
    from rodnet.sweeps import sweep

    tasks = sweep_tasks(quick=args.quick)
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, workers in enumerate(args.workers):
            path = os.path.join(tmp, f"run{k}.h5")
            load0 = os.getloadavg()[0]
            t0 = time.perf_counter()
            rep = sweep(tasks, path, workers=workers)
            wall = time.perf_counter() - t0
            runs.append((workers, (wall, load(path), rep, load0)))
            print(f"sweep, {workers} worker(s): {wall:.1f} s (load average before: {load0:.1f}), "
                  f"failed: {rep.failed or 'none'}", flush=True)
        ref_w = 0 if 0 in args.workers else min(args.workers)
        ref = dict(runs)[ref_w][1]
        out = []
        print(f"\nB1 of the planar bigon by rodnet.sweep ({len(tasks)} tasks); differences against the run with "
              f"{ref_w} workers:")
        print(f"{'workers':>7} {'wall s':>8} {'load':>5} {'max|du|':>10} {'max|dB1| deg':>12}  B1 (deg) per w/t")
        for workers, (wall, got, rep, load0) in runs:
            du = max(float(np.max(np.abs(got[k].u - ref[k].u))) if len(got[k]) == len(ref[k]) else math.inf
                     for k in ref)
            n_points = sum(len(b) for b in got.values())
            b1 = {t.name: math.degrees(got[t.name].find("B1").params["gamma"]) for t in tasks}
            db1 = max(abs(b1[k] - math.degrees(ref[k].find("B1").params["gamma"])) for k in b1)
            per = {k: rep.results[k].seconds for k in rep.results}
            print(f"{workers:>7} {wall:>8.1f} {load0:>5.1f} {du:>10.1e} {db1:>12.1e}  "
                  + ", ".join(f"{k.split('=')[1]}: {v:.6f}" for k, v in b1.items()))
            out.append({"workers": workers, "wall_s": wall, "load_average_before": load0, "branches": len(got),
                        "points": n_points, "max_du": du, "max_dB1_deg": db1, "B1_deg": b1,
                        "task_seconds": per,
                        "new_structure": {k: rep.results[k].new_structure for k in rep.results},
                        "task_worker": {k: rep.results[k].worker for k in rep.results}})
    report["sweep"] = out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--part", choices=["grid", "sweep", "all"], default="all")
    ap.add_argument("--grid", type=int, default=64, help="grid points per axis (default 64)")
    ap.add_argument("--subset", type=int, default=256, help="grid points timed per method (default 256)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chunks", type=int, nargs="+", default=[4, 16, 64])
    ap.add_argument("--workers", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(HERE), "out"))
    args = ap.parse_args()
    if args.quick:
        args.subset, args.chunks = min(args.subset, 64), [8]
    os.makedirs(args.out, exist_ok=True)
    report = {"cores": os.cpu_count(), "load_average_start": os.getloadavg()}
    if args.part in ("grid", "all"):
        part_grid(args, report)
    if args.part in ("sweep", "all"):
        part_sweep(args, report)
    report["load_average_end"] = os.getloadavg()
    path = os.path.join(args.out, "batch.json")
    with open(path, "w") as fh:
        json.dump(report, fh, indent=1, default=float)
    print(f"wrote {path} (load average at start {report['load_average_start'][0]:.1f}, "
          f"at end {report['load_average_end'][0]:.1f} on {report['cores']} cores)")


if __name__ == "__main__":
    main()
