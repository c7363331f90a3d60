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

What kind "bp" solves (continuation.locus): with b, c the left and right null
vectors of F_u at the w/t = 8 point (kept fixed), F(u, gamma) + delta b = 0,
g(u, gamma) = 0 (g the Schur complement of the bordered [[F_u, b], [c^T, 0]]) and
c^T (u - u_0) = 0, unknowns (u, delta, gamma), continued in w/t. On a symmetric
branch with antisymmetric b, c its solutions have delta = 0, and F_u is singular
with a kernel not orthogonal to c -- a symmetric fold (kernel in the symmetric
subspace, orthogonal to c) does not solve it, so the locus is the pitchfork's,
not a nearby fold's. |delta| is the equilibrium residual |F| (|b| = 1): the
script records it (and, for a double point, g_split = |G - g I|) at every locus
point, and the table, the crossings and the plot use only the run of points
around w/t = 8 where both stay below PITCHFORK_TOL = 1e-8; the rest is drawn
thin and dotted and kept in the JSON.

Run:  python benchmarks/ring_phase.py [--only NAME ...] [--plot-only] [--check NAME --rows I ...]
      (each locus takes minutes, compilation included)

Measured loci, run by run, with the dates and commands: docs/findings/ring-phase.md.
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
    # IOOIOO's pitchfork 33.8 is a cluster of branch points within 0.03 deg (docs/findings/ring-phase.md); the
    # locus of its simple member 0.003 deg below the double point, checked by fixed-w/t traces
    "IOOIOO BP (simple)": ("IOOIOO", 60.0, (20.0, 60.0), "bp", 1, 33.8),
    # T2: its fold 6 on the mirror pair; pitchfork 5 on planar IIIIOO (T2 above it)
    "T2 fold 6": ("T2", 60.0, (5.0, 60.0), "fold", 0, 10.8),
    "T2 BP 5": ("IIIIOO", 75.0, (75.0, 81.0), "bp", 0, 77.9),
    # T3: pitchfork 6 on the C2-symmetric branch; pitchfork 7 on planar IIIOOO (T3 above it)
    "T3 BP 6": ("T3", 30.0, (30.0, 50.0), "bp", 0, 46.6),
    "T3 BP 7": ("IIIOOO", 80.0, (80.0, 86.0), "bp", 0, 83.1),
}
W_ROWS = (20.0, 16.0, 12.0, 8.0, 4.0, 2.0, 1.5, 1.0)
LOCUS_OPTS = dict(ds=0.1, ds_max=1.0, tol=1e-11, max_points=400)

PITCHFORK_TOL = 1e-8
"""A pitchfork locus point is one while ``|delta| <= PITCHFORK_TOL`` and (double points)
``g_split <= PITCHFORK_TOL``. The pitchfork system solves ``F + delta b = 0`` with ``|b| = 1``,
so ``|delta|`` is the residual ``|F|`` of the equilibrium there: on a symmetric branch with
antisymmetric borders ``b, c`` it is zero to rounding, and the corrector works to
``tol = 1e-11``. A growing ``delta`` means the borders are not those of the pitchfork (e.g. an
SVD mixing nearly equal singular vectors of different symmetry) and the curve solved is no
longer a locus of singular equilibria; ``g_split`` likewise measures how far the Schur block
of a double point is from ``g I`` (the two crossings are no longer held together)."""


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
        g, w, checks = [], [], {"delta": [], "g_split": []}
        for k, h in enumerate(halves):  # the -1 half reversed, then the +1 half
            order = slice(None, None, -1) if k == 0 and len(halves) == 2 else slice(None)
            g += list(np.degrees(h.params["gamma"]))[order]
            w += list(h.params["w_over_t"])[order]
            for m in checks:
                if m in h.measures:
                    checks[m] += list(h.measures[m])[order]
        entry = {"gamma_deg": g, "w_over_t": w, "kind": sp.kind, "multiplicity": sp.multiplicity,
                 "at_8_deg": math.degrees(sp.params["gamma"]), "paper_deg": POINTS[name][5],
                 "status": [h.status for h in halves], "seconds": time.perf_counter() - t0,
                 "locate_seconds": t_loc}
        entry.update({m: v for m, v in checks.items() if len(v) == len(g)})
        store[name] = entry
        json.dump(store, open(JSON, "w"), indent=1)
        lo, hi = trusted_span(entry)
        print(f"{name}: {sp.kind} (multiplicity {sp.multiplicity}) at {math.degrees(sp.params['gamma']):.4f} deg "
              f"(paper {POINTS[name][5]}), locus {len(g)} points, w/t {min(w):.3g}..{max(w):.3g}, "
              f"{trust_note(entry, lo, hi)}, {time.perf_counter() - t0:.0f} s (locate {t_loc:.0f} s)", flush=True)
    return store


