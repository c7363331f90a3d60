"""The 6-bigon ring, w/t = 8 (paper section 7): the three-loop pitchfork "0" and Table 1.

Table A -- refinement of the three-loop branch point at w/t = 8 (paper: 48.46 deg).
For shooting settings (segments per strip M, Dopri8 steps per segment) it
prints gamma at the branch point located by continuation (trace 40 -> 56 deg,
locate_tol 1e-12), its multiplicity, the change against the finest setting,
and the time of the trace (compile included in the first setting only when the
cache is cold). An independent check needs no continuation at all: the
three-loop state u*(gamma) is exact (every strip a great semicircle), so the
branch point is where the real part of the eigenvalue of F_u(u*(gamma))
nearest zero changes sign; it is found by bisection on dense eigenvalues (numpy), to 1e-12
rad, and printed beside.

Table B -- Table 1 of the paper: the branch point followed in w/t by
two-parameter continuation (a double branch point: the two-vector bordered
locus), with the critical overcurvature N_b alpha / 180 from the isolated
bigon at the same gamma and w/t; the paper's values beside ours.

Table C -- stability of the three-loop state on both sides of the branch point:
the index of the second variation (rodnet.stability) at 44 and 53 deg, its
lowest eigenvalues, and the cost of one evaluation for the 6-ring (first call
with compilation, then the median of 3).

Table D -- the named states of the 6-ring (rodnet.scenes.ring_states.build_state):
time to build each at its build angle (compilation included for the first
state of each problem structure; the persistent JAX cache makes a second run
cheaper), then time to trace it over its range with fold/branch-point detection
at the default accuracy (segments 2, 8 steps), the special points found, and
the paper's values. States that cannot be built yet are listed as such.

Table E -- refinement of the ISIIIO fold (paper 53.11 deg) and the IIIIIO_1,2
fold (paper 98.21 deg): the fold located for (segments, steps) = (2, 8), (4, 16),
the state carried to the finer setting by Shooting.resample and traced again.

Table F -- T3's C2-symmetric branch traced from 0.5 to -0.5 deg at (M, steps) = (2, 8) and
(4, 16) (the paper: T3 "gains stability through a fold 7 at 0.0017 deg"): whether it folds, the
sign of d gamma / ds, epsilon and the index near gamma = 0.

Run:  python benchmarks/ring.py [--quick]
      (--quick: two settings and three rows; --part A|B|C|D|E|F: one table)

Measured values and run times, with dates and commands: docs/findings/ring.md.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from continuation.problem import as_param_dict
from rodnet.scenes.ring import ring
from rodnet.studies.ring import TABLE1_PAPER, TABLE1_W_OVER_T, three_loop_pitchfork, three_loop_table

FULL = [(1, 8), (2, 8), (2, 16), (4, 16)]
QUICK = [(2, 8), (4, 16)]


def eigen_crossing(scene, lo_deg=47.0, hi_deg=50.0, tol=1e-12):
    """gamma (rad) where Re of the eigenvalue of F_u(u*(gamma)) nearest zero changes sign (bisection)."""
    import jax

    P = scene.problem
    jac = jax.jit(P.jacobian)

    def f(g):
        J = np.asarray(jac(scene.start(g, "three-loop"), as_param_dict(P.param_values({"gamma": g}))))
        lam = np.linalg.eigvals(J)
        # the pair crossing at the double point may be complex: the real part of the
        # eigenvalue nearest zero changes sign there
        return lam[np.argmin(np.abs(lam))].real

    a, b = math.radians(lo_deg), math.radians(hi_deg)
    fa = f(a)
    while b - a > tol:
        m = 0.5 * (a + b)
        fm = f(m)
        if (fm > 0) == (fa > 0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)



def table_f():
    """T3's C2-symmetric branch traced through gamma = 0 at two resolutions (paper: fold 7 at 0.0017 deg)."""
    import continuation as C
    from rodnet.scenes.ring_states import build_state
    from rodnet.stability import stability
    from rodnet.studies.ring_stability import RING_ELEMENTS
    from rodnet.study import DEFAULT_OPTIONS

    print("Table F: T3's C2 branch from 0.5 to -0.5 deg (paper: fold 7 at 0.0017 deg, the stable end of T3)")
    print(f"{'M':>3} {'steps':>5} {'pts':>4} {'folds':>5} {'min dgamma/ds':>14} {'eps at ~0':>12} {'index':>5} "
          f"{'lowest eig':>11} {'trace s':>8}  branch points (deg)   (lowest eig: Richardson-extrapolated, (32, 64) elements)")
    coarse = ring(6, 8.0)
    g = math.radians(0.5)
    u = build_state(6, "T3", g, w_over_t=8.0)
    p = as_param_dict(coarse.problem.param_values({"gamma": g}))
    for M, steps in ((2, 8), (4, 16)):
        scene = ring(6, 8.0, segments=M, steps=steps)
        v = u if (M, steps) == (2, 8) else np.asarray(coarse.shooting.resample(u, p, scene.shooting))
        t0 = time.perf_counter()
        b = C.trace(scene.problem, v, "gamma", params={"gamma": g, "w_over_t": 8.0},
                    bounds=(math.radians(-0.5), g), direction=-1, name="T3",
                    **{**DEFAULT_OPTIONS, "max_points": 200, "locate_tol": 1e-12})
        t = time.perf_counter() - t0
        # traced downwards: dgamma/ds < 0 at every point means no fold on the way
        slope = max(float(b.point(i).tangent[-1]) for i in range(len(b)))
        i0 = int(np.argmin(np.abs(b.params["gamma"])))
        pt = b.point(i0)
        r = stability(scene, pt.u, pt.params, elements=RING_ELEMENTS)
        # the index counts the Richardson-extrapolated eigenvalues (the raw ones carry O(h^2) error)
        lowest = r.extrapolated if r.extrapolated is not None else r.eigenvalues
        bps = ", ".join(f"{math.degrees(sp.params['gamma']):.3e} (x{sp.multiplicity})" for sp in b.specials("bp"))
        print(f"{M:>3} {steps:>5} {len(b):>4} {len(b.specials('fold')):>5} {-slope:>14.3e} "
              f"{float(b.measures['epsilon'][i0]):>12.7f} {r.index:>5d} {float(np.asarray(lowest)[0]):>11.4e} "
              f"{t:>8.1f}  {bps or 'none'}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--part", choices=["all", "A", "B", "C", "D", "E", "F"], default="all", help="one table only")
    ap.add_argument("--states", nargs="*", default=None, help="Table D: only these states")
    args = ap.parse_args()
    settings = QUICK if args.quick else FULL
    if args.part in ("all", "A"):
        table_a(settings)
    if args.part in ("all", "B"):
        table_b(args.quick)
    if args.part in ("all", "C"):
        table_c()
    if args.part in ("all", "D"):
        table_d(args.states)
    if args.part in ("all", "E"):
        table_e()
    if args.part in ("all", "F"):
        table_f()


