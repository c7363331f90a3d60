"""Hinged bigon arm and network benchmarks: the paper's Figure HingedBigonArmConfigSet table,
the O(gamma_1^2) convergence to the linear beam model, and timings.

    PYTHONPATH=. python benchmarks/networks.py --part arm [--cells 1 2 3 4 5] [--out DIR]
    PYTHONPATH=. python benchmarks/networks.py --part convergence
    PYTHONPATH=. python benchmarks/networks.py --part gridshell [--top 1.2] [--weight 4]
    PYTHONPATH=. python benchmarks/networks.py --part refine --cells 3

``arm``: for each N_b, ``rodnet.study.trace_tree`` of the arm (w/t = 1.2) in gamma_1 from 5 to
135 deg (branch points detected), then Newton at exactly 45, 90, 135 deg from the nearest
stored point; prints every intersection angle, the ratios gamma_i / gamma_{i-1} next to the
linear model's (rodnet.beam_model), y_max (planarity) and the special points found.
``convergence``: the ratio errors |r_i - r_i^lin| at gamma_1 = 1, 2, 4, 8, 16 deg and the
observed order log2(e(2 g) / e(g)) (2 for O(gamma_1^2)).

Measured tables, timings and what they show: docs/findings/networks.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

import continuation as C
from rodnet.beam_model import angle_ratios
from rodnet.scenes.hinged_arm import hinged_arm
from rodnet.study import trace_tree


def angles(scene, n, u, g1):
    d = scene.describe(u, scene.params(gamma_1=g1))
    return np.array([g1] + [d[f"gamma_{i}"] for i in range(2, n + 2)]), d["y_max"]


def part_arm(cells, out):
    rows = []
    for n in cells:
        t0 = time.perf_counter()
        scene = hinged_arm(n=n, w_over_t=1.2)
        branches = trace_tree(scene, "gamma_1", math.radians(5.0), math.radians(135.0), name=f"arm{n}",
                              path=os.path.join(out, "hinged_arm.h5"), force=True, progress=False)
        br = branches[0]
        t_trace = time.perf_counter() - t0
        g = br.params["gamma_1"]
        specials = [(sp.kind, sp.label, math.degrees(sp.params["gamma_1"])) for sp in br.special if sp.kind != "end"]
        ymax_branch = float(np.max(np.abs(br.measures["y_max"])))
        for target in (45.0, 90.0, 135.0):
            i = int(np.argmin(np.abs(g - math.radians(target))))
            res = C.newton(scene.problem, br.u[i], {"gamma_1": math.radians(target)}, tol=1e-12)
            gam, ymax = angles(scene, n, np.asarray(res.u), math.radians(target))
            ratios = gam[1:] / gam[:-1]
            rows.append({"n": n, "gamma_1": target, "converged": bool(res.converged),
                         "angles_deg": np.degrees(gam).tolist(), "ratios": ratios.tolist(),
                         "linear": [float(r) for r in angle_ratios(n)], "y_max": ymax})
        print(f"N_b = {n}: {len(br)} points, {br.status}, max |y| on the branch {ymax_branch:.2e}, "
              f"special points {specials or 'none'}, {t_trace:.1f} s", flush=True)
    print()
    print(f"{'N_b':>3} {'gamma_1':>7}  intersection angles gamma_2.. (deg)   |   ratios gamma_i/gamma_(i-1) (linear model)")
    for r in rows:
        ang = " ".join(f"{a:8.4f}" for a in r["angles_deg"][1:])
        rat = " ".join(f"{x:.4f}({l:.4f})" for x, l in zip(r["ratios"], r["linear"]))
        print(f"{r['n']:>3} {r['gamma_1']:>7.1f}  {ang:<40} | {rat}   y_max={r['y_max']:.1e}")
    with open(os.path.join(out, "hinged_arm_table.json"), "w") as f:
        json.dump(rows, f, indent=1)


def part_convergence(cells):
    for n in cells:
        scene = hinged_arm(n=n, w_over_t=1.2)
        lin = np.array([float(r) for r in angle_ratios(n)])
        errs, gs = [], [1.0, 2.0, 4.0, 8.0, 16.0]
        for gdeg in gs:
            g = math.radians(gdeg)
            res = C.newton(scene.problem, scene.start(g), {"gamma_1": g}, tol=1e-13)
            gam, _ = angles(scene, n, np.asarray(res.u), g)
            errs.append(np.abs(gam[1:] / gam[:-1] - lin))
        errs = np.array(errs)
        print(f"N_b = {n}: max_i |r_i - r_i^lin| and observed order")
        for k, gdeg in enumerate(gs):
            order = "" if k == 0 else f"  order {math.log2(errs[k].max() / errs[k - 1].max()):.3f}"
            print(f"   gamma_1 = {gdeg:5.1f} deg: {errs[k].max():.3e}  (per ratio {' '.join(f'{e:.2e}' for e in errs[k])}){order}")


def part_gridshell(out, top, weight):
    """The 2x2 gridshell from examples/gridshell_2x2_weight.json: start at shrink = 0.05, g = 0
    (Newton homotopy); rise to shrink = 0.5; load its self-weight to g = ``weight``; then trace in
    the boundary shrink down to 0.002 and up to ``top`` (folds and branch points detected);
    store every branch in gridshell.h5 and render."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rodnet.scenes import build_scene
    from rodnet.render import render_shape
    from rodnet.scenes.from_file import read_network_file
    from rodnet.study import DEFAULT_OPTIONS

    here = os.path.dirname(os.path.abspath(__file__))
    opts = {**DEFAULT_OPTIONS, "max_points": 400}
    t0 = time.perf_counter()
    scene = build_scene("network", description=read_network_file(
        os.path.join(here, "..", "examples", "gridshell_2x2_weight.json")))
    u0 = scene.start(0.05)
    print(f"start at shrink = 0.05, g = 0 (Newton homotopy): {time.perf_counter() - t0:.1f} s, "
          f"{ {k: round(v, 5) for k, v in scene.describe(u0, scene.params()).items() if isinstance(v, float)} }", flush=True)
    h5 = os.path.join(out, "gridshell.h5")
    if os.path.exists(h5):
        os.remove(h5)

    def report(br, t1):
        p = br.param
        sps = [(sp.label, sp.kind, round(sp.params[p], 6), sp.multiplicity) for sp in br.special if sp.kind != "end"]
        print(f"{br.name}: {len(br)} points, {br.status}, {p} in [{br.params[p].min():.4g}, {br.params[p].max():.4g}], "
              f"z_max in [{br.measures['z_max'].min():.4f}, {br.measures['z_max'].max():.4f}], "
              f"special points (label, kind, {p}, multiplicity) {sps or 'none'}, {time.perf_counter() - t1:.1f} s", flush=True)
        return br

    t1 = time.perf_counter()
    rise = report(C.trace(scene.problem, np.asarray(u0), "shrink", params=scene.params(), bounds=(0.05, 0.5),
                          path=h5, name="rise", **opts), t1)
    t1 = time.perf_counter()
    load = report(C.trace(scene.problem, rise.u[-1], "g", params=rise.point(len(rise) - 1).params,
                          bounds=(0.0, weight), path=h5, name="weight", **opts), t1)
    start = load.point(len(load) - 1)
    branches = {}
    for name, direction, bounds in (("shrink-down", -1, (0.002, 0.55)), ("shrink-up", 1, (0.45, top))):
        t1 = time.perf_counter()
        branches[name] = report(C.trace(scene.problem, start.u, "shrink", params=start.params, bounds=bounds,
                                        direction=direction, path=h5, name=name, **opts), t1)
    fig = plt.figure(figsize=(14, 3.6))
    shown = [(branches["shrink-up"], top), (branches["shrink-up"], 0.5)]
    down = branches["shrink-down"]
    shown += [(down, float(sp.params["shrink"])) for sp in down.special if sp.kind in ("fold", "bp")][:2]
    for k, (br, target) in enumerate(shown[:4]):
        i = int(np.argmin(np.abs(br.params["shrink"] - target)))
        pt = br.point(i)
        ax = fig.add_subplot(1, 4, k + 1, projection="3d")
        render_shape(scene, pt.u, pt.params, ax=ax, width=0.12, colors=["#2a7ab0"] * 6 + ["#c0392b"] * 6,
                     title=f"{br.name}: shrink = {pt.params['shrink']:.3f}, g = {pt.params['g']:.2f}")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "gridshell.png"), dpi=110)
    print(f"wrote {h5} and {os.path.join(out, 'gridshell.png')}")


