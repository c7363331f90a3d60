"""How accurately branch points of the 6-bigon ring are located, whatever the path that reaches them.

For a state (``IIIIIO``, ``T2`` or ``T3`` at w/t = 8) the branch is traced over one or more
windows (``--paths``); each located special point is printed with its ``located_within`` (the
final bracket's width in gamma) and the smallest singular values of ``F_u`` there. The reference
is independent of the tracer: Newton solves at fixed gamma from the located point and bisection
on the sign of numpy's ``det F_u`` to 1e-9 deg (a simple branch point; skipped with
``--no-reference``). Findings: ``docs/findings/2026-12-22-location-accuracy.md``.

    python benchmarks/location_accuracy.py IIIIIO --paths 60:130 97:100
    python benchmarks/location_accuracy.py T3 --paths 30:50
    python benchmarks/location_accuracy.py T2 --paths 60:100 --no-reference
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import continuation as C
from continuation.newton import newton
from rodnet.scenes.ring import ring
from rodnet.scenes.ring_states import build_state
from rodnet.study import DEFAULT_OPTIONS


def det_sign_change(problem, u, lo_deg: float, hi_deg: float, w_over_t: float, tol_deg: float = 1e-9):
    """Where the sign of det F_u changes between ``lo_deg`` and ``hi_deg`` (bisection on separate solves,
    to ``tol_deg`` or until Newton at fixed gamma no longer converges beside the singular point)."""

    def solve(u_, g_deg):
        g = math.radians(g_deg)
        res = newton(problem, u_, {"gamma": g, "w_over_t": w_over_t}, tol=1e-12)
        if not bool(res.converged):
            return u_, None
        u_ = np.asarray(res.u)
        jac = np.asarray(problem.jac_u(u_, problem.inputs(problem.param_values({"gamma": g, "w_over_t": w_over_t}))))
        return u_, np.linalg.slogdet(jac)[0]

    u_lo, s_lo = solve(u, lo_deg)
    _, s_hi = solve(u_lo, hi_deg)
    if s_lo * s_hi > 0:
        return None
    while hi_deg - lo_deg > tol_deg:
        mid = 0.5 * (lo_deg + hi_deg)
        u_mid, s_mid = solve(u_lo, mid)
        if s_mid is None:
            break
        if s_mid == s_lo:
            lo_deg, u_lo = mid, u_mid
        else:
            hi_deg = mid
    return 0.5 * (lo_deg + hi_deg)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("state", help="a 6-ring state name for build_state (IIIIIO, T2, T3, ...)")
    ap.add_argument("--paths", nargs="+", default=["60:130"], help="windows FROM:TO in degrees")
    ap.add_argument("--w-over-t", type=float, default=8.0)
    ap.add_argument("--no-reference", action="store_true")
    args = ap.parse_args()
    scene = ring(6, args.w_over_t)
    P = scene.problem
    print(f"{'path (deg)':>12} {'kind':>5} {'label':>5} {'gamma (deg)':>16} {'located_within (deg)':>21}"
          f" {'s_min(F_u)':>11} {'reference (deg)':>16} {'error (deg)':>12} {'wall (s)':>9}")
    for path in args.paths:
        t0 = time.perf_counter()
        lo, hi = (float(v) for v in path.split(":"))
        g0 = math.radians(lo)
        u0 = build_state(6, args.state, g0, w_over_t=args.w_over_t)
        br = C.trace(P, u0, "gamma", params={"gamma": g0, "w_over_t": args.w_over_t},
                     bounds=(math.radians(min(lo, hi)), math.radians(max(lo, hi))), direction=1 if hi > lo else -1,
                     name=args.state, **{**DEFAULT_OPTIONS, "max_points": 400, "max_bps": 1})
        wall = time.perf_counter() - t0
        for sp in br.special:
            if sp.kind not in ("bp", "fold"):
                continue
            pt = br.point(sp.index)
            g = sp.params["gamma"]
            p = P.inputs(P.param_values({"gamma": g, "w_over_t": args.w_over_t}))
            s_min = np.linalg.svd(np.asarray(P.jac_u(pt.u, p)), compute_uv=False)[-1]
            ref = None
            if sp.kind == "bp" and not args.no_reference:
                ref = det_sign_change(P, pt.u, math.degrees(g) - 1e-4, math.degrees(g) + 1e-4, args.w_over_t)
            within = sp.info.get("located_within")
            print(f"{path:>12} {sp.kind:>5} {sp.label:>5} {math.degrees(g):16.10f} "
                  f"{'-' if within is None else f'{math.degrees(within):.2e}':>21} {s_min:11.2e} "
                  f"{'-' if ref is None else f'{ref:.10f}':>16} {'-' if ref is None else f'{math.degrees(g) - ref:+.1e}':>12}"
                  f" {wall:9.1f}", flush=True)
            if sp.info.get("located"):
                print(f"{'':>12} {sp.label}: {sp.info['located']}")


if __name__ == "__main__":
    main()
