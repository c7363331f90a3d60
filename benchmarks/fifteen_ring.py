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

Measured on this 2-core machine (2026-12-12, shared; load 5-18), by the same study functions
run leg by leg (the script itself was not run end to end before the deadline):
  cost per point, M = 2 (852 unknowns), all tests on: median 0.159 s (planar loop 2 -> 50 deg,
    107 points, 85 s with compilation; load ~3)
  cascade without gravity (deg; paper in brackets): 1+ 43.5521 (43.4), 3- 11.7078 (12.0),
    3+ 94.8553 (95.4), 5- 42.2660 (42.3), 5+ 175.8168 (175.8), 7- 86.5304 (86.52); every m+ and
    the planar side of every m- double; the 7-loop has no other branch point up to 180 deg.
    Leg wall times under load 6-17: folded 1+ -> 3- 780 s (255 points, switch included),
    3-loop 313 s, folded 3+ -> 5- 452 s, 5-loop 95 s, folded 5+ -> 7- 360 s, 7-loop 38 s.
  gravity route, g = 3e-5: the broken pitchfork's fold at 43.2256 deg; 3- at 11.70775 deg
    (11.70779 by the switch); energy constant to 1e-10 while gravity is removed.
  closed strip: 1+ at 4.8421 (x2), 3-covered circle 0.7134, 6.1144; 5-covered 0.6018,
    2.5408, 7.9563 (all double).
Measured again 2026-12-19 (`--part X`, end to end, one core pinned, the other running CI; 584 s in
all, the cascade 365 s): m- is now taken on the planar m-loop (rodnet.studies.fifteen's module
docstring: the phase-fixed folded branch turns ~1e-4 deg off it, in brackets):
  1+ 43.5521198, 3- 11.7077321 (11.7079), 3+ 94.8552763, 5- 42.2658709 (42.2658), 5+ 175.8167944,
  7- 86.5303880 (86.5304), every one double; the same digits as benchmarks/fifteen_refinement.py's
  converged column. Gravity route: 3- on the planar 3-loop 11.7077321 (its folded branch arrives at
  11.70774). Before 2026-12-19 the run stopped at 3+: the switch found no direction there (its
  reduced equations are isotropic; continuation.switch now returns a fixed fan in that case).
  Table C (refinement of 1+) was not run; the refinement of every point is benchmarks/fifteen_refinement.py
    (2026-12-17: each point moves by < 2e-7 deg from M = 2 to M = 4 and 8 to 16 steps, so the 0.15 deg
    against the paper at 1+ is not a discretisation error of ours).

