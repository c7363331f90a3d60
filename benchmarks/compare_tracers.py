"""Warm traces with two versions of the tracer, alternated in one process.

Another checkout's ``continuation/detect.py`` (the "before" tracer; its ``kernels``,
``options`` and ``problem`` must be the same as this checkout's) is loaded beside the current
one, and ``continuation.trace`` uses each in turn: both run on the same compiled kernels under
the same load, which on a shared machine swings too much between processes to compare two runs.
Per version: step-kernel calls, the kernel's share (dispatch to ready), the rest, the warm wall
and CPU medians, and the branch points (deg).

Both versions run with the host BLAS at one thread (importing :mod:`continuation` caps it; on a
loaded machine threaded LAPACK slows each dense SVD of a located point by orders of magnitude,
docs/findings/2026-12-22-blas-threads.md).

Run:  python benchmarks/compare_tracers.py OTHER/continuation/detect.py
          [bigon|ring_IIIIII|ring_three_loop] [--rounds 7]
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import statistics
import sys
import time

import jax

import continuation.detect as current_detect
import continuation.trace  # noqa: F401  (registers the module; the package attribute ``trace`` is the function)
from continuation.kernels import kernels_for
from rodnet.registry import build_scene
from rodnet.study import trace_tree

ROWS = {
    "bigon": (dict(name="bigon", w_over_t=2.0), (1.0, 180.0)),
    "ring_IIIIII": (dict(name="ring", n=6, w_over_t=8.0, cells="IIIIII"), (1.0, 180.0)),
    "ring_three_loop": (dict(name="ring", n=6, w_over_t=8.0, cells="three-loop"), (30.0, 70.0)),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", help="path of the other version's continuation/detect.py")
    ap.add_argument("row", nargs="?", default="bigon", choices=sorted(ROWS))
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args(argv)
    spec = importlib.util.spec_from_file_location("continuation.detect_before", args.before)
    before = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = before
    spec.loader.exec_module(before)
    trace_module = sys.modules["continuation.trace"]
    versions = {"before": before.Tracer, "after": current_detect.Tracer}

    scene_spec, (lo, hi) = ROWS[args.row]
    scene_spec = dict(scene_spec)
    scene = build_scene(scene_spec.pop("name"), **scene_spec)
    k = kernels_for(scene.problem, "gamma")
    step, kernel = k.step, [0.0, 0]

    def timed(*a, **kw):
        t0 = time.perf_counter()
        out = jax.block_until_ready(step(*a, **kw))
        kernel[0] += time.perf_counter() - t0
        kernel[1] += 1
        return out

    k.step = timed

    def job(v):
        trace_module.Tracer = versions[v]
        kernel[0], kernel[1] = 0.0, 0
        t0, c0 = time.perf_counter(), time.process_time()
        br = trace_tree(scene, "gamma", math.radians(lo), math.radians(hi), progress=False)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        bps = [round(math.degrees(sp.params["gamma"]), 7) for b in br for sp in b.specials("bp")]
        return wall, cpu, kernel[0], kernel[1], bps

    for v in versions:  # compile, then one warm run each
        job(v)
        job(v)
    runs = {v: [] for v in versions}
    for _ in range(args.rounds):
        for v in versions:
            runs[v].append(job(v))
    trace_module.Tracer = current_detect.Tracer
    print(f"{args.row}: {args.rounds} alternating rounds, load {os.getloadavg()[0]:.2f}")
    for v, r in runs.items():
        wall = [x[0] for x in r]
        print(f"  {v:6s} {r[0][3]} calls: warm median {statistics.median(wall):.3f} s (min {min(wall):.3f}), "
              f"CPU {statistics.median(x[1] for x in r):.3f} s, kernel {statistics.median(x[2] for x in r):.3f} s, "
              f"rest {statistics.median(x[0] - x[2] for x in r):.3f} s; bps {r[0][4]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
