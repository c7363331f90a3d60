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

Measured (``--part arm``, w/t = 1.2, segments 2, steps 8, Dopri8; tol 1e-12):

    N_b = 1: 43 points, complete, max |y| on the branch 0.00e+00, special points none, 74.1 s
    N_b = 2: 83 points, complete, max |y| on the branch 0.00e+00, special points none, 99.2 s
    N_b = 3: 52 points, complete, max |y| on the branch 0.00e+00, special points none, 121.5 s
    N_b = 4: 53 points, complete, max |y| on the branch 0.00e+00, special points none, 281.1 s
    N_b = 5: 53 points, complete, max |y| on the branch 0.00e+00, special points none, 199.0 s
    N_b gamma_1  intersection angles gamma_2.. (deg)   |   ratios gamma_i/gamma_(i-1) (linear model)
      1    45.0   22.3638                                 | 0.4970(0.5000)   y_max=0.0e+00
      1    90.0   43.9122                                 | 0.4879(0.5000)   y_max=0.0e+00
      1   135.0   63.8463                                 | 0.4729(0.5000)   y_max=0.0e+00
      2    45.0   12.7975   6.3956                        | 0.2844(0.2857) 0.4998(0.5000)   y_max=0.0e+00
      2    90.0   25.2390  12.5955                        | 0.2804(0.2857) 0.4990(0.5000)   y_max=0.0e+00
      2   135.0   36.9780  18.4134                        | 0.2739(0.2857) 0.4980(0.5000)   y_max=0.0e+00
      3    45.0   12.0616   3.4450   1.7224               | 0.2680(0.2692) 0.2856(0.2857) 0.5000(0.5000)   y_max=0.0e+00
      3    90.0   23.8017   6.7916   3.3954               | 0.2645(0.2692) 0.2853(0.2857) 0.4999(0.5000)   y_max=0.0e+00
      3   135.0   34.9055   9.9452   4.9711               | 0.2586(0.2692) 0.2849(0.2857) 0.4999(0.5000)   y_max=0.0e+00
      4    45.0   12.0085   3.2320   0.9234   0.4617      | 0.2669(0.2680) 0.2691(0.2692) 0.2857(0.2857) 0.5000(0.5000)   y_max=0.0e+00
      4    90.0   23.6977   6.3723   1.8205   0.9102      | 0.2633(0.2680) 0.2689(0.2692) 0.2857(0.2857) 0.5000(0.5000)   y_max=0.0e+00
      4   135.0   34.7553   9.3324   2.6659   1.3329      | 0.2574(0.2680) 0.2685(0.2692) 0.2857(0.2857) 0.5000(0.5000)   y_max=0.0e+00
      5    45.0   12.0046   3.2167   0.8660   0.2474   0.1237 | 0.2668(0.2680) 0.2680(0.2680) 0.2692(0.2692) 0.2857(0.2857) 0.5000(0.5000)   y_max=0.0e+00
      5    90.0   23.6903   6.3422   1.7074   0.4878   0.2439 | 0.2632(0.2680) 0.2677(0.2680) 0.2692(0.2692) 0.2857(0.2857) 0.5000(0.5000)   y_max=0.0e+00
      5   135.0   34.7445   9.2884   2.5002   0.7143   0.3572 | 0.2574(0.2680) 0.2673(0.2680) 0.2692(0.2692) 0.2857(0.2857) 0.5000(0.5000)   y_max=0.0e+00
    total 1676.6 s (2-core machine shared with other jobs, load average 9-14)

The planar arm is an invariant subspace (y = 0 exactly at every point); that it stays planar
*stably* is what "special points none" says: no branch point (an out-of-plane pitchfork
would be one) between 5 and 135 deg for any N_b.

Refinement (``--part refine --cells 3``): the tabulated angles at (segments, steps) = (2, 8)
differ from (4, 16) by at most 1.95e-13 deg at gamma_1 = 45 deg and 2.59e-11 deg at 135 deg
((4, 8) vs (4, 16): 5e-15 and 7e-14 deg), so every printed digit of the table is converged.