Tables O1, O2 -- rings with O cells (paper Figure bigonRingloopingmore; rodnet.studies.fifteen.o_cell_cascade):
the planar single loop of IIIIIIIIIIIIIIO (one O cell) or IIIIIIIOIIIIIIO (two, with 7 and 6 I cells
between them) built at 30 deg (rodnet.scenes.ring_states.build_state, 4-5 min; --state caches it),
traced to 180 deg; at the paper's numbered branch point the out-of-plane branch is switched onto and
traced (plain problem) to its first planar branch point, the planar branch there traced up, and so on.
Measured 2026-12-17 (M = 2, 8 steps; load ~3-5), `--part O1 --state out/state_O1.npz`, 444 s
after the build (271 s):
  planar single loop: simple branch points 39.8589, 54.7512 (paper's 1: 54.8), 174.4557, 175.4149
    (the all-I double 1+ at 43.55 splits into 39.86 and 54.75);
  out-of-plane branch from 54.7512 (z_max up to 2.49): a fold at 14.6554, back up to the plane at
    19.3757 (paper's 2: 19.4), where it meets the planar three-offset-loop branch at a fold;
  three-offset-loop branch: simple branch points 34.9463, 75.1135, 103.9592 (paper's 3: 103.9);
  out-of-plane branch from 103.9592: branch points 78.2529, 55.3999, a fold at 54.5428 (paper's
    fold: 54.5), then up to 180 deg without another branch point (z_max up to 0.84).
  The paper's 4 (155.4, the seven-offset-loop branch) is on none of these branches: not found. Nor on
  the out-of-plane branches from the single loop's 174.4556 and 175.4149 (300 points each, a one-off
  search not kept as a part): from 174.4556 down to 67.88 deg with one branch point off the plane
  (146.11, z_max 0.66); from 175.4149 folds at 104.867 and 115.281 and a branch point at 133.919
  (z_max 0.81); neither comes back to the plane.
  Search for 4 extended 2026-12-17 (a one-off, scripts not kept as parts; plain problem, DEFAULT_OPTIONS,
  switched with switch_starts at offset 0.1, each direction and its reverse, 250-400 points a branch):
  - out-of-plane branch from 103.9592 (the fold-1 branch), all 376 points: s_min/s_max of F_u is
    below 1e-11 only at its located points (78.2529, 55.3999, fold 54.5428); from the fold to 180 deg
    it stays above 4.6e-7 (2.2e-6..2.8e-6 above 140 deg: no branch point missed near 155); a near miss
    of 2.3e-8 at 65.175 deg, between 78.25 and 55.40;
  - switched at 78.2529: a closed loop 78.25 -> fold 73.525 -> branch point on a fold 84.710 -> back;
    at 55.3999: a closed loop 55.40 -> branch point on a fold 49.954 -> back (z_max 0.43..0.82);
  - out-of-plane branch from the three-offset-loop branch's 75.1135: fold 97.410, through the
    branch points 84.709 and 49.954 above (so the pieces are one network), fold 49.710, then up to
    180 deg without a branch point (z_max 0.29..0.42, epsilon 114.7 at 148 deg);
  - the three-offset-loop branch itself: no branch point above 103.9592 up to 180 deg;
  - the crossing branch at 146.11 (on the branch from the single loop's 174.4556): one half runs up
    through the single loop at 174.4558 and on down to 143.28, the other down to 40.68 deg (250
    points, z_max up to 1.81), no branch point on either;
  - the crossing branch at 133.9188 (on the branch from 175.4149): one half runs up through the
    single loop at 175.4149 and on; the other down to 60.32 deg (250 points, z_max 0.80..1.51,
    epsilon 159..220, far above the folded branches' ~115 at 150 deg) with folds at 115.281 and
    104.867 and branch points at 111.511 and 88.753, all off the plane.
  - out-of-plane branch from the three-offset-loop branch's 34.9463: a fold at 15.118 (z_max up to
    2.0), then up to the single loop's 39.8589 (so that branch point is covered too).
  So 4 (155.4) is still not found on any branch reachable from the single loop's branch points;
  a seven-offset-loop state may have to be built directly (done next).
  The seven-offset-loop state built directly (2026-12-18, rodnet.studies.fifteen.seven_offset_loops; a
  one-off search, scripts not kept as parts; M = 2, 8 steps, DEFAULT_OPTIONS, 300 points a trace): from
  the all-I seven-loop at 180 deg (marked/d_7-loop_end of benchmarks/results/fifteen_cascade.npz)
  continued to 170 deg, the moment pair of cell 15 alone continued in load (0 up, |load| <= 40): it
  crosses load = 0 only on all-I states (epsilon 143.68 index 2, 168.90 index 6), and first reads cell 15
  O at load -11.00; under that load gamma to 130/150/160/178 deg, the load released: at 150 and 160 a
  planar one-O state (z_max 2e-15), at 130 and 178 a planar state read all-I whose 15th cell is the
  nearly straight connector. Both are seven offset loops of two bigons each joined by cell 15, the
  paper's triangle (the loops in a row, the connector spanning it; checked on a drawing):
  - branch A (built at 160 deg, epsilon 207.668, index 14 by rodnet.stability there and at 150): up to 180 deg with no
    special point; down: simple branch points 134.6682, 115.5484, 78.8990, 70.2820, 51.7269, 43.8014, a
    fold at 38.0518 with a branch point at 38.0537 beside it, then back up through the same points
    (134.6501 ... 43.8014, the mirror image: the state is not symmetric about the O cell) to 160;
  - branch B (from the 178 deg state, epsilon 205.104, index 12): down through simple branch points 120.7580,
    119.1862, a fold at 98.8139, up through 122.4440, 129.1598 to 180 deg (epsilon 209.081 there);
    from the 130 deg state the trace down passes 120.7580, 119.1862 and then 83.19, 74.21, 55.23, 46.20,
    a fold at 38.0256, 42.24, 48.80, 66.43, 73.00, 102.42, 112.25 back to 130 (so near 120 deg two
    branches cross and the traces leave on different ones);
  - between 140 and 172 deg det F_u keeps its sign on A and B and s_min/s_max of F_u stays above 4.9e-7
    (no branch point missed there);
  - at A's 38.0537 (beside its fold) the kernel direction of F_z orthogonal to A's tangent leads to the
    branch of the 130 deg state (C): one half through a fold at 38.0256 and 46.2041 ... 120.7580 to 180
    deg (epsilon 206.170), the other through 42.2403, 48.7999, 66.4263, 72.9974, 102.4176, 112.2486 to
    180 deg (epsilon 232.921; seven offset loops as well at 155 deg), no special point above 120.76;
  - switched at A's 134.6682: out-of-plane (z_max to 0.37), folds at 100.084 and 146.491 (off the
    plane), 500 points; at B's 129.1598 and 122.4439: out-of-plane, folds at 111.66, 115.15 and 107.65,
    113.74, back to the plane at 129.185 and 122.445, never above 129.2 deg.
  So the seven-offset-loop branches exist and are planar, but neither has a fold or branch point near
  155.4: the nearest, 134.6682 on A, is 20.7 deg below the paper's 4 (not found).
  A pair of branch points hidden within one step (det and counts unchanged) on the two planar
  branches was ruled out too (2026-12-19, one_o_cell, dense SVD of F_u at every point above 120
  deg, 257 s): on the single loop s_min/s_max falls smoothly from 4.1e-6 (142 deg) through 2.4e-6
  (155.08) to 5.4e-7 (169.93) towards its branch point 174.4557, with no local minimum but the
  one at 175.415; on the three-offset-loop branch it stays at 4.1e-6..4.3e-6 from 140 to 180 deg.
  The same at ten times the density (2026-12-21, one core; a one-off script, not kept as a part: the
  cascade of one_o_cell stored with continuation.store.save_branch, then each branch retraced from a
  stored point with ds 0.005, ds_max 0.02 and DEFAULT_OPTIONS' detection, a dense SVD of F_u at every
  point):
  - single loop 140 -> 172 deg: 378 points, steps <= 0.086 deg, no special point; s_min/s_max falls
    monotonically from 4.3e-6 to 3.0e-7 (2.3e-6 at 155.4);
  - three-offset-loop branch 140.7 -> 172 deg: 324 points, steps <= 0.10 deg, no special point;
    s_min/s_max 4.07e-6..4.26e-6, monotone (4.2e-6 at 155.4);
  - the out-of-plane branch from 3 after its fold (the paper's star), 55.0 -> 119.9 deg: 2000 points,
    steps <= 0.052 deg, no special point, one shallow minimum of s_min/s_max (3.7e-6 at 91.91 deg, the
    next singular value 4.6e-6); 120.1 -> 180 deg: 1386 points, steps <= 0.054 deg, no special point,
    s_min/s_max monotone from 3.1e-6 to 2.2e-6 (2.7e-6 at 155.4; epsilon 117.43, z_max 0.553 there).
  - the out-of-plane branch from the single loop's 175.4149, 175.4 -> 120 deg (ordinary steps, 200
    points, 88 s): one branch point, 133.9189; epsilon 242.6 at 155.4 (not a folded state);
  - the seven-offset-loop state A rebuilt (seven_offset_loops, 287 s; epsilon 207.668 at 160 deg) and
    retraced 160 -> 140 deg (1155 points, steps <= 0.019 deg) and 160 -> 172 (808 points, <= 0.016):
    no special point; s_min/s_max 4.9e-7..9.3e-7, its one extremum a maximum at 153.22 deg where the
    two smallest singular values meet (9.2681e-7, 9.2707e-7: two modes exchange, neither vanishes).
  - the out-of-plane branches from A's two branch points above 100 deg (switch_starts at offset 0.1, the
    plain problem, up to 1500 points, stopped at a planar branch point): from 134.6682, folds at 100.084,
    146.491, 141.426, 167.585, 157.089, 169.202 (z_max 0.24..0.42), then planar again at a fold and
    branch point 168.4984 (epsilon 233.81; 984 points, 210 s); the planar branch there (read
    IIIIIIIIIIIIIIO, 0.1 deg either side) has folds at 135.569 and 142.729, a branch point at 137.072 and one at
    179.336, nothing between 142.8 and 179.3; from 115.5484, folds at 100.536, 157.677, 147.048, then
    out of plane up to 180 deg (z_max 0.25 there; 745 points, 148 s).
  - the same moment-pair homotopy (seven_offset_loops) from the all-I five-loop at 180 deg (index 5;
    marked/d_5-loop_end): the release at 160 deg crosses load = 0 five times, every time on an all-I
    state, so no index-5 one-O state was reached that way.
  A pair of branch points would have to lie within one such step with no dip at either neighbour; none
  of the paper's branches of Figure bigonRingloopingmore (a) carries a special point near 155.4.
  Why A's energy is twice the all-I seven-loop's (204.5 against 105.5 at 155.4): the rotation index of
  the planar chain (the tangent's total turning / 360 deg, from the centerlines of strips 1, 3, ..., 29)
  is 1 on the single loop, 3 on the three-offset-loop branch and 7 on A (seven two-bigon loops in a
  row, the O cell the connector along the row: the paper's description of its triangle state). The
  I cells turn by about +2 alpha, the O cell by -2 alpha, so the ring's natural index is 13 alpha / 180
  deg = 6.06 at 155.4 deg (N_b alpha / 180 = 6.988 there, rodnet.overcurvature): A carries ~24 deg of
  extra turning per cell. An index-6 state would be nearly unstressed, but it cannot be reached: the
  strips' frames, joined at each node by the rotation through the crossing angle about the shared
  normal, make a closed loop in SO(3) whose class in pi_1(SO(3)) = Z2 no continuous deformation of the
  ring changes; on a planar ring (every node's d1 = +z) the strip frame is the band's frame turned
  about d2 by an angle that returns to 0 over each cell, so the class is the band frame's, the index
  mod 2. Every planar state connected to the single loop has an odd index (observed: 1, 3, 7 here;
  1, 3, 5, 7 for all-I).
  A refined (2026-12-21, one core, a one-off script: the stored A at 160 deg resampled with
  Shooting.resample, Newton, DEFAULT_OPTIONS with locate_tol 1e-10): at (M, steps) = (2, 8), 852
  unknowns, 160 -> 130 deg gives one special point, the branch point 134.66817 (73 points), and
  160 -> 172 none (38 points); at (4, 16), 1632 unknowns, the branch point is 134.65975 (99 points,
  129 s) and 160 -> 172 again has none (47 points). epsilon at 155.4 deg: 204.4012 and 204.4005. So
  the gap between 134.66 and 172 deg, where the paper puts its 4, holds at both resolutions.
`--part O2 --state out/state_O2.npz`, 301 s with the build (123 s):
  planar single loop: simple branch points 65.2100 (paper's 5: 65.2), 120.2797;
  out-of-plane branch from 65.2100 (z_max up to 1.86): branch points 39.9422, 17.8770, folds at
    17.4370 and 17.6587, planar again at 17.6586 (paper's 6: 17.7) on the two-offset-loop branch;
  two-offset-loop branch: one branch point above its junction, 166.7299 (paper's 7: 166.7);
  out-of-plane branch from 166.7299 (z_max up to 0.77): down to the plane at 68.5488 (paper's 8:
    68.5), no fold or other branch point on the way;
  the planar branch there: traced to 180 deg, no branch point but its junction (as the paper says).

Part X -- regenerates benchmarks/results/fifteen_cascade.npz, the data of notebook 03 (Tables B, D, E
run again and stored with export_summary; see table_x).

Run:  python benchmarks/fifteen_ring.py [--part A|B|C|D|E|X|O1|O2] [--out FILE.h5] [--max-loops 7]
      [--state FILE.npz]
      (each part several minutes on this 2-core machine, far more under load)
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
