"""Overcurvature ``N_b alpha / 180 deg`` at the paper's points, under refinement.

The overcurvature of an ``N_b``-bigon ring at intersection angle ``gamma`` is
``N_b alpha(gamma) / 180 deg``, with ``alpha`` the tangent angle of the isolated
bigon with the same ``gamma`` and ``w/t`` (paper section 6.1 and Figure
BigonAnisotropy(c); :func:`rodnet.overcurvature.overcurvature`: the buckled
branch born at the bigon's ``B1``, traced to exactly ``gamma``). At a special
point of a ring it depends on two discretisations: that of the ring, which
places ``gamma``, and that of the bigon, which gives ``alpha`` there.

Part A -- the undercurved 6-ring of Fig. bigonmodel(g): ``gamma = 60 deg``,
``w/t = 8`` (paper: ``N_b alpha / 180 ~ 1.74``). ``alpha`` at each bigon
setting (segments M per strip, Dopri8 steps S per segment).

Part B -- Table 1's critical overcurvature at ``w/t`` = 8, 2, 1.75 (paper 1.5425,
1.1397, 0.8834): for each setting the three-loop double branch point "0" of the
6-ring at that ``w/t`` is located on the three-loop branch
(:func:`rodnet.studies.ring.three_loop_pitchfork`, locate_tol 1e-12 rad, a
window of +-3 deg about the paper's angle), then ``alpha`` of the bigon at that
``gamma`` with the same setting. The ring is located at the ring settings only
(its finest ``gamma`` serves the finer bigon settings). Printed beside: the
slope ``d(overcurvature)/d gamma`` per degree (central difference, +-1e-3 deg)
and, as a diagnostic only, the overcurvature at the paper's printed angle.

Part C -- the 15-ring's overcurvature at its double pitchfork ``1+`` (paper 3.63 at
its 43.4 deg): ``gamma(1+)`` is not relocated here; it is the converged value
43.5521199 deg of docs/findings/fifteen-refinement.md (M2/S8 .. M4/S16 within
1e-7 deg), and ``alpha`` is refined at it. Beside: the slope, and the
overcurvature at 43.4 (the paper's angle) and at 43.2256 (the fold of the
gravity-broken pitchfork for g = 3e-5, the paper's route), as diagnostics.

Run:  python benchmarks/overcurvature.py [--part A|B|C] [--w 8 2 1.75]
Measured values, the load and the run time: docs/findings/2026-12-22-overcurvature.md.
"""

from __future__ import annotations

import argparse
import math
import time

from rodnet.overcurvature import overcurvature
from rodnet.scenes.ring import ring
from rodnet.studies.ring import TABLE1_PAPER, three_loop_pitchfork

BIGON_SETTINGS = ((2, 8), (4, 16), (8, 32))
RING_SETTINGS = ((2, 8), (4, 16))
FIFTEEN_1PLUS_DEG = 43.5521199  # docs/findings/fifteen-refinement.md, M4/S16 (M2/S8: 43.5521198)
FIFTEEN_GRAVITY_FOLD_DEG = 43.2256  # docs/paper-numbers.md row 58: the fold for g = 3e-5
SLOPE_STEP_DEG = 1e-3


def slope_per_deg(n_cells: int, gamma: float, w_over_t: float, segments: int = 2, steps: int = 8) -> float:
    """``d(N_b alpha / pi) / d gamma`` per degree at ``gamma`` (rad), central difference."""
    h = math.radians(SLOPE_STEP_DEG)
    up = overcurvature(n_cells, gamma + h, w_over_t, segments=segments, steps=steps)
    down = overcurvature(n_cells, gamma - h, w_over_t, segments=segments, steps=steps)
    return (up - down) / (2.0 * SLOPE_STEP_DEG)


