"""Deflation on the engine's test problems: solution counts, Newton solves and wall times.

Parts (the problems of ``tests/test_deflation.py``):

1. ``quintic``: ``(x + 2.3)(x + 1)(x - 0.4)(x - 1.7)(x - 3)``, one guess ``x = 0``,
   without and with the backtracking line search.
2. ``circle_hyperbola``: ``x^2 + y^2 = 5, x y = 2`` from ``(0.3, -0.2)`` with no
   symmetry, the swap, and the swap and negation (the whole group of order 4).
3. ``bratu``: central differences, ``n`` interior points, ``lam = 2``, guess ``u = 0``,
   for ``n = 31, 63, 127``: count, solves, iterations, the largest error against the
   exact solutions; and the H^1 seminorm with three (shift, line search) settings.
4. ``bratu_dc``: deflated continuation over ``lam = 0.5, 0.6, ..., 3.4`` at ``n = 31``,
   the found branches traced with :func:`continuation.trace_found` to the fold, the
   fold of a plain trace at ``n = 63``, and the Richardson extrapolation of the two; and the
   same deflated continuation with ``search_max_iterations=20``.

Every wall time is given twice: the first call (compilation included) and a
second identical call (compiled kernels reused).

Run:  python benchmarks/deflation.py [--out benchmarks/results/deflation.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

import continuation as C  # noqa: E402
from test_deflation import (  # noqa: E402
    bratu_exact,
    bratu_fd,
    bratu_lambda_fold,
    circle_hyperbola,
    negate,
    quintic,
    swap,
)


def timed(fn):
    t0 = time.perf_counter()
    first = fn()
    t1 = time.perf_counter()
    fn()
    t2 = time.perf_counter()
    return first, t1 - t0, t2 - t1


def search_row(result, first, warm, **extra):
    s = result.summary()
    return {**extra, "new_solutions": s["new_solutions"], "newton_solves": s["newton_solves"],
            "newton_iterations": s["newton_iterations"], "outcomes": s["outcomes"], "wall_first_s": first,
            "wall_warm_s": warm}


def part_quintic():
    prob, coefficients = quintic()
    rows = []
    for ls in ("none", "backtracking"):
        r, first, warm = timed(lambda: C.deflated_search(prob, None, [np.array([0.0])], line_search=ls))
        err = float(np.max(np.abs(np.sort([u[0] for u in r.solutions]) - np.sort(np.roots(coefficients).real))))
        rows.append(search_row(r, first, warm, line_search=ls, max_root_error=err))
    return rows


def part_circle_hyperbola():
    rows = []
    prob = circle_hyperbola()
    for label, sym in (("none", ()), ("swap", (swap,)), ("swap+negate", (swap, negate))):
        r, first, warm = timed(lambda: C.deflated_search(prob, None, [np.array([0.3, -0.2])], symmetries=sym))
        rows.append(search_row(r, first, warm, symmetries=label))
    return rows


def part_bratu():
    rows = []
    for n in (31, 63, 127):
        prob = bratu_fd(n)
        h = 1.0 / (n + 1)
        x = np.arange(1, n + 1) * h
        r, first, warm = timed(lambda: C.deflated_search(prob, {"lam": 2.0}, [np.zeros(n)]))
        sols = sorted(r.solutions, key=lambda u: u.max())
        errs = [float(np.max(np.abs(u - e))) for u, e in zip(sols, bratu_exact(2.0, x))]
        rows.append(search_row(r, first, warm, n=n, norm="rms", max_error=errs,
                               error_over_h2=[e / h**2 for e in errs]))
    n = 31
    h = 1.0 / (n + 1)

    def h1(v):
        padded = jnp.concatenate([jnp.zeros(1), v, jnp.zeros(1)])
        return jnp.sqrt(h * jnp.sum(jnp.diff(padded) ** 2) / h**2)

    prob = bratu_fd(n)
    for shift, ls in ((1.0, "none"), (0.1, "none"), (1.0, "backtracking")):
        r, first, warm = timed(lambda: C.deflated_search(prob, {"lam": 2.0}, [np.zeros(n)], norm=h1, shift=shift,
                                                         line_search=ls))
        rows.append(search_row(r, first, warm, n=n, norm="H1 seminorm", shift=shift, line_search=ls))
    return rows


def part_bratu_dc():
    n = 31
    grid = np.round(np.arange(0.5, 3.4 + 1e-9, 0.1), 12)
    prob = bratu_fd(n)
    result, first, warm = timed(lambda: C.deflated_continuation(prob, "lam", grid, [np.zeros(n)]))
    s = result.summary()
    t0 = time.perf_counter()
    traced = C.trace_found(result, bounds=(0.4, 3.6), ds=0.05, ds_max=0.2, tol=1e-10)
    t_trace = time.perf_counter() - t0
    folds = [sp.params["lam"] for b, _ in traced for sp in b.specials("fold")]
    n2 = 2 * n + 1
    t0 = time.perf_counter()
    fine = C.trace(bratu_fd(n2), np.zeros(n2), "lam", params={"lam": 0.5}, bounds=(0.4, 3.6), ds=0.05,
                   ds_max=0.2, tol=1e-10)
    t_fine = time.perf_counter() - t0
    lam_h2 = fine.specials("fold")[0].params["lam"]
    lam_star = bratu_lambda_fold()
    lam_h = folds[0]
    # the same with the search solves limited to 20 iterations (continuation solves keep 100)
    cheap, cheap_first, cheap_warm = timed(lambda: C.deflated_continuation(prob, "lam", grid, [np.zeros(n)],
                                                                          search_max_iterations=20))
    cs = cheap.summary()
    same = cs["counts"] == s["counts"] and all(
        np.max(np.abs(np.array(a.u) - np.array(b.u))) < 1e-8 for a, b in zip(result.branches, cheap.branches))
    search_iterations_new = [s_.iterations for s_ in result.solves if s_.stage == "search" and s_.new]
    return {
        "search_iterations_of_new": search_iterations_new,
        "search_max_iterations_20": {"same_branches": bool(same), "counts": cs["counts"],
                                     "newton_solves": cs["newton_solves"],
                                     "newton_iterations": cs["newton_iterations"],
                                     "wall_first_s": cheap_first, "wall_warm_s": cheap_warm},
        "n": n, "grid": [float(grid[0]), float(grid[-1]), len(grid)],
        "branches": s["branches"], "counts": s["counts"],
        "first_value_with_two": float(grid[s["counts"].index(2)]),
        "newton_solves": s["newton_solves"], "newton_iterations": s["newton_iterations"],
        "continue_solves": s["continue_solves"], "search_solves": s["search_solves"],
        "search_new": s["search_new"], "wall_first_s": first, "wall_warm_s": warm,
        "traced_branches": len(traced), "traced_through": [t for _, t in traced],
        "traced_points": [len(b) for b, _ in traced], "trace_wall_s": t_trace,
        "folds": folds, "fold_n63": lam_h2, "fold_n63_trace_wall_s": t_fine, "lambda_star": lam_star,
        "fold_rel_error": abs(lam_h - lam_star) / lam_star,
        "fold_n63_rel_error": abs(lam_h2 - lam_star) / lam_star,
        "error_ratio": (lam_star - lam_h) / (lam_star - lam_h2),
        "richardson_rel_error": abs((4 * lam_h2 - lam_h) / 3 - lam_star) / lam_star,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="benchmarks/results/deflation.json")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    out = {"load_average_start": os.getloadavg()}
    for name, fn in (("quintic", part_quintic), ("circle_hyperbola", part_circle_hyperbola),
                     ("bratu", part_bratu), ("bratu_dc", part_bratu_dc)):
        out[name] = fn()
        print(name, json.dumps(out[name], default=float), flush=True)
    out["load_average_end"] = os.getloadavg()
    out["total_wall_s"] = time.perf_counter() - t0
    out["command"] = "python benchmarks/deflation.py"
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1, default=lambda v: None if isinstance(v, float) and not math.isfinite(v) else v)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