CHECK_TOL_DEG = 0.01
"""A checked locus row (:func:`check`) agrees with its fixed-w/t trace when the nearest
branch point located there is within this many degrees of it."""


def agreeing_checks(d) -> list[dict]:
    """The recorded fixed-w/t checks (:func:`check`) of a stored locus that agree with it to
    :data:`CHECK_TOL_DEG`."""
    return [c for c in d.get("checks", []) if c.get("diff_deg") is not None and abs(c["diff_deg"]) <= CHECK_TOL_DEG]


def pitchfork_tol(d) -> float:
    """The ``|delta|`` up to which a stored pitchfork locus is trusted.

    :data:`PITCHFORK_TOL`, or, where independent fixed-w/t checks (:func:`check`) were
    recorded, the largest ``|delta|`` of a checked row that agreed to :data:`CHECK_TOL_DEG`
    (below ``1e-5``): a row with a larger residual than any checked one is not trusted.
    """
    return max([PITCHFORK_TOL] + [abs(c["delta"]) for c in agreeing_checks(d) if abs(c["delta"]) < 1e-5])


def trusted_span(d) -> tuple[int, int]:
    """``(lo, hi)``: the points ``lo..hi-1`` of a stored locus that are still the singular point.

    Folds (and loci stored without the measures) are kept whole. For a pitchfork, the run
    of points around the start at w/t = 8 where ``|delta|`` (and ``g_split``) stay below
    :func:`pitchfork_tol`.
    """
    n = len(d["w_over_t"])
    if d["kind"] != "bp" or "delta" not in d:
        return 0, n
    bad = np.abs(np.asarray(d["delta"])) > pitchfork_tol(d)
    if "g_split" in d:
        bad |= np.asarray(d["g_split"]) > PITCHFORK_TOL
    w = np.asarray(d["w_over_t"])
    start = int(np.argmin(np.abs(w - 8.0) + np.where(bad, np.inf, 0.0))) if not bad.all() else 0
    if bad[start]:
        return start, start
    lo, hi = start, start + 1
    while lo > 0 and not bad[lo - 1]:
        lo -= 1
    while hi < n and not bad[hi]:
        hi += 1
    return lo, hi


def trust_note(d, lo, hi) -> str:
    if d["kind"] != "bp":
        return "a fold locus"
    if "delta" not in d:
        return "pitchfork checks not recorded"
    w = np.asarray(d["w_over_t"])
    dmax = float(np.max(np.abs(d["delta"])))
    note = f"max|delta| {dmax:.1e}"
    if "g_split" in d:
        note += f", max g_split {float(np.max(d['g_split'])):.1e}"
    tol = pitchfork_tol(d)
    if "checks" in d:
        note += f", {len(agreeing_checks(d))}/{len(d['checks'])} fixed-w/t checks agree to {CHECK_TOL_DEG:g} deg"
    if hi - lo == len(w):
        return note + f" (a pitchfork throughout, tol {tol:.2g})"
    if hi <= lo:
        return note + " (not a pitchfork even at the start)"
    return note + (f"; a pitchfork (|delta|, g_split <= {tol:.2g}) only for points {lo}..{hi - 1}, "
                   f"w/t {w[lo:hi].min():.3g}..{w[lo:hi].max():.3g}")