Measured (``--part convergence``): the ratios approach the linear model's as gamma_1^2:

    N_b = 1: max_i |r_i - r_i^lin| and observed order
       gamma_1 =   1.0 deg: 1.496e-06  (per ratio 1.50e-06)
       gamma_1 =   2.0 deg: 5.984e-06  (per ratio 5.98e-06)  order 2.000
       gamma_1 =   4.0 deg: 2.393e-05  (per ratio 2.39e-05)  order 2.000
       gamma_1 =   8.0 deg: 9.574e-05  (per ratio 9.57e-05)  order 2.000
       gamma_1 =  16.0 deg: 3.829e-04  (per ratio 3.83e-04)  order 2.000
    N_b = 2: max_i |r_i - r_i^lin| and observed order
       gamma_1 =   1.0 deg: 6.552e-07  (per ratio 6.55e-07 1.22e-07)
       gamma_1 =   2.0 deg: 2.621e-06  (per ratio 2.62e-06 4.88e-07)  order 2.000
       gamma_1 =   4.0 deg: 1.048e-05  (per ratio 1.05e-05 1.95e-06)  order 2.000
       gamma_1 =   8.0 deg: 4.193e-05  (per ratio 4.19e-05 7.81e-06)  order 2.000
       gamma_1 =  16.0 deg: 1.677e-04  (per ratio 1.68e-04 3.12e-05)  order 2.000
    N_b = 3: max_i |r_i - r_i^lin| and observed order
       gamma_1 =   1.0 deg: 5.909e-07  (per ratio 5.91e-07 4.75e-08 8.85e-09)
       gamma_1 =   2.0 deg: 2.364e-06  (per ratio 2.36e-06 1.90e-07 3.54e-08)  order 2.000
       gamma_1 =   4.0 deg: 9.455e-06  (per ratio 9.45e-06 7.60e-07 1.42e-07)  order 2.000
       gamma_1 =   8.0 deg: 3.782e-05  (per ratio 3.78e-05 3.04e-06 5.66e-07)  order 2.000
       gamma_1 =  16.0 deg: 1.513e-04  (per ratio 1.51e-04 1.21e-05 2.26e-06)  order 2.000
    N_b = 4: max_i |r_i - r_i^lin| and observed order
       gamma_1 =   1.0 deg: 5.866e-07  (per ratio 5.87e-07 4.25e-08 3.41e-09 6.36e-10)
       gamma_1 =   2.0 deg: 2.346e-06  (per ratio 2.35e-06 1.70e-07 1.36e-08 2.54e-09)  order 2.000
       gamma_1 =   4.0 deg: 9.385e-06  (per ratio 9.39e-06 6.79e-07 5.46e-08 1.02e-08)  order 2.000
       gamma_1 =   8.0 deg: 3.754e-05  (per ratio 3.75e-05 2.72e-06 2.18e-07 4.07e-08)  order 2.000
       gamma_1 =  16.0 deg: 1.501e-04  (per ratio 1.50e-04 1.09e-05 8.72e-07 1.63e-07)  order 2.000
    N_b = 5: max_i |r_i - r_i^lin| and observed order
       gamma_1 =   1.0 deg: 5.863e-07  (per ratio 5.86e-07 4.21e-08 3.05e-09 2.45e-10 4.57e-11)
       gamma_1 =   2.0 deg: 2.345e-06  (per ratio 2.35e-06 1.68e-07 1.22e-08 9.80e-10 1.83e-10)  order 2.000
       gamma_1 =   4.0 deg: 9.380e-06  (per ratio 9.38e-06 6.74e-07 4.88e-08 3.92e-09 7.31e-10)  order 2.000
       gamma_1 =   8.0 deg: 3.752e-05  (per ratio 3.75e-05 2.69e-06 1.95e-07 1.57e-08 2.92e-09)  order 2.000
       gamma_1 =  16.0 deg: 1.501e-04  (per ratio 1.50e-04 1.08e-05 7.79e-07 6.26e-08 1.17e-08)  order 2.000
    total 161.1 s

Measured (``--part gridshell``, 340 unknowns, segments 2, steps 8; under load 15-17 on 2 cores):

    start at shrink = 0.05, g = 0 (Newton homotopy): 224.3 s, {'shrink': 0.05, 'w_over_t': 5.0, 'g': 0.0, 'c00_delta1': -0.0314, 'c00_delta1_deg': -1.79912, 'c01_delta1': 0.0314, 'c01_delta1_deg': 1.79912, 'c10_delta1': 0.0314, 'c10_delta1_deg': 1.79912, 'c11_delta1': -0.0314, 'c11_delta1_deg': -1.79912, 'epsilon': 1.01162, 'mu_max': 0.0, 'z_max': 0.19814, 'z_min': -0.0, 'residual_max': 0.0}
    rise: 74 points, complete, shrink in [0.05, 0.5], z_max in [0.1981, 0.5916], special points (label, kind, shrink, multiplicity) none, 68.7 s
    weight: 62 points, complete, g in [0, 4], z_max in [0.5272, 0.5916], special points (label, kind, g, multiplicity) none, 76.8 s
    shrink-down: 101 points, complete, shrink in [0.2485, 0.55], z_max in [0.1559, 0.5272], special points (label, kind, shrink, multiplicity) [('B1', 'bp', 0.345992, 2), ('B2', 'bp', 0.295373, 1), ('F1', 'fold', 0.248547, 1)], 16.9 s
    shrink-up: 52 points, complete, shrink in [0.5, 1.2], z_max in [0.5272, 0.7012], special points (label, kind, shrink, multiplicity) none, 2.7 s

Without weight the dome rises smoothly (no fold or branch point for shrink in [0.002, 1.2]).
Under its self-weight g = 4 the shrink traced downward meets a double branch point (the
square's symmetry gives a two-dimensional kernel), a simple one, and the snap-through fold,
after which the branch returns on the lower (unstable) shells.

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

    from rodnet.registry import build_scene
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
