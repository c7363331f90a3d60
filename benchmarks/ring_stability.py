"""The 6-bigon ring's states (w/t = 8) with computed stability: Figure SixBigonRingstableAll.

For each named state (default: all twelve of rodnet.studies.ring_stability.STATE_RANGES)
it builds the state at its start angle, traces it down and up in gamma with the
index of the second variation every 8 points and on both sides of every special
point, and prints

* Table A -- the computed stable interval through the start point, each end named
  by the located fold or branch point where the index leaves 0, beside the paper's
  interval (Fig. SixBigonRingstableAll), and further stable runs;
* Table B -- the cost per state: build time, trace time per leg, points, stability
  evaluations.

Branches are kept in --out (HDF5); a rerun loads the states already traced
(delete the file to time them again).

Run:  python benchmarks/ring_stability.py [--states IOIOIO,IOIIIO] [--out six_ring_states.h5]
      (all twelve states: tens of minutes on 2 cores)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rodnet.studies import ring_stability as RS


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", default=",".join(RS.STATE_RANGES), help="comma-separated state names")
    ap.add_argument("--out", default="six_ring_states.h5", help="HDF5 file keeping the traced states")
    ap.add_argument("--every", type=int, default=8, help="stability every K points (and at special points)")
    args = ap.parse_args(argv)
    names = [s for s in args.states.split(",") if s]
    unknown = [s for s in names if s not in RS.STATE_RANGES]
    if unknown:
        ap.error(f"unknown state(s) {unknown}; known: {', '.join(RS.STATE_RANGES)}")
    results, costs = {}, []
    for name in names:
        t0 = time.perf_counter()
        try:
            res = RS.six_ring_states([name], path=args.out, stability_every=args.every,
                                     log=lambda m: print("  " + m, flush=True))[name]
        except (ValueError, RuntimeError) as error:
            print(f"{name}: not built: {error}", flush=True)
            continue
        results[name] = res
        legs = [res[k] for k in RS.LEGS if res.get(k) is not None]
        costs.append((name, res["seconds"], sum(len(b) for b in legs),
                      sum(int((np.asarray(b.stability) >= 0).sum()) for b in legs), time.perf_counter() - t0))
    print(f"\nTable A: stable intervals, computed vs paper (w/t = 8, M = 2 segments, 8 steps, "
          f"{'/'.join(map(str, RS.RING_ELEMENTS))} elements per strip)")
    print(RS.format_intervals(results))
    print("\nTable B: cost per state (s; blank: loaded from the file)")
    print(f"{'state':<11} {'build':>7} {'down':>7} {'up':>7} {'up2, 3':>7} {'points':>7} {'stab evals':>10} "
          f"{'total':>7}")
    for name, sec, npts, nstab, total in costs:
        f = lambda k: f"{sec[k]:7.1f}" if k in sec else " " * 7
        followed = sum(sec[k] for k in RS.LEGS[2:] if k in sec)
        later = f"{followed:7.1f}" if followed else " " * 7
        print(f"{name:<11} {f('build')} {f('down')} {f('up')} {later} {npts:>7} "
              f"{nstab:>10} {total:7.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