def check(name, rows, *, gamma_hi_deg: float = 170.0, window_deg: float = 40.0):
    """Independent check of stored locus rows: the branch point of a fixed-w/t trace.

    The state of ``POINTS[name]`` is built at w/t = 8, continued in gamma to
    ``max(gamma_hi_deg, row + 3)`` (at most 179.9 deg) and in w/t (no detection) down to
    each row's w/t; there it is traced down in gamma over ``window_deg`` below the row
    with detection (``locate_tol`` 1e-10). A fixed-w/t trace can fold before the
    locus and come back up through it, hence the wide window. Records, per row, the
    branch point nearest to the locus, its distance ``diff_deg`` and every branch point
    within 0.05 deg (the cluster) in ``store[name]["checks"]``.
    """
    from continuation.newton import newton

    from rodnet.studies.fifteen import continue_to

    store = json.load(open(JSON))
    d = store[name]
    state, g_build = POINTS[name][0], math.radians(POINTS[name][1])
    scene = ring(6, 8.0)
    P = scene.problem
    u8 = build_state(6, state, g_build, w_over_t=8.0)
    done = {c["row"]: c for c in d.get("checks", [])}
    at_w8 = {}  # the state at w/t = 8 continued to each starting gamma, once per gamma
    for row in rows:
        t0 = time.perf_counter()
        g_row, w_row = float(d["gamma_deg"][row]), float(d["w_over_t"][row])
        g_hi = math.radians(min(179.9, max(gamma_hi_deg, g_row + 3.0)))
        if g_hi not in at_w8:
            at_w8[g_hi] = continue_to(scene, u8, g_build, g_hi)
        u = at_w8[g_hi]
        bw = C.trace(P, u, "w_over_t", params={"w_over_t": 8.0, "gamma": g_hi}, bounds=tuple(sorted((w_row, 8.0))),
                     direction=-1 if w_row < 8.0 else 1, name="w/t",
                     **{**DEFAULT_OPTIONS, "detect_bps": False, "max_points": 400})
        end = bw.point(len(bw) - 1)
        entry = {"row": row, "w_over_t": w_row, "locus_deg": g_row, "delta": float(d["delta"][row]),
                 "diff_deg": None, "cluster_deg": []}
        if abs(end.params["w_over_t"] - w_row) > 1e-9:
            entry["note"] = f"w/t continuation stopped at {end.params['w_over_t']:.4f} ({bw.status})"
        else:
            r = newton(P, end.u, P.param_values({"w_over_t": w_row, "gamma": g_hi}), tol=1e-12, max_iter=40)
            lo = math.radians(max(2.0, g_row - window_deg))
            b = C.trace(P, np.asarray(r.u), "gamma", params={"w_over_t": w_row, "gamma": g_hi}, bounds=(lo, g_hi),
                        direction=-1, name=f"{state} w/t {w_row:.4f}",
                        **{**DEFAULT_OPTIONS, "max_points": 600, "locate_tol": 1e-10})
            bps = [math.degrees(s.params["gamma"]) for s in b.specials("bp")]
            if bps:
                near = min(bps, key=lambda x: abs(x - g_row))
                entry.update(trace_deg=near, diff_deg=near - g_row,
                             cluster_deg=sorted(x for x in bps if abs(x - g_row) <= 0.05))
        entry["seconds"] = time.perf_counter() - t0
        done[row] = entry
        d["checks"] = [done[k] for k in sorted(done)]
        json.dump(store, open(JSON, "w"), indent=1)
        print(f"{name} row {row}: w/t {w_row:.4f}, locus {g_row:.5f} deg, |delta| {abs(entry['delta']):.1e}; "
              + (f"fixed-w/t branch point {entry['trace_deg']:.5f} (diff {entry['diff_deg']:+.1e} deg), cluster "
                 f"{[round(x, 5) for x in entry['cluster_deg']]}" if entry["diff_deg"] is not None
                 else entry.get("note", "no branch point")) + f", {entry['seconds']:.0f} s", flush=True)
    return store