def table_a(settings):
    print("Table A: three-loop branch point '0' of the 6-bigon ring, w/t = 8 (paper 48.46 deg)")
    print(f"{'M':>3} {'steps':>5} {'n':>5} {'gamma(BP) deg':>16} {'mult':>4} {'change':>10} "
          f"{'eig-bisection deg':>18} {'trace s':>8}")
    rows = []
    for M, steps in settings:
        scene = ring(6, 8.0, segments=M, steps=steps)
        t0 = time.perf_counter()
        _, bp = three_loop_pitchfork(scene, options={"locate_tol": 1e-12})
        t = time.perf_counter() - t0
        g_eig = eigen_crossing(scene)
        rows.append((M, steps, scene.problem.n_unknowns, bp.params["gamma"], bp.multiplicity, g_eig, t))
    finest = rows[-1][3]
    for M, steps, n, g, mult, g_eig, t in rows:
        print(f"{M:>3} {steps:>5} {n:>5} {math.degrees(g):>16.10f} {mult:>4} "
              f"{math.degrees(g - finest):>10.1e} {math.degrees(g_eig):>18.10f} {t:>8.1f}")
    spread = max(abs(r[3] - finest) for r in rows)
    print(f"spread over settings {math.degrees(spread):.1e} deg: the branch point is at "
          f"{math.degrees(finest):.4f} deg; the paper's 48.46 is off in its last digit.\n")



