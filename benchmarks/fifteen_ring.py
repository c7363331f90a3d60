"""The 15-bigon ring, w/t = 8 (paper section 6.2): cost per point, the folding cascade, refinement.

Table A -- cost per continuation point for 30 strips (n = 15): for shooting
settings (segments per strip M, Dopri8 steps per segment) the number of unknowns, the
median wall time per accepted point of a trace of the planar single loop over
20 -> 36 deg with the default options (fold, determinant, eigenvalue and
singular-triplet tests on), and where one point's time goes: the structured
Jacobian ``F_u`` (per-segment flow-map Jacobians), one dense LU of the
bordered ``(n+1) x (n+1)`` matrix, and the shift-invert eigenvalue plus
singular-triplet iterations on that LU (medians of 5 calls after compilation).

Table B -- the all-I folding cascade without gravity (rodnet.studies.fifteen.fold_cascade):
the planar single loop 2 -> 180 deg with detection and location, the switch at
each double point m+, the folded branch traced with a phase condition (its
solutions form a continuous family at fixed gamma, so F_u is singular along it)
down to its planar branch point (m+2)-, the planar (m+2)-loop up again; total
time and the located points against the paper's printed values.

Table D -- the paper's route (rodnet.studies.fifteen.gravity_route): gravity
on, past 1+ (the broken pitchfork's fold), back down, gravity off, and the
gravity-free folded branch traced down to where it is planar again (3-).

Table E -- the closed curved strip: branch points of its planar m-covered circles.

Table C -- refinement of 1+ on the planar single loop: gamma at the double
branch point for several (M, steps), located on a trace 40 -> 46 deg.

Tables O1, O2 -- rings with O cells (paper Figure bigonRingloopingmore; rodnet.studies.fifteen.o_cell_cascade):
the planar single loop of IIIIIIIIIIIIIIO (one O cell) or IIIIIIIOIIIIIIO (two, with 7 and 6 I cells
between them) built at 30 deg (rodnet.scenes.ring_states.build_state; --state caches it),
traced to 180 deg; at the paper's numbered branch point the out-of-plane branch is switched onto and
traced (plain problem) to its first planar branch point, the planar branch there traced up, and so on.

Part X -- regenerates benchmarks/results/fifteen_cascade.npz, the data of notebook 03 (Tables B, D, E
run again and stored with export_summary; see table_x).

Run:  python benchmarks/fifteen_ring.py [--part A|B|C|D|E|X|O1|O2] [--out FILE.h5] [--max-loops 7]
      [--state FILE.npz]
      (each part several minutes on this 2-core machine, far more under load)

Measured values (cascade, gravity route, closed strip, the O-cell rings and the search for the
paper's point 4), each with its date and the command that reproduces it: docs/findings/fifteen-ring.md.
"""

from __future__ import annotations

import argparse
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

import continuation as C
from continuation.linalg import eigs_nearest_zero, lu_factor, smallest_singular_triplets
from continuation.newton import newton
from continuation.problem import as_param_dict
from rodnet.scenes.ring import ring
from rodnet.studies.fifteen import (ONE_O_CELL, PAPER_ALL_I, PAPER_ONE_O, PAPER_TWO_O, TWO_O_CELLS,
                                    closed_strip_circles, export_summary, fold_cascade, gravity_route, one_o_cell,
                                    overcurvature_curve, two_o_cells)
from rodnet.study import DEFAULT_OPTIONS


def _median_time(fn, repeats=5):
    fn()  # compile / warm
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def _state_at(scene, gamma):
    P = scene.problem
    g0 = math.radians(2.0)
    r = newton(P, scene.start(g0, "circle"), P.param_values({"gamma": g0}), tol=1e-12, max_iter=40)
    b = C.trace(P, np.asarray(r.u), "gamma", params={"gamma": g0, "w_over_t": 8.0}, bounds=(g0, gamma),
                detect_bps=False, **DEFAULT_OPTIONS)
    return b.point(len(b) - 1).u