def table(store):
    print("\ncrossings of the trusted part of each locus (pitchforks: where |delta|, g_split <= "
          f"{PITCHFORK_TOL:g} or the largest checked |delta|, see trusted_span)")
    print(f"{'locus':<20} {'at w/t=8':>9} {'paper':>7} " + " ".join(f"{'w/t=' + format(v, 'g'):>15}" for v in W_ROWS)
          + "  trusted w/t range")
    for name, d in store.items():
        lo, hi = trusted_span(d)
        g, w = np.asarray(d["gamma_deg"])[lo:hi], np.asarray(d["w_over_t"])[lo:hi]
        cells = []
        for v in W_ROWS:
            c = crossings(g, w, v)
            cells.append(",".join(f"{x:.2f}" for x in c) if c else "-")
        span = f"{w.min():.3g}..{w.max():.3g}" if len(w) else "none"
        print(f"{name:<20} {d['at_8_deg']:>9.4f} {d['paper_deg']:>7} " + " ".join(f"{c:>15}" for c in cells)
              + f"  {span} ({trust_note(d, lo, hi)})")


def plot(store):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    ax.set_prop_cycle(color=plt.cm.tab20.colors)  # more loci than the default 10 colours
    for name, d in store.items():
        lo, hi = trusted_span(d)
        line, = ax.plot(d["gamma_deg"][lo:hi], d["w_over_t"][lo:hi], label=name, lw=1.5,
                        ls="-" if d["kind"] == "fold" else "--")
        if hi - lo < len(d["w_over_t"]):  # where the pitchfork system no longer solves a pitchfork
            for a, b in ((0, lo + 1), (hi - 1, len(d["w_over_t"]))):
                if b - a > 1:
                    ax.plot(d["gamma_deg"][a:b], d["w_over_t"][a:b], color=line.get_color(), lw=0.5, ls=":")
    ax.axhline(1.0, color="k", ls=":", lw=1)
    ax.set_xlim(0, 180)
    ax.set_ylim(0, 21)
    ax.set_xlabel("gamma (deg)")
    ax.set_ylabel("w/t")
    ax.set_title("6-bigon ring: loci of folds (solid) and pitchforks (dashed)\n"
                 "thin dotted: the pitchfork system past where it still solves a pitchfork", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(PNG, dpi=120)
    print(f"plot -> {PNG}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="*", default=None, help=f"loci to compute, of: {', '.join(POINTS)}")
    ap.add_argument("--plot-only", action="store_true", help="table and plot of the stored loci")
    ap.add_argument("--check", metavar="NAME", help="check stored rows of the locus NAME by fixed-w/t traces")
    ap.add_argument("--rows", nargs="*", type=int, default=[], help="the rows to check (with --check)")
    args = ap.parse_args()
    for n in (args.only or []) + ([args.check] if args.check else []):
        if n not in POINTS:
            ap.error(f"unknown locus {n!r}; known: {', '.join(POINTS)}")
    if args.check:
        if not os.path.exists(JSON) or args.check not in json.load(open(JSON)):
            ap.error(f"no stored locus {args.check!r} in {JSON}: run --only {args.check!r} first")
        store = check(args.check, args.rows)
    elif args.plot_only and os.path.exists(JSON):
        store = json.load(open(JSON))
    else:
        store = run(args.only or list(POINTS))
    table(store)
    plot(store)


if __name__ == "__main__":
    main()
