"""Design studies (issue 8): run time and iteration count of each optimisation.

Part A -- bifurcation design, bigon: the w/t for which B1 sits at 30 deg (from w/t = 2,
B1 = 45.49 deg), confirmed by an independent trace of the planar branch at that w/t.
Part B -- bifurcation design, 6-ring: the w/t for which the three-loop state gains
stability (its double branch point) at 50 deg (from w/t = 8, 48.47 deg), confirmed by
tracing the three-loop branch at that w/t.
Part C -- inverse problem: the per-cell angles of a 5-cell arch (both ends clamped,
w/t = 8) recovered from its node positions, from a start 20 deg away from every angle.
Part D -- shape design: per-cell angles of the arch whose nodes lie on a target outline,
the half-ellipse of rise 0.9 x half-span on the supports' chord (the start, all cells at
52 deg, is near the half-circle); the designed arch is checked not to cross itself and
drawn beside the target (benchmarks/results/design_arch_shape.png).

Each row: the answer, the independent check, L-BFGS iterations (accepted iterates),
wall time of the optimisation alone (the setup -- tracing, locating the start point,
compilation on a cold cache -- is timed apart as "setup s"). Histories are saved to
benchmarks/results/design_<part>.h5.

The closing table splits each optimisation's time into its first evaluation (the
equilibrium, its derivative kernels compiled on a cold cache) and the iterations after it.

Run:  python benchmarks/design.py [--part A|B|C|D ...] | --summary

Measured answers and times: docs/findings/design.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time


RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")


def progress(it, hist):
    print(f"    it {it:3d}  loss {hist.loss[-1]:.3e}  |grad| {hist.grad_norm[-1]:.2e}  "
          + "  ".join(f"{n} {v[-1] / (math.pi / 180) if hist.units.get(n) == 'rad' else v[-1]:.8f}"
                      for n, v in hist.params.items()), flush=True)


def part_a():
    from rodnet.studies.design import b1_at

    t0 = time.perf_counter()
    r = b1_at(30.0, callback=progress, save_to=os.path.join(RESULTS, "design_A.h5"))
    total = time.perf_counter() - t0
    print(f"A  bigon B1 at 30 deg: w/t = {r['w_over_t']:.10f}; designed B1 {r['gamma_deg']:.10f} deg; "
          f"independent trace B1 {r['confirm_deg']:.10f} deg (|diff| {abs(r['confirm_deg'] - 30.0):.2e} deg); "
          f"{r['iterations']} iterations, {r['seconds']:.1f} s optimisation, {total - r['seconds']:.1f} s setup+check")
    return {"w_over_t": r["w_over_t"], "gamma_deg": r["gamma_deg"], "confirm_deg": r["confirm_deg"],
            "iterations": r["iterations"], "seconds": r["seconds"], "total_s": total}


def part_b():
    from rodnet.studies.design import three_loop_at

    t0 = time.perf_counter()
    r = three_loop_at(50.0, callback=progress, save_to=os.path.join(RESULTS, "design_B.h5"))
    total = time.perf_counter() - t0
    print(f"B  6-ring three-loop double BP at 50 deg: w/t = {r['w_over_t']:.10f}; designed {r['gamma_deg']:.10f} deg; "
          f"independent trace {r['confirm_deg']:.10f} deg (multiplicity {r['multiplicity']}, |diff| "
          f"{abs(r['confirm_deg'] - 50.0):.2e} deg); {r['iterations']} iterations, {r['seconds']:.1f} s optimisation, "
          f"{total - r['seconds']:.1f} s setup+check")
    return {"w_over_t": r["w_over_t"], "gamma_deg": r["gamma_deg"], "confirm_deg": r["confirm_deg"],
            "multiplicity": r["multiplicity"], "iterations": r["iterations"], "seconds": r["seconds"], "total_s": total}


def part_c():
    from rodnet.studies.design import arch_inverse

    t0 = time.perf_counter()
    r = arch_inverse(callback=progress, save_to=os.path.join(RESULTS, "design_C.h5"))
    total = time.perf_counter() - t0
    print(f"C  5-cell arch inverse problem: hidden {r['hidden_deg']} deg, start {r['start_deg']} deg, recovered "
          f"{[round(v, 9) for v in r['recovered_deg']]} deg; max angle error {r['max_error_deg']:.2e} deg, "
          f"max node distance {r['fit']:.2e}; {r['iterations']} iterations, {r['seconds']:.1f} s optimisation, "
          f"{total - r['seconds']:.1f} s setup")
    return {k: r[k] for k in ("hidden_deg", "start_deg", "recovered_deg", "max_error_deg", "fit", "iterations",
                              "seconds")} | {"total_s": total}


def part_d():
    import matplotlib

    matplotlib.use("Agg")

    from rodnet.studies.design import arch_shape, draw_arch_shape

    t0 = time.perf_counter()
    r = arch_shape(callback=progress, save_to=os.path.join(RESULTS, "design_D.h5"))
    total = time.perf_counter() - t0
    print(f"D  arch on a half-ellipse, span {r['span']:.6f}, rise {r['rise']:.6f}: angles "
          f"{[round(v, 6) for v in r['angles_deg']]} deg; node gap {r['fit_error']:.2e} (start "
          f"{r['start_fit_error']:.2e}); clearance {r['clearance']:.3f} (start {r['start_clearance']:.3f}); "
          f"{r['iterations']} iterations, {r['seconds']:.1f} s optimisation, {total - r['seconds']:.1f} s setup")
    draw_arch_shape(r).savefig(os.path.join(RESULTS, "design_arch_shape.png"), dpi=90)
    return {"span": r["span"], "rise": r["rise"], "fit_error": r["fit_error"],
            "start_fit_error": r["start_fit_error"], "clearance": r["clearance"], "angles_deg": r["angles_deg"],
            "iterations": r["iterations"], "seconds": r["seconds"], "total_s": total}


PARTS = {"A": part_a, "B": part_b, "C": part_c, "D": part_d}


def summary():
    """The table of the saved histories: iterations, the first evaluation (which compiles the
    solve's derivative kernels on a cold cache) and the iterations after it, final loss."""
    from rodnet.design import load_history

    print(f"{'part':4} {'study':16} {'status':34} {'iter':>4} {'first eval s':>12} {'iterations s':>12} "
          f"{'s/iter':>7} {'final loss':>10}")
    for name in sorted(PARTS):
        path = os.path.join(RESULTS, f"design_{name}.h5")
        if not os.path.exists(path):
            continue
        h = load_history(path)
        rest = h.time[-1] - h.time[0]
        print(f"{name:4} {h.info.get('study', ''):16} {h.status[:34]:34} {h.iterations:4d} {h.time[0]:12.1f} "
              f"{rest:12.1f} {rest / max(h.iterations, 1):7.2f} {h.loss[-1]:10.2e}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", action="append", choices=sorted(PARTS), help="run only these parts")
    parser.add_argument("--summary", action="store_true", help="only print the table of the saved histories")
    args = parser.parse_args()
    if args.summary:
        summary()
        return
    os.makedirs(RESULTS, exist_ok=True)
    out = {}
    for name in args.part or sorted(PARTS):
        out[name] = PARTS[name]()
        path = os.path.join(RESULTS, f"design_{name}.json")
        with open(path, "w") as f:
            json.dump(out[name], f, indent=1)
    print(json.dumps(out, indent=1))
    summary()


if __name__ == "__main__":
    main()
