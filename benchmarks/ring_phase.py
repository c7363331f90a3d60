"""The 6-bigon ring's phase diagram (paper Figure bigonRing6setsPhase): loci in (gamma, w/t).

For each located fold or pitchfork of a named state at w/t = 8 (built by
rodnet.scenes.ring_states.build_state, traced over a window around the point
with detection), the point is followed in w/t by two-parameter continuation
(continuation.locus: the bordered fold / pitchfork system), both ways from
w/t = 8 within 1 <= w/t <= 20. A locus that turns back in w/t (a fold of the
locus) is followed through the turn by the arclength continuation.

Prints, per locus: the point at w/t = 8, its range in gamma and w/t, and gamma
where the locus crosses w/t = 20, 16, 12, 8, 4, 2, 1.5, 1 (linear interpolation
between locus points, every crossing); writes the curves to
benchmarks/results/ring6_phase.json (one entry per locus, written as each
finishes, so a partial run keeps what it has) and plots them into
benchmarks/results/ring6_phase.png.

The crossings are linear interpolations between locus points (the locus steps
are up to ds_max = 1 long, so away from w/t = 8 they are good to ~0.1 deg where
the curve bends; Table 1 in benchmarks/ring.py follows the three-loop point to
each w/t exactly instead).

Measured (this shared 2-core machine, load ~15, so slow): three-loop BP 0 locus
30 points, 344 s; IIIIIO fold 1, 376 points, 1590 s: down to w/t = 1.46 near
113 deg, then near (149 deg, w/t 1.56) the continuation steps back and forth and
finally retraces the same curve up to w/t = 20 (the duplicated crossings, e.g.
11.41/11.42 at w/t = 16, are that retrace, not a second locus); IOIIIO fold 2,
207 points, 382 s, w/t 1.06..20; IIOIIO fold, 60 points, 196 s, w/t 1..20;
IOIOIO fold, 156 points, 270 s, w/t 1.06..20. The pitchfork loci (IOOIOO,
IOIOOI, IIIIIO's two) and the IIIIIO_1 fold are not computed: the run ended
without a message during the IOOIOO pitchfork locus (after ~35 min; killed, cause unknown).

Run:  python benchmarks/ring_phase.py [--only NAME ...] [--plot-only]
      (each locus takes 5-25 minutes on this loaded 2-core machine)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

import continuation as C
from rodnet.scenes.ring import ring
from rodnet.scenes.ring_states import build_state
from rodnet.study import DEFAULT_OPTIONS

RESULTS = os.path.join(os.path.dirname(__file__), "results")
JSON = os.path.join(RESULTS, "ring6_phase.json")
PNG = os.path.join(RESULTS, "ring6_phase.png")

# name: (state, build gamma deg, trace window deg, kind, which one in the window, paper value at w/t = 8)
POINTS = {
    "three-loop BP 0": ("three-loop", 40.0, (40.0, 56.0), "bp", 0, 48.46),
    "IIIIIO fold 1": ("IIIIIO", 60.0, (10.0, 60.0), "fold", 0, 16.00),
    "IIIIIO BP (sub)": ("IIIIIO", 95.0, (95.0, 130.0), "bp", 0, 98.78),
    "IIIIIO BP (super)": ("IIIIIO", 95.0, (95.0, 130.0), "bp", 1, 124.16),
    "IIIIIO_1 fold": ("IIIIIO_1", 110.0, (95.0, 110.0), "fold", 0, 98.21),
    "IOIIIO fold 2": ("IOIIIO", 60.0, (5.0, 60.0), "fold", 0, 22.73),
    "ISIIIO fold 3": ("ISIIIO", 70.0, (40.0, 70.0), "fold", 0, 53.11),
    "IIOIIO fold": ("IIOIIO", 60.0, (5.0, 60.0), "fold", 0, 13.35),
    "IOIOIO fold": ("IOIOIO", 60.0, (5.0, 60.0), "fold", 0, 18.07),
    "IOIOOI BP": ("IOIOOI", 120.0, (90.0, 120.0), "bp", 0, 104.4),
    "IOOIOO BP": ("IOOIOO", 60.0, (20.0, 60.0), "bp", 0, 33.8),
}
W_ROWS = (20.0, 16.0, 12.0, 8.0, 4.0, 2.0, 1.5, 1.0)
LOCUS_OPTS = dict(ds=0.1, ds_max=1.0, tol=1e-11, max_points=400)


def locate(name):
    """(branch, special point) of ``POINTS[name]`` at w/t = 8."""
    state, g_deg, (lo, hi), kind, which, _ = POINTS[name]
    scene = ring(6, 8.0)
    g = math.radians(g_deg)
    u = build_state(6, state, g, w_over_t=8.0)
    direction = -1 if g_deg >= hi else 1
    branch = C.trace(scene.problem, u, "gamma", params={"gamma": g, "w_over_t": 8.0},
                     bounds=(math.radians(lo), math.radians(hi)), direction=direction, name=state,
                     **{**DEFAULT_OPTIONS, "max_points": 600, "locate_tol": 1e-10})
    sps = branch.specials(kind)
    if not sps:
        raise C.ContinuationError(f"{name}: no {kind} of {state} in {lo}..{hi} deg")
    return branch, sps[which]


def crossings(gamma, w, value):
    out = []
    for i in range(1, len(w)):
        a, b = w[i - 1] - value, w[i] - value
        if a == 0.0:
            out.append(gamma[i - 1])
        elif a * b < 0:
            t = a / (a - b)
            out.append(gamma[i - 1] + t * (gamma[i] - gamma[i - 1]))
    for end in (0, -1):  # a locus ending exactly on a bound
        if len(w) and abs(w[end] - value) <= 1e-9 * value:
            out.append(gamma[end])
    return sorted(set(round(g, 12) for g in out))


def run(names):
    os.makedirs(RESULTS, exist_ok=True)
    store = json.load(open(JSON)) if os.path.exists(JSON) else {}
    for name in names:
        t0 = time.perf_counter()
        try:
            branch, sp = locate(name)
        except (C.ContinuationError, ValueError) as error:
            print(f"{name}: not located ({error})", flush=True)
            continue
        t_loc = time.perf_counter() - t0
        halves = []
        for direction in (-1, 1):
            try:
                halves.append(C.locus(branch, sp.label, "w_over_t", bounds=(1.0, 20.0), direction=direction,
                                      **LOCUS_OPTS))
            except C.ContinuationError as error:
                print(f"  {name}: locus half {direction:+d} failed: {error}", flush=True)
        g, w = [], []
        for k, h in enumerate(halves):  # the -1 half reversed, then the +1 half
            gg, ww = list(np.degrees(h.params["gamma"])), list(h.params["w_over_t"])
            if k == 0 and len(halves) == 2:
                gg, ww = gg[::-1], ww[::-1]
            g += gg
            w += ww
        store[name] = {"gamma_deg": g, "w_over_t": w, "kind": sp.kind, "multiplicity": sp.multiplicity,
                       "at_8_deg": math.degrees(sp.params["gamma"]), "paper_deg": POINTS[name][5],
                       "status": [h.status for h in halves], "seconds": time.perf_counter() - t0,
                       "locate_seconds": t_loc}
        json.dump(store, open(JSON, "w"), indent=1)
        print(f"{name}: {sp.kind} at {math.degrees(sp.params['gamma']):.4f} deg (paper {POINTS[name][5]}), "
              f"locus {len(g)} points, w/t {min(w):.3g}..{max(w):.3g}, {time.perf_counter() - t0:.0f} s "
              f"(locate {t_loc:.0f} s)", flush=True)
    return store


def table(store):
    print(f"\n{'locus':<20} {'at w/t=8':>9} {'paper':>7} " + " ".join(f"{'w/t=' + format(v, 'g'):>15}" for v in W_ROWS))
    for name, d in store.items():
        g, w = np.asarray(d["gamma_deg"]), np.asarray(d["w_over_t"])
        cells = []
        for v in W_ROWS:
            c = crossings(g, w, v)
            cells.append(",".join(f"{x:.2f}" for x in c) if c else "-")
        print(f"{name:<20} {d['at_8_deg']:>9.4f} {d['paper_deg']:>7} " + " ".join(f"{c:>15}" for c in cells))


def plot(store):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    for name, d in store.items():
        ax.plot(d["gamma_deg"], d["w_over_t"], label=name, lw=1.5, ls="-" if d["kind"] == "fold" else "--")
    ax.axhline(1.0, color="k", ls=":", lw=1)
    ax.set_xlim(0, 180)
    ax.set_ylim(0, 21)
    ax.set_xlabel("gamma (deg)")
    ax.set_ylabel("w/t")
    ax.set_title("6-bigon ring: loci of folds (solid) and pitchforks (dashed)")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(PNG, dpi=120)
    print(f"plot -> {PNG}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="*", default=None, help=f"loci to compute, of: {', '.join(POINTS)}")
    ap.add_argument("--plot-only", action="store_true", help="table and plot of the stored loci")
    args = ap.parse_args()
    if args.only:
        bad = [n for n in args.only if n not in POINTS]
        if bad:
            ap.error(f"unknown loci {bad}; known: {', '.join(POINTS)}")
    store = json.load(open(JSON)) if args.plot_only and os.path.exists(JSON) else run(args.only or list(POINTS))
    table(store)
    plot(store)


if __name__ == "__main__":
    main()
