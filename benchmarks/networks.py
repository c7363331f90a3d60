"""Hinged bigon arm and network benchmarks: the paper's Figure HingedBigonArmConfigSet table,
the O(gamma_1^2) convergence to the linear beam model, and timings.

    PYTHONPATH=. python benchmarks/networks.py --part arm [--cells 1 2 3 4 5] [--out DIR]
    PYTHONPATH=. python benchmarks/networks.py --part convergence
    PYTHONPATH=. python benchmarks/networks.py --part gridshell [--top 1.2]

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


def part_gridshell(out, top):
    """The 2x2 gridshell from examples/gridshell_2x2.json: start (Newton homotopy), trace in
    shrink up to ``top`` and down to 0.002 (folds and branch points detected), store, render."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rodnet.registry import build_scene
    from rodnet.render import render_shape
    from rodnet.scenes.from_file import read_network_file
    from rodnet.study import DEFAULT_OPTIONS

    here = os.path.dirname(os.path.abspath(__file__))
    t0 = time.perf_counter()
    scene = build_scene("network", description=read_network_file(os.path.join(here, "..", "examples", "gridshell_2x2.json")))
    u0 = scene.start(0.05)
    print(f"start at shrink = 0.05 (Newton homotopy): {time.perf_counter() - t0:.1f} s, "
          f"{ {k: round(v, 5) for k, v in scene.describe(u0, scene.params()).items() if isinstance(v, float)} }", flush=True)
    h5 = os.path.join(out, "gridshell.h5")
    branches = {}
    for name, direction, bounds in (("dome-up", 1, (0.05, top)), ("dome-down", -1, (0.002, 0.05))):
        t1 = time.perf_counter()
        br = C.trace(scene.problem, np.asarray(u0), "shrink", params=scene.params(), bounds=bounds, direction=direction,
                     path=h5, name=name, force=True, **{**DEFAULT_OPTIONS, "max_points": 400})
        branches[name] = br
        sps = [(sp.kind, sp.label, round(sp.params["shrink"], 6)) for sp in br.special]
        print(f"{name}: {len(br)} points, {br.status}, shrink in [{br.params['shrink'].min():.4g}, "
              f"{br.params['shrink'].max():.4g}], z_max up to {br.measures['z_max'].max():.4f}, "
              f"crossing-angle change up to {math.degrees(np.abs(br.measures['c00_delta1']).max()):.2f} deg, "
              f"special points {sps}, {time.perf_counter() - t1:.1f} s", flush=True)
    br = branches["dome-up"]
    fig = plt.figure(figsize=(12, 3.6))
    for k, target in enumerate((0.1, 0.5, top)):
        i = int(np.argmin(np.abs(br.params["shrink"] - target)))
        pt = br.point(i)
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        render_shape(scene, pt.u, pt.params, ax=ax, width=0.12, colors=["#2a7ab0"] * 6 + ["#c0392b"] * 6,
                     title=f"shrink = {pt.params['shrink']:.2f}, rise {pt.measures['z_max']:.3f}")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "gridshell.png"), dpi=110)
    print(f"wrote {h5} and {os.path.join(out, 'gridshell.png')}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--part", choices=["arm", "convergence", "gridshell"], default="arm")
    ap.add_argument("--top", type=float, default=1.2, help="gridshell: largest shrink")
    ap.add_argument("--cells", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--out", default="/tmp/rodnet-networks")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    if args.part == "arm":
        part_arm(args.cells, args.out)
    elif args.part == "gridshell":
        part_gridshell(args.out, args.top)
    else:
        part_convergence(args.cells)
    print(f"total {time.perf_counter() - t0:.1f} s")