def table_b(quick):
    w_values = (12.0, 8.0, 4.0) if quick else TABLE1_W_OVER_T
    print("Table B: Table 1, three-loop branch point followed in w/t (default setting M = 2, 8 steps)")
    t0 = time.perf_counter()
    table = three_loop_table(w_values, log=lambda m: print("  " + m))
    print(f"{'w/t':>6} {'gamma deg':>12} {'paper':>7} {'overcurv.':>10} {'paper':>7}")
    for r in table:
        pg, po = TABLE1_PAPER[r["w_over_t"]]
        print(f"{r['w_over_t']:>6g} {r['gamma_deg']:>12.6f} {pg:>7.2f} {r['overcurvature']:>10.4f} {po:>7.4f}")
    print(f"Table B total {time.perf_counter() - t0:.1f} s (compilation included)\n")


def table_c():
    import statistics

    import rodnet

    print("Table C: stability of the three-loop state, w/t = 8 (paper: stable from 48.46 deg)")
    scene = ring(6, 8.0)
    print(f"{'gamma deg':>9} {'index':>5} {'lowest eigenvalues':>40} {'first s':>8} {'warm s':>7}")
    for g_deg in (44.0, 53.0):
        g = math.radians(g_deg)
        point = (scene.start(g, "three-loop"), {"gamma": g, "w_over_t": 8.0})
        t0 = time.perf_counter()
        r = rodnet.stability(scene, point)
        first = time.perf_counter() - t0
        warm = []
        for _ in range(3):
            t0 = time.perf_counter()
            rodnet.stability(scene, point)
            warm.append(time.perf_counter() - t0)
        lows = " ".join(f"{v:+.5f}" for v in np.asarray(r.eigenvalues)[:4])
        print(f"{g_deg:>9.1f} {r.index:>5d} {lows:>40} {first:>8.1f} {statistics.median(warm):>7.2f}")


# state: (build gamma deg, trace range deg, direction, paper's points in that range)
STATE_RUNS = {
    "IIIIII": (2.0, (2.0, 180.0), 1, "none"),
    "three-loop": (40.0, (40.0, 180.0), 1, "BP 48.46"),
    "IIIIIO": (60.0, (10.0, 60.0), -1, "fold 16.00"),
    "IIIIIO_1": (110.0, (95.0, 110.0), -1, "fold 98.21"),
    "IIIIIO_2": (110.0, (95.0, 110.0), -1, "fold 98.21"),
    "IOIIIO": (60.0, (5.0, 60.0), -1, "fold 22.73"),
    "ISIIIO": (60.0, (40.0, 60.0), -1, "fold 53.11"),
    "IIOIIO": (60.0, (5.0, 60.0), -1, "fold 13.35"),
    "IOIOIO": (60.0, (5.0, 60.0), -1, "fold 18.07"),
    "IOIOOI": (120.0, (90.0, 120.0), -1, "BP 104.4"),
    "IOOIOO": (60.0, (20.0, 60.0), -1, "BP 33.8"),
    "T2": (60.0, (5.0, 60.0), -1, "fold 10.8"),
    "T2 up": (60.0, (60.0, 90.0), 1, "BP 77.9"),
    "T3": (30.0, (-1.0, 30.0), -1, "fold 0.0017"),
    "T3 up": (30.0, (30.0, 50.0), 1, "BP 46.6"),
    "T3 pair up": (60.0, (60.0, 90.0), 1, "BP 83.1"),
}
"""Rows of Table D: ``(build gamma deg, trace range deg, direction, the paper's points there)``; a
row label's first word is the state built (``"T3 pair up"``: ``T3`` at 60 deg, on its pair)."""


