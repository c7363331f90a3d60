"""The step-kernel time of a warm trace, compared between versions of the tracer in one process.

On a shared machine the wall time of a trace swings by a factor of several from minute to minute,
so two versions of the tracer timed in separate processes cannot be compared. Instead each version
records the arguments of every step-kernel call of one warm trace (``capture``, run with that
version on the path), and one process replays the recorded sequences alternately, ``--rounds``
times (``replay``): the kernel's share of each trace, compiled once, under the same load. The
Python work between calls is not in this number.

Run:  PYTHONPATH=<version A> python benchmarks/replay_kernel_calls.py capture a.pkl [--row bigon]
      PYTHONPATH=<version B> python benchmarks/replay_kernel_calls.py capture b.pkl
      python benchmarks/replay_kernel_calls.py replay a.pkl b.pkl [--rounds 7]
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import statistics
import sys
import time

import jax
import numpy as np

from continuation.kernels import kernels_for
from rodnet.registry import build_scene
from rodnet.study import trace_tree

ROWS = {
    "bigon": (dict(name="bigon", w_over_t=2.0), (1.0, 180.0)),
    "ring_three_loop": (dict(name="ring", n=6, w_over_t=8.0, cells="three-loop"), (30.0, 70.0)),
}


def _kernels(row):
    spec = dict(ROWS[row][0])
    scene = build_scene(spec.pop("name"), **spec)
    return scene, kernels_for(scene.problem, "gamma")


def capture(path: str, row: str) -> None:
    scene, k = _kernels(row)
    lo, hi = ROWS[row][1]
    step, calls = k.step, []

    def recording(*a, **kw):
        calls.append((jax.tree_util.tree_map(np.asarray, a), kw))
        return step(*a, **kw)

    trace_tree(scene, "gamma", math.radians(lo), math.radians(hi), progress=False)  # compile
    k.step = recording
    trace_tree(scene, "gamma", math.radians(lo), math.radians(hi), progress=False)
    k.step = step
    with open(path, "wb") as fh:
        pickle.dump({"row": row, "calls": calls}, fh)
    print(f"{path}: {len(calls)} calls of the {row} row")


def replay(paths: list[str], rounds: int) -> None:
    seqs = {}
    for p in paths:
        with open(p, "rb") as fh:
            seqs[p] = pickle.load(fh)
    rows = {d["row"] for d in seqs.values()}
    if len(rows) != 1:
        raise SystemExit(f"the captures are of different rows: {sorted(rows)}")
    _, k = _kernels(rows.pop())

    def run(calls):
        t0, c0 = time.perf_counter(), time.process_time()
        for a, kw in calls:
            jax.block_until_ready(k.step(*a, **kw))
        return time.perf_counter() - t0, time.process_time() - c0

    for d in seqs.values():
        run(d["calls"])  # compile (or load) the kernel variants used
    times = {p: [] for p in seqs}
    for _ in range(rounds):
        for p, d in seqs.items():
            times[p].append(run(d["calls"]))
    print(f"load {os.getloadavg()[0]:.2f} after {rounds} alternating rounds")
    for p, t in times.items():
        wall, cpu = [x[0] for x in t], [x[1] for x in t]
        print(f"  {p}: {len(seqs[p]['calls'])} calls, kernel wall median {statistics.median(wall):.3f} s "
              f"(min {min(wall):.3f}), CPU median {statistics.median(cpu):.3f} s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("capture")
    c.add_argument("path")
    c.add_argument("--row", default="bigon", choices=sorted(ROWS))
    r = sub.add_parser("replay")
    r.add_argument("paths", nargs="+")
    r.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args(argv)
    if args.cmd == "capture":
        capture(args.path, args.row)
    else:
        replay(args.paths, args.rounds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
