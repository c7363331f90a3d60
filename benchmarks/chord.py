"""Chord corrections against Newton alone: the same traces with ``chord_max`` 0 and 8, in one process.

Each row traces one branch with :data:`rodnet.study.DEFAULT_OPTIONS`, once per variant to compile,
then ``--rounds`` times alternating the variants (the wall time of a shared machine drifts from
minute to minute; alternating in one process compares the two under the same load). Printed per
variant: the median warm seconds, the points, the step-kernel calls, the Newton iterations and the
chord updates in them, and the special points (degrees), which must agree to the location tolerance.

Run:  python benchmarks/chord.py [--rows bigon ring three fifteen] [--rounds 5]
      (``fifteen``: the 15-ring's all-I single loop 2 -> 46 deg, about 3 minutes on 2 cores)
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

import continuation as C
from continuation.kernels import kernels_for
from continuation.newton import newton
from rodnet.scenes import build_scene
from rodnet.scenes.ring import ring
from rodnet.study import DEFAULT_OPTIONS, trace_tree


def _scene_row(spec: dict, lo: float, hi: float):
    scene = build_scene(**spec)

    def run(chord_max: int):
        return trace_tree(scene, "gamma", math.radians(lo), math.radians(hi), progress=False,
                          options={"chord_max": chord_max})

    return scene.problem, run


def _fifteen_row():
    r15 = ring(15, 8.0)
    problem = r15.problem
    g0 = math.radians(2.0)
    start = newton(problem, r15.start(g0, "circle"), problem.param_values({"gamma": g0}), tol=1e-12, max_iter=40)

    def run(chord_max: int):
        return [C.trace(problem, np.asarray(start.u), "gamma", params={"gamma": g0, "w_over_t": 8.0},
                        bounds=(g0, math.radians(46.0)), name="1-loop", **{**DEFAULT_OPTIONS, "chord_max": chord_max})]

    return problem, run


ROWS = {
    "bigon": ("bigon w/t 2, 1 -> 180 deg", lambda: _scene_row(dict(name="bigon", w_over_t=2.0), 1, 180)),
    "ring": ("6-ring IIIIII w/t 8, 1 -> 180 deg",
             lambda: _scene_row(dict(name="ring", n=6, w_over_t=8.0, cells="IIIIII"), 1, 180)),
    "three": ("6-ring three-loop w/t 8, 30 -> 70 deg",
              lambda: _scene_row(dict(name="ring", n=6, w_over_t=8.0, cells="three-loop"), 30, 70)),
    "fifteen": ("15-ring all-I single loop, 2 -> 46 deg", _fifteen_row),
}


def measure(row: str, rounds: int, variants=(0, 8)) -> list[dict]:
    problem, run = ROWS[row][1]()
    k = kernels_for(problem, "gamma")
    counts = [0, 0, 0]
    step = k.step

    def counting(*args, **kwargs):
        c, a = step(*args, **kwargs)
        counts[0] += 1
        counts[1] += int(c.iterations)
        counts[2] += int(c.chord_iterations)
        return c, a

    k.step = counting
    first = {}
    for v in variants:
        counts[:] = [0, 0, 0]
        branches = run(v)
        specials = [f"{sp.label} {math.degrees(sp.params['gamma']):.8f}" for b in branches for sp in b.special
                    if sp.kind in ("bp", "fold")]
        first[v] = dict(points=sum(len(b) for b in branches), calls=counts[0], newton=counts[1], chord=counts[2],
                        specials=specials)
    walls = {v: [] for v in variants}
    for _ in range(rounds):
        for v in variants:
            t0 = time.perf_counter()
            run(v)
            walls[v].append(time.perf_counter() - t0)
    k.step = step
    return [dict(row=ROWS[row][0], chord_max=v, warm_s=statistics.median(walls[v]), **first[v]) for v in variants]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", nargs="+", choices=sorted(ROWS), default=["bigon", "ring", "three"])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    print("| trace | chord_max | warm s (median) | points | calls | Newton | chord | special points (deg) |")
    print("|---|---|---|---|---|---|---|---|")
    for row in args.rows:
        for r in measure(row, args.rounds):
            print(f"| {r['row']} | {r['chord_max']} | {r['warm_s']:.3f} | {r['points']} | {r['calls']} | "
                  f"{r['newton']} | {r['chord']} | {', '.join(r['specials'])} |", flush=True)


if __name__ == "__main__":
    main()
