"""Where the step-kernel calls of a warm trace go: stepping, and each stage of special-point location.

For one row of ``benchmarks/speed.py`` (the w/t = 2 bigon, 1 -> 180 deg; the 6-ring IIIIII,
1 -> 180 deg; the 6-ring three-loop, 30 -> 70 deg; ``DEFAULT_OPTIONS``) the trace is run once
to compile, then once with the continuation step kernel counted: every call and its Newton
iterations are charged to the innermost stage of the tracer on the call stack (``advance``: a
continuation step; ``_locate_simple`` / ``illinois``: a simple branch point or fold;
``locate_bps``: samples that split a bracket holding several crossings; ``polish_multiple``:
the kernel search of a multiple point; ...), and the calls of location to the step (by its
start) whose special points they locate. Then ``--repeat`` warm runs are timed (wall and
process CPU, median). The special points are printed with 13 digits (radians), so that two
versions of the code can be compared point by point.

Run:  python benchmarks/location_cost.py [bigon|ring_IIIIII|ring_three_loop] [--repeat 5] [--json FILE]
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import statistics
import sys
import time
import traceback

from continuation.kernels import kernels_for
from rodnet.registry import build_scene
from rodnet.study import trace_tree

ROWS = {
    "bigon": (dict(name="bigon", w_over_t=2.0), (1.0, 180.0)),
    "ring_IIIIII": (dict(name="ring", n=6, w_over_t=8.0, cells="IIIIII"), (1.0, 180.0)),
    "ring_three_loop": (dict(name="ring", n=6, w_over_t=8.0, cells="three-loop"), (30.0, 70.0)),
}
# stages charged, innermost first on the stack
STAGES = ("polish_multiple", "_finish_bp", "_locate_simple", "illinois", "refine_dip", "scan_bps", "locate_bps",
          "side_stability", "kernel_at", "point_at_param", "advance", "_start_and_run")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("row", nargs="?", default="bigon", choices=sorted(ROWS))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    spec, (lo, hi) = ROWS[args.row]
    spec = dict(spec)
    scene = build_scene(spec.pop("name"), **spec)
    k = kernels_for(scene.problem, "gamma")
    step = k.step
    calls, newton = collections.Counter(), collections.Counter()
    step_calls, step_newton = collections.Counter(), collections.Counter()
    counting = [False]

    def step_start():
        """The parameter (deg) at the start of the step whose special points are being located."""
        f = sys._getframe(2)
        while f is not None:
            if f.f_code.co_name in ("detect", "dip_extras") and ("a0" in f.f_locals or "left" in f.f_locals):
                s0 = f.f_locals.get("a0", f.f_locals.get("left"))
                return round(math.degrees(s0.lam), 4)
            f = f.f_back
        return None

    def counted(*a, **kw):
        c, an = step(*a, **kw)
        if counting[0]:
            names = [f.name for f in traceback.extract_stack()]
            stage = next((n for n in reversed(names) if n in STAGES), "other")
            calls[stage] += 1
            newton[stage] += int(c.iterations)
            start = step_start()
            if start is not None:
                step_calls[start] += 1
                step_newton[start] += int(c.iterations)
        return c, an

    k.step = counted

    def job():
        return trace_tree(scene, "gamma", math.radians(lo), math.radians(hi), progress=False)

    job()
    counting[0] = True
    branches = job()
    counting[0] = False
    walls, cpus = [], []
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        job()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    load = os.getloadavg()[0]
    specials = [{"branch": b.name, "kind": sp.kind, "label": sp.label, "param": sp.params[b.param],
                 "multiplicity": sp.multiplicity, "located_within": sp.info.get("located_within")}
                for b in branches for sp in b.special]
    out = {"row": args.row, "points": sum(len(b) for b in branches), "calls": sum(calls.values()),
           "newton": sum(newton.values()), "by_stage": {s: [calls[s], newton[s]] for s in calls},
           "location_by_step": {str(k): [step_calls[k], step_newton[k]] for k in sorted(step_calls)},
           "warm_s": statistics.median(walls), "warm_cpu_s": statistics.median(cpus), "walls": walls,
           "load_after": load, "specials": specials}
    print(f"{args.row}: {out['points']} points, {out['calls']} step-kernel calls, {out['newton']} Newton iterations")
    for s in sorted(calls, key=lambda s: -calls[s]):
        print(f"  {s:16s} {calls[s]:4d} calls {newton[s]:5d} Newton")
    for k in sorted(step_calls):
        print(f"  location in the step from {k:9.4f} deg: {step_calls[k]:3d} calls {step_newton[k]:4d} Newton")
    for sp in specials:
        lw = sp["located_within"]
        print(f"  {sp['label']:4s} {sp['param']:.13f} rad  {math.degrees(sp['param']):.10f} deg  m={sp['multiplicity']}"
              + ("" if lw is None else f"  located_within {lw:.1e}"))
    print(f"  warm {out['warm_s']:.3f} s (median of {args.repeat}; CPU {out['warm_cpu_s']:.3f} s), "
          f"load {load:.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