def refine_at(n_cells: int, w_over_t: float, gammas: list[float], settings=BIGON_SETTINGS) -> list[tuple]:
    """Rows ``(M, S, gamma, overcurvature, seconds)``; ``gammas[i]`` (rad) is used with
    ``settings[i]`` (the last gamma for any further setting)."""
    rows = []
    for i, (M, S) in enumerate(settings):
        g = gammas[min(i, len(gammas) - 1)]
        t0 = time.perf_counter()
        oc = overcurvature(n_cells, g, w_over_t, segments=M, steps=S)
        rows.append((M, S, g, oc, time.perf_counter() - t0))
    return rows


def print_rows(rows, ring_settings=None) -> None:
    finest = rows[-1][3]
    print(f"{'bigon M/S':>10} {'ring M/S':>9} {'gamma deg':>14} {'N_b alpha/180':>14} {'change':>9} {'s':>6}")
    for i, (M, S, g, oc, t) in enumerate(rows):
        rs = "-" if ring_settings is None else "M%d/S%d" % ring_settings[min(i, len(ring_settings) - 1)]
        print(f"{'M%d/S%d' % (M, S):>10} {rs:>9} {math.degrees(g):>14.9f} {oc:>14.9f} {oc - finest:>9.1e} {t:>6.1f}",
              flush=True)


def part_a() -> None:
    print("Part A: 6-ring, w/t = 8, gamma = 60 deg (paper Fig. bigonmodel(g): N_b alpha/180 ~ 1.74)")
    g = math.radians(60.0)
    print_rows(refine_at(6, 8.0, [g]))
    print(f"slope d(oc)/d gamma at 60 deg: {slope_per_deg(6, g, 8.0):.6f} per deg\n", flush=True)


def part_b(w_values) -> None:
    for w in w_values:
        g_paper, oc_paper = TABLE1_PAPER[w]
        print(f"Part B: Table 1, w/t = {w:g} (paper: gamma {g_paper:.2f} deg, N_b alpha/180 {oc_paper:.4f})")
        gammas = []
        for M, S in RING_SETTINGS:
            scene = ring(6, w, segments=M, steps=S)
            t0 = time.perf_counter()
            _, bp = three_loop_pitchfork(scene, w_over_t=w, window_deg=(g_paper - 3.0, g_paper + 3.0),
                                         options={"locate_tol": 1e-12})
            gammas.append(bp.params["gamma"])
            print(f"  ring M{M}/S{S}: branch point {math.degrees(bp.params['gamma']):.10f} deg "
                  f"(multiplicity {bp.multiplicity}), {time.perf_counter() - t0:.1f} s", flush=True)
        print_rows(refine_at(6, w, gammas), RING_SETTINGS)
        s = slope_per_deg(6, gammas[-1], w)
        at_paper = overcurvature(6, math.radians(g_paper), w)
        print(f"slope d(oc)/d gamma: {s:.6f} per deg; diagnostic, at the paper's {g_paper:.2f} deg: "
              f"{at_paper:.7f}\n", flush=True)


def part_c() -> None:
    print("Part C: 15-ring, w/t = 8, at 1+ = 43.5521199 deg (paper: N_b alpha/180 = 3.63 at its 43.4 deg)")
    g = math.radians(FIFTEEN_1PLUS_DEG)
    print_rows(refine_at(15, 8.0, [g]))
    diag = {d: overcurvature(15, math.radians(d), 8.0) for d in (43.4, FIFTEEN_GRAVITY_FOLD_DEG)}
    print(f"slope d(oc)/d gamma at 1+: {slope_per_deg(15, g, 8.0):.6f} per deg; diagnostic: "
          + ", ".join(f"at {d:g} deg {v:.7f}" for d, v in diag.items()) + "\n", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", choices=["all", "A", "B", "C"], default="all")
    ap.add_argument("--w", type=float, nargs="*", default=[8.0, 2.0, 1.75], help="Part B: the w/t values")
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.part in ("all", "A"):
        part_a()
    if args.part in ("all", "B"):
        part_b(args.w)
    if args.part in ("all", "C"):
        part_c()
    print(f"total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