def table_d(states=None):
    import continuation as C
    from rodnet.scenes.ring_states import build_state
    from rodnet.study import DEFAULT_OPTIONS

    print("Table D: named states of the 6-bigon ring, w/t = 8, default accuracy (M = 2, 8 steps)")
    width = max(11, *(len(k) for k in STATE_RUNS))
    print(f"{'state':<{width}} {'build at':>8} {'build s':>8} {'trace':>13} {'trace s':>8} {'pts':>4}  found / paper")
    scene = ring(6, 8.0)
    for name in states or STATE_RUNS:
        g_deg, (lo, hi), direction, paper = STATE_RUNS[name]
        g = math.radians(g_deg)
        t0 = time.perf_counter()
        try:
            u = build_state(6, name.split()[0], g, w_over_t=8.0)
        except (ValueError, C.ContinuationError) as error:
            print(f"{name:<{width}} {g_deg:>8.1f} {'-':>8}  not built: {error}", flush=True)
            continue
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        b = C.trace(scene.problem, u, "gamma", params={"gamma": g, "w_over_t": 8.0},
                    bounds=(math.radians(lo), math.radians(hi)), direction=direction, name=name,
                    **{**DEFAULT_OPTIONS, "max_points": 600})
        t_trace = time.perf_counter() - t0
        found = ", ".join(f"{s.kind} {math.degrees(s.params['gamma']):.4f}" for s in b.specials()
                          if s.kind in ("fold", "bp")) or "none"
        print(f"{name:<{width}} {g_deg:>8.1f} {t_build:>8.1f} {lo:>5.0f}-{hi:<5.0f}deg {t_trace:>8.1f} {len(b):>4}  "
              f"{found} / {paper}", flush=True)


def table_e():
    import continuation as C
    from rodnet.scenes.ring_states import build_state
    from rodnet.study import DEFAULT_OPTIONS

    print("Table E: refinement of the ISIIIO fold (paper 53.11 deg), the IIIIIO_1,2 fold (paper 98.21 deg) "
          "and T2's fold 6 (paper 10.8 deg)")
    print(f"{'state':<9} {'M':>3} {'steps':>5} {'fold deg':>14} {'change':>9} {'trace s':>8}")
    coarse = ring(6, 8.0)
    for name, g_deg, lo_deg in (("ISIIIO", 60.0, 45.0), ("IIIIIO_1", 110.0, 95.0), ("T2", 12.0, 5.0)):
        g = math.radians(g_deg)
        u = build_state(6, name, g, w_over_t=8.0)
        p = as_param_dict(coarse.problem.param_values({"gamma": g}))
        rows = []
        for M, steps in ((2, 8), (4, 16)):
            scene = ring(6, 8.0, segments=M, steps=steps)
            v = u if (M, steps) == (2, 8) else np.asarray(coarse.shooting.resample(u, p, scene.shooting))
            t0 = time.perf_counter()
            b = C.trace(scene.problem, v, "gamma", params={"gamma": g, "w_over_t": 8.0},
                        bounds=(math.radians(lo_deg), g), direction=-1, name=name, detect_bps=False,
                        **{**DEFAULT_OPTIONS, "max_points": 400, "locate_tol": 1e-11})
            rows.append((M, steps, math.degrees(b.specials("fold")[0].params["gamma"]), time.perf_counter() - t0))
        for M, steps, fold, t in rows:
            print(f"{name:<9} {M:>3} {steps:>5} {fold:>14.7f} {fold - rows[-1][2]:>+9.1e} {t:>8.1f}", flush=True)


if __name__ == "__main__":
    main()