def table_a(settings=((1, 8), (2, 8))):
    print("Table A: cost per continuation point, 15-ring (30 strips), w/t = 8, planar single loop 20 -> 36 deg")
    print(f"{'M':>2} {'steps':>5} {'n':>5} {'points':>6} {'s/point':>8} {'F_u ms':>7} {'LU ms':>6} {'eig+sv ms':>9}")
    for M, steps in settings:
        scene = ring(15, 8.0, segments=M, steps=steps)
        P = scene.problem
        g20, g36 = math.radians(20.0), math.radians(36.0)
        u = _state_at(scene, g20)
        stamps = []
        b = C.trace(P, u, "gamma", params={"gamma": g20, "w_over_t": 8.0}, bounds=(g20, g36),
                    callback=lambda br, i: stamps.append(time.perf_counter()), **DEFAULT_OPTIONS)
        per = float(np.median(np.diff(stamps)[2:]))
        p = as_param_dict(P.param_values({"gamma": g20}))
        ju = jnp.asarray(u)
        jac = jax.jit(P.jacobian)
        t_jac = _median_time(lambda: jac(ju, p))
        Fu = jac(ju, p)
        n = P.n_unknowns
        rng = np.random.default_rng(0)
        Bm = jnp.asarray(np.block([[np.asarray(Fu), rng.standard_normal((n, 1))], [rng.standard_normal((1, n + 1))]]))
        lu_j = jax.jit(lu_factor)
        t_lu = _median_time(lambda: lu_j(Bm))
        lu, piv = lu_j(Bm)
        x0 = jnp.asarray(rng.standard_normal((n + 1, 8)))
        eig = jax.jit(lambda lu, piv, a, x: (eigs_nearest_zero(lu, piv, a, x, 8)[0],
                                             smallest_singular_triplets(lu, piv, x, 8)[0]))
        t_eig = _median_time(lambda: eig(lu, piv, Bm, x0))
        print(f"{M:2d} {steps:5d} {n:5d} {len(b):6d} {per:8.3f} {1e3 * t_jac:7.1f} {1e3 * t_lu:6.1f} {1e3 * t_eig:9.1f}")


def table_b(path=None, max_loops=7):
    print("Table B: the all-I folding cascade of the 15-ring without gravity (w/t = 8, M = 2, 8 steps)")
    t0 = time.perf_counter()
    c = fold_cascade(max_loops=max_loops, path=path,
                     log=lambda s: print(f"  [{time.perf_counter() - t0:7.1f} s] {s}", flush=True))
    pts = c.points_deg()
    n_points = sum(len(b) for leg in c.legs for b in [leg.planar] + leg.others)
    print(f"  total {c.seconds:.1f} s (compile included), {n_points} points; per leg: "
          + ", ".join(f"{leg.loops}-loop {leg.seconds:.0f} s" for leg in c.legs))
    print(f"  {'point':>6} {'ours deg':>12} {'paper':>8} {'diff':>7}  (m-: on the planar m-loop; in brackets where the "
          "phase-fixed folded branch arrived)")
    arrived = {f"{leg.loops + 2}-": math.degrees(leg.minus.params["gamma"]) for leg in c.legs if leg.minus is not None}
    for k, v in PAPER_ALL_I.items():
        ours = pts.get(k)
        row = f"{ours:12.7f} {v:8.2f} {ours - v:7.3f}" if ours is not None else f"{'-':>12} {v:8.2f}"
        print(f"  {k:>6} {row}" + (f"  ({arrived[k]:.7f})" if k in arrived else ""))
    last = c.legs[-1].planar
    print(f"  last planar branch ({c.legs[-1].loops} loops): {last.status}, to "
          f"{math.degrees(last.params['gamma'][-1]):.2f} deg, branch points: "
          f"{[round(math.degrees(s.params['gamma']), 3) for s in last.specials('bp')]}")


def table_d(path=None):
    print("Table D: the paper's route -- gravity g = 3e-5 on at 40 deg, gamma up past 1+ and back to 30 deg, g off")
    t0 = time.perf_counter()
    r = gravity_route(path=path, log=lambda s: print(f"  [{time.perf_counter() - t0:7.1f} s] {s}", flush=True))
    print(f"  total {r.seconds:.1f} s; epsilon at 30 deg without gravity {r.epsilon_off:.8f}; the folded branch "
          + (f"arrives near the plane at {math.degrees(r.minus.params['gamma']):.7f} deg" if r.minus else "does not return")
          + (f"; 3- on the planar 3-loop {math.degrees(r.junction.params['gamma']):.7f} deg" if r.junction else ""))