def part_refine(cells):
    """The table's discretisation error: the arm at gamma_1 = 45 and 135 deg with (segments,
    steps) = (2, 8), (4, 8), (4, 16); the largest change of any intersection angle (deg)."""
    for n in cells:
        ref = {}
        for seg, steps in ((2, 8), (4, 8), (4, 16)):
            scene = hinged_arm(n=n, w_over_t=1.2, segments=seg, steps=steps)
            u = None
            for gdeg in (5.0, 25.0, 45.0, 70.0, 100.0, 135.0):  # natural-parameter steps from the linear start
                g = math.radians(gdeg)
                res = C.newton(scene.problem, scene.start(g) if u is None else u, {"gamma_1": g}, tol=1e-12)
                assert bool(res.converged), (n, seg, steps, gdeg)
                u = res.u
                if gdeg in (45.0, 135.0):
                    ref[(seg, steps, gdeg)] = np.degrees(angles(scene, n, u, g)[0])
        for gdeg in (45.0, 135.0):
            d1 = np.abs(ref[(2, 8, gdeg)] - ref[(4, 16, gdeg)]).max()
            d2 = np.abs(ref[(4, 8, gdeg)] - ref[(4, 16, gdeg)]).max()
            print(f"N_b = {n}, gamma_1 = {gdeg:g} deg: max |angle(2 seg, 8 steps) - angle(4, 16)| = {d1:.2e} deg, "
                  f"(4, 8) vs (4, 16): {d2:.2e} deg", flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--part", choices=["arm", "convergence", "gridshell", "refine"], default="arm")
    ap.add_argument("--top", type=float, default=1.2, help="gridshell: largest shrink")
    ap.add_argument("--weight", type=float, default=4.0, help="gridshell: self-weight g of the shrink traces")
    ap.add_argument("--cells", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--out", default="/tmp/rodnet-networks")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    if args.part == "arm":
        part_arm(args.cells, args.out)
    elif args.part == "refine":
        part_refine(args.cells)
    elif args.part == "gridshell":
        part_gridshell(args.out, args.top, args.weight)
    else:
        part_convergence(args.cells)
    print(f"total {time.perf_counter() - t0:.1f} s")
