"""Refinement and cost of the stability test (rodnet.stability).

Table A -- Euler's clamped--free column (w/t = 2): the load P l^2/EI_weak where
the lowest eigenvalue of the second variation vanishes (secant on the exact
straight states), against the elements per strip n: from the raw eigenvalues
at n and from the Richardson extrapolation of (n/2, n); the error against
pi^2/4 and its ratio to the previous row (4 for O(h^2), 16 for O(h^4)).

Table B -- planar bigon, w/t = 2, at gamma = 136.95 deg (between B4 = 136.92 and
B5 = 136.97): the 4th and 5th lowest eigenvalues and the index against n,
raw and extrapolated. The index must be 4 there.

Table C -- the planar bigon's branch points, located by bisection on the sign
of det F_u of the shooting Jacobian (to 1e-9 rad), against the zero of the
k-th lowest eigenvalue of the second variation (secant, extrapolated from
(n/2, n)) for n = 32, 64, 128: the index changes where the continuation finds
the branch point, to the printed difference.

Table D -- cost: compile time of the stability kernels (first call minus a warm
call) and the warm time of one evaluation at the default resolution (32, 64)
(median of 7), for the column (one strip), the bigon (two strips) and the 6-bigon
ring (twelve strips, five free rigid nodes; its exact three-loop state at 60 deg,
w/t = 8), with the size of the admissible space.

Run:  python benchmarks/stability.py [--quick] [--tables DABC]

Measured costs: docs/findings/stability-cost.md.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

os.environ.setdefault("RODNET_JAX_CACHE", "off")  # compile times are cold XLA compiles

import numpy as np  # noqa: E402

from rodnet.scenes import build_scene  # noqa: E402
from rodnet.stability import stability  # noqa: E402

DEG = math.pi / 180


def secant(f, x0, x1, tol=1e-11, iters=12):
    f0, f1 = f(x0), f(x1)
    for _ in range(iters):
        if f1 == f0:
            break
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
        x0, f0, x1, f1 = x1, f1, x2, f(x2)
        if abs(x1 - x0) < tol * max(1.0, abs(x1)):
            break
    return x1


def table_a(levels):
    scene = build_scene("column", ends="clamped-free", w_over_t=2.0)
    exact = math.pi**2 / 4
    print("Table A: clamped-free column, zero of the lowest eigenvalue (P l^2/EI, exact pi^2/4 = 2.4674011003)")
    print(f"{'n':>5} {'raw P_c':>16} {'error':>10} {'ratio':>6} {'extrap. P_c':>16} {'error':>10} {'ratio':>6}")
    prev_raw = prev_ext = None
    for n in levels:
        def raw(P, n=n):
            return float(stability(scene, scene.start(P), {"P": P}, elements=n, n_modes=1).eigenvalues[0])

        def ext(P, n=n):
            return float(stability(scene, scene.start(P), {"P": P}, elements=(n // 2, n), n_modes=1).extrapolated[0])

        pr = secant(raw, 0.98 * exact, 1.02 * exact)
        pe = secant(ext, 0.98 * exact, 1.02 * exact)
        er, ee = abs(pr - exact), abs(pe - exact)
        rr = f"{prev_raw / er:6.1f}" if prev_raw else "      "
        re_ = f"{prev_ext / ee:6.1f}" if prev_ext and ee > 0 else "      "
        print(f"{n:>5} {pr:16.10f} {er:10.2e} {rr} {pe:16.10f} {ee:10.2e} {re_}")
        prev_raw, prev_ext = er, ee
    print()


def table_b(levels):
    scene = build_scene("bigon", w_over_t=2.0)
    g = 136.95 * DEG
    u = scene.start(g)
    r = stability(scene, u, {"gamma": g}, elements=tuple(levels), n_modes=6)
    print("Table B: planar bigon w/t = 2 at gamma = 136.95 deg (between B4 and B5; index must be 4)")
    print(f"{'n':>5} {'omega_4 raw':>13} {'omega_5 raw':>13} {'index':>5} {'omega_4 ext':>13} {'omega_5 ext':>13} {'index':>5}")
    for j, (n, ev) in enumerate(r.refinement):
        line = f"{n:>5} {ev[3]:13.6f} {ev[4]:13.6f} {r.indices[j]:>5}"
        if j > 0:
            sub = stability(scene, u, {"gamma": g}, elements=(levels[j - 1], n), n_modes=6)
            line += f" {sub.extrapolated[3]:13.6f} {sub.extrapolated[4]:13.6f} {sub.index:>5}"
        print(line)
    print()


def _det_sign(scene, g):
    J = np.asarray(scene.jitted("jacobian")(scene.start(g), scene.params(gamma=g)))
    return np.linalg.slogdet(J)[0]


def _bisect(scene, lo, hi):
    s0 = _det_sign(scene, lo)
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _det_sign(scene, mid) == s0 else (lo, mid)
    return 0.5 * (lo + hi)


def table_c(levels):
    scene = build_scene("bigon", w_over_t=2.0)
    brackets = [(45.0, 46.0), (90.8, 91.4), (91.5, 92.0), (136.90, 136.94), (136.95, 136.99)]
    bps = [_bisect(scene, a * DEG, b * DEG) for a, b in brackets]
    print("Table C: planar bigon w/t = 2, branch points (det F_u sign change) vs zeros of the k-th eigenvalue")
    print(f"{'BP':>3} {'det F_u (deg)':>15} " + " ".join(f"{'n=' + str(n) + ' (deg)':>16} {'diff':>9}" for n in levels))
    for k, gb in enumerate(bps):
        cells = []
        for n in levels:
            def f(g, n=n, k=k):
                return float(stability(scene, scene.start(g), {"gamma": g}, elements=(n // 2, n),
                                       n_modes=k + 2).extrapolated[k])

            gz = secant(f, gb - 0.01 * DEG, gb + 0.01 * DEG)
            cells.append(f"{gz / DEG:16.8f} {abs(gz - gb) / DEG:9.1e}")
        print(f"B{k + 1:<2} {gb / DEG:15.8f} " + " ".join(cells))
    print()


def table_d(repeats):
    print("Table D: cost of one stability evaluation at elements (32, 64) (cold compile, warm median)")
    print(f"{'scene':<24} {'admissible dim':>14} {'compile s':>10} {'warm ms':>9}")
    for label, name, kw, pname, value in (
        ("column clamped-free", "column", dict(ends="clamped-free"), "P", 1.0),
        ("bigon w/t=2", "bigon", dict(w_over_t=2.0), "gamma", 100 * DEG),
        ("6-ring three-loop w/t=8", "ring", dict(n=6, w_over_t=8.0), "gamma", 60 * DEG),
    ):
        if name == "ring":
            from rodnet.scenes.ring import ring

            scene = ring(**kw)
            u = scene.start(value, state="three-loop")
        else:
            scene = build_scene(name, **kw)
            u = scene.start(value)
        scene.jitted("sample")(u, scene.params(**{pname: value}), np.linspace(0, 1, 33))  # not part of the test
        t0 = time.perf_counter()
        r = stability(scene, u, {pname: value})
        first = time.perf_counter() - t0
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            stability(scene, u, {pname: value})
            times.append(time.perf_counter() - t0)
        warm = statistics.median(times)
        print(f"{label:<24} {r.null_dim:>14} {first - warm:10.2f} {1e3 * warm:9.1f}")
    print()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer resolutions")
    ap.add_argument("--tables", default="DABC", help="which tables to print, e.g. D (default DABC)")
    args = ap.parse_args()
    bad = set(args.tables.upper()) - set("ABCD")
    if bad:
        ap.error(f"--tables takes letters of ABCD, got {''.join(sorted(bad))!r}")
    for t in args.tables.upper():
        if t == "D":
            table_d(7)
        elif t == "A":
            table_a([8, 16, 32, 64] if args.quick else [8, 16, 32, 64, 128])
        elif t == "B":
            table_b([16, 32, 64] if args.quick else [16, 32, 64, 128, 256])
        else:
            table_c([64] if args.quick else [32, 64, 128])


if __name__ == "__main__":
    main()