def table_e():
    print("Table E: the closed curved strip (w/t = 8): branch points of the m-covered circles in k_n / (2 pi)")
    t0 = time.perf_counter()
    out = closed_strip_circles((1, 3, 5))
    for m, b in out.items():
        print(f"  {m}-covered: " + ", ".join(f"{s.params['overcurvature']:.4f} (x{s.multiplicity})"
                                            for s in b.specials("bp"))
              + f"; min epsilon {np.min(b.measures['epsilon']):.2e} at c = {m}")
    print(f"  {time.perf_counter() - t0:.1f} s; paper: 1+ at 4.84")


def table_c(settings=((1, 8), (2, 8), (2, 16), (3, 16))):
    print("Table C: refinement of 1+ (planar single loop, traced 40 -> 46 deg, locate_tol 1e-10)")
    print(f"{'M':>2} {'steps':>5} {'n':>5} {'1+ deg':>12} {'mult':>4} {'s':>6}")
    rows = []
    for M, steps in settings:
        t0 = time.perf_counter()
        scene = ring(15, 8.0, segments=M, steps=steps)
        P = scene.problem
        g40, g46 = math.radians(40.0), math.radians(46.0)
        u = _state_at(scene, g40)
        b = C.trace(P, u, "gamma", params={"gamma": g40, "w_over_t": 8.0}, bounds=(g40, g46),
                    **{**DEFAULT_OPTIONS, "locate_tol": 1e-10})
        bps = b.specials("bp")
        g = math.degrees(bps[0].params["gamma"]) if bps else float("nan")
        rows.append(g)
        print(f"{M:2d} {steps:5d} {P.n_unknowns:5d} {g:12.6f} {bps[0].multiplicity if bps else 0:4d} "
              f"{time.perf_counter() - t0:6.1f}", flush=True)
    print(f"paper: {PAPER_ALL_I['1+']}")


O_CELL_RUNS = {"O1": (ONE_O_CELL, one_o_cell, PAPER_ONE_O), "O2": (TWO_O_CELLS, two_o_cells, PAPER_TWO_O)}
"""part: (cells, the study function, the paper's points)."""


def table_o(part, state=None):
    """The folding of the ring with one (O1) or two (O2) O cells (rodnet.studies.fifteen.o_cell_cascade).

    ``state``: an ``.npz`` with ``u`` (the planar state at 30 deg); built by
    rodnet.scenes.ring_states.build_state and written there when the file does not exist.
    """
    import os

    cells, study, paper = O_CELL_RUNS[part]
    print(f"Table {part}: the 15-ring {cells} (w/t = 8, M = 2, 8 steps) without gravity")
    t0 = time.perf_counter()
    say = lambda s: print(f"  [{time.perf_counter() - t0:7.1f} s] {s}", flush=True)  # noqa: E731
    u0 = None
    if state is not None and os.path.exists(state):
        u0 = np.load(state)["u"]
    if u0 is None:
        from rodnet.scenes.ring_states import build_state

        u0 = build_state(15, cells, math.radians(30.0))
        say(f"built {cells} at 30 deg")
        if state is not None:
            np.savez(state, u=u0)
    c = study(u0=u0, log=say)
    print(f"  total {c.seconds:.1f} s; special points of every traced branch:")
    for name, kind, g, mult in c.rows():
        print(f"  {name:>28} {kind:>4} {g:10.4f} deg (x{mult})")
    for leg in c.legs:
        for b in (leg.planar, leg.folded):
            if b is not None:
                g = np.degrees(b.params["gamma"])
                print(f"  {b.name:>28}: {len(b)} points, gamma {g.min():.2f} .. {g.max():.2f} deg, max z_max "
                      f"{np.max(b.measures['z_max']):.3g}, epsilon {b.measures['epsilon'][0]:.4f} -> "
                      f"{b.measures['epsilon'][-1]:.4f}, {b.status}")
    print("  paper (deg): " + ", ".join(f"{k} {v}" for k, v in paper.items()))
    return c


def _nearest(branch, gamma_deg):
    """``(u, params)`` of the row of ``branch`` nearest to ``gamma_deg``."""
    i = int(np.argmin(np.abs(np.degrees(branch.params["gamma"]) - gamma_deg)))
    pt = branch.point(i)
    return np.asarray(pt.u), {"gamma": float(pt.params["gamma"])}


def table_x(npz="benchmarks/results/fifteen_cascade.npz", max_loops=7, path=None):
    """Regenerate the notebook 03 data: the cascade (Table B), the gravity route (D), the closed strip (E).

    Stored by :func:`rodnet.studies.fifteen.export_summary`: per branch every parameter and
    measure plus ``overcurvature_ring`` (``N_b alpha / 180`` from :func:`overcurvature_curve`),
    the closed strip's circles as ``strip<m>/...``, the located points (``points_name``,
    ``points_deg``) and a few states (``marked/<name>/u``, ``gamma`` and ``g = 0``): the
    planar single loop and the gravity-free folded state at 30 deg, the folded branch at
    12 deg, the 3-loop at 60 deg and the ends of the 5- and 7-loops (the states the
    notebook renders and benchmarks/fifteen_refinement.py starts from).
    """
    print(f"Export X: the data of notebook 03 -> {npz} (cascade to {max_loops} loops, gravity route, closed strip)")
    t0 = time.perf_counter()
    say = lambda s: print(f"  [{time.perf_counter() - t0:7.1f} s] {s}", flush=True)  # noqa: E731
    c = fold_cascade(max_loops=max_loops, path=path, log=say)
    r = gravity_route(path=path, log=say)
    strips = closed_strip_circles((1, 3, 5), log=say)
    branches = {}
    for leg in c.legs:
        branches[f"{leg.loops}-loop"] = leg.planar
        if leg.folded is not None:
            branches[f"{leg.loops}-loop_folded"] = leg.folded
    branches["gravity_on"] = r.on
    if r.down is not None:
        branches["gravity_off_folded"] = r.down
    curve = overcurvature_curve()
    extra = {f"{lab}/overcurvature_ring": curve(b.params["gamma"]) for lab, b in branches.items()}
    for m, b in strips.items():
        for k in ("overcurvature", "epsilon", "z_max"):
            extra[f"strip{m}/{k}"] = np.asarray(b.params[k] if k in b.params else b.measures[k])
        for k, attr in (("kind", "kind"), ("label", "label"), ("index", "index"), ("multiplicity", "multiplicity")):
            extra[f"strip{m}/special_{k}"] = np.array([getattr(s, attr) for s in b.special])
    pts = c.points_deg()
    fold = r.on.specials("fold")
    if fold:
        pts["fold under g = 3e-5"] = math.degrees(fold[0].params["gamma"])
    if (r.junction or r.minus) is not None:
        pts["3- (gravity route)"] = math.degrees((r.junction or r.minus).params["gamma"])
    extra["points_name"] = np.array(list(pts))
    extra["points_deg"] = np.array(list(pts.values()), dtype=np.float64)
    marked = {"a_1loop_30": _nearest(c.legs[0].planar, 30.0), "b_folded_30": (r.u_off, {"gamma": math.radians(30.0)})}
    if c.legs[0].folded is not None:
        marked["c_folded_12"] = _nearest(c.legs[0].folded, 12.0)
    for leg in c.legs[1:]:
        if leg.loops == 3:
            marked["d_3loop_60"] = _nearest(leg.planar, 60.0)
        else:
            last = leg.planar.point(len(leg.planar) - 1)
            marked[f"d_{leg.loops}-loop_end"] = (np.asarray(last.u), {"gamma": float(last.params["gamma"])})
    marked = {k: (u, {**p, "g": 0.0}) for k, (u, p) in marked.items()}  # the notebook renders with ring(gravity=True)
    export_summary(npz, branches, marked, extra)
    print(f"  wrote {npz}: {len(branches)} branches, {len(marked)} states, points {pts}; "
          f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=["A", "B", "C", "D", "E", "X", "O1", "O2"], action="append",
                    help="X: regenerate benchmarks/results/fifteen_cascade.npz (notebook 03's data; B, D and E in one run)")
    ap.add_argument("--state", default=None, help="parts O1, O2: .npz of the planar state at 30 deg (read, or written)")
    ap.add_argument("--npz", default="benchmarks/results/fifteen_cascade.npz", help="output of part X")
    ap.add_argument("--max-loops", type=int, default=7, help="last planar loop of the cascade in parts B and X")
    ap.add_argument("--out", default=None, help="HDF5 file for the branches of Tables B and D")
    args = ap.parse_args()
    parts = args.part or ["A", "C", "B", "D", "E"]
    if "A" in parts:
        table_a()
    if "C" in parts:
        table_c()
    if "B" in parts:
        table_b(args.out, args.max_loops)
    if "D" in parts:
        table_d(args.out)
    if "E" in parts:
        table_e()
    for part in ("O1", "O2"):
        if part in parts:
            table_o(part, args.state)
    if "X" in parts:
        table_x(args.npz, args.max_loops, args.out)
