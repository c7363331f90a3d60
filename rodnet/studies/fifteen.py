r"""Folding of a bigon ring by a cascade of out-of-plane pitchforks (paper section 6.2).

The planar ``m``-covered loop of an ``n``-cell ring (``m = 1, 3, 5, ...``) loses
stability at a pitchfork ``m+`` where a pair of out-of-plane branches (mirror
images in ``z``, ``theta_<n-1> -> -theta_<n-1>``) is born; continued *down* in
``gamma`` that branch returns to the plane at ``(m+2)-``, on the planar
``(m+2)``-covered loop, which is then continued up to its own ``(m+2)+``, and
so on (paper Figure bigonRinglooping).

The out-of-plane pitchforks of the planar loops are *double* (a 2-dimensional
kernel), so ``det B`` does not change sign there: AUTO-07P missed ``1+`` and the
paper broke the symmetry with a small gravity. Here the eigenvalue test of
:func:`continuation.trace` finds the points directly and :func:`continuation.switch`
(with the branch tangent from a secant, ``tangent="secant"``) leaves them along the reduced
(cubic) bifurcation equations.

Off the plane the gravity-free solutions are not isolated: at fixed ``gamma``
they form a one-parameter family of equal energy (measured: switching gravity
off slides the state along it with ``epsilon`` constant to 1e-10, and ``F_u``
has an eigenvalue ~1e-8 all along the folded branch), like the shifted copies
of a folded closed strip. Plain continuation stalls there (steps of 1e-6 from
the junction); the folded branches are traced with a phase condition
(:func:`continuation.phase.phase_fixed`), whose multiplier ``sigma`` stays below 1e-13, so every
point solves the original equations. :func:`gravity_route` repeats the
paper's route (gravity on, past ``1+``, off) for comparison.

A leg of the cascade is identified by physics, not by its position in a list:

* ``m+`` is the first branch point of the planar ``m``-loop above its start;
* the out-of-plane branch arrives at ``(m+2)-`` at its first branch point at which
  the ring is nearly planar again (``z_max`` below ``planar_tol``, :data:`PLANAR_TOL` = 0.1,
  against ``z_max ~ 2`` on the folded branch and ``z_max ~ h`` at the arrival, below); the
  point itself, ``(m+2)-``, is then located on the planar ``(m+2)``-loop, where it is a
  double branch point of the plain problem (:attr:`CascadeLeg.junction`). The phase-fixed
  branch cannot locate it: near the junction the family of solutions at fixed ``gamma`` is a small closed
  orbit around the planar state, and the phase hyperplane, fixed far away, stops
  cutting it before it shrinks to a point. The phase-fixed curve turns there, at a
  fold ``z_max ~ h`` off the plane (``h`` the hyperplane's offset from the planar
  state), not at the junction (measured on the 15-ring at ``3-``:
  docs/findings/fifteen-refinement.md);
* the planar ``(m+2)``-loop is solved a little below the arrival, where the folded
  branch does not exist, and traced up through the junction.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

import continuation as C
from continuation.join import join_halves
from continuation.kernels import jacobian_kernel
from continuation.newton import newton
from continuation.phase import phase_data, phase_fixed
from continuation.problem import as_param_dict
from rodnet.overcurvature import _bigon_b1
from rodnet.scenes.closed_strip import closed_strip
from rodnet.scenes.ring import cell_pattern, ring
from rodnet.scenes.ring_states import build_state, zero_load_states
from rodnet.study import DEFAULT_OPTIONS

__all__ = ["CascadeLeg", "Cascade", "GravityRoute", "planar_single_loop", "fold_cascade", "gravity_route",
           "RefinedPoint", "REFINEMENT_RESOLUTIONS", "continue_to", "refine_point", "OCellLeg", "OCellCascade",
           "o_cell_cascade", "one_o_cell", "two_o_cells", "ONE_O_CELL", "TWO_O_CELLS", "PAPER_ONE_O", "PAPER_TWO_O",
           "PAPER_ALL_I", "SEVEN_OFFSET_GAMMA", "seven_offset_loops"]

PAPER_ALL_I = {"1+": 43.4, "3-": 12.0, "3+": 95.4, "5-": 42.3, "5+": 175.8, "7-": 86.52}
"""The all-``I`` 15-ring's folding sequence as printed in the paper (deg, w/t = 8)."""


@dataclasses.dataclass
class CascadeLeg:
    """One planar ``m``-loop and the out-of-plane branch born at its ``m+``.

    Attributes:
        loops: ``m``.
        planar: the planar branch (traced upward in ``gamma``).
        plus: its branch point ``m+`` (``None``: none up to the upper bound).
        folded: the out-of-plane branch from ``m+`` (``None`` if no ``m+``).
        minus: the branch point of ``folded`` where it arrives near the plane again
            (or ``None``): ``(m+2)-`` as seen from the phase-fixed branch, good to
            ~1e-4 deg (see the module docstring).
        junction: ``(m+2)-`` located on the planar ``(m+2)``-loop traced from ``minus``
            (``None`` if that loop was not traced or has no branch point there).
        seconds: wall time of the leg.
        others: every folded branch traced from ``m+`` (``folded`` among them).
    """

    loops: int
    planar: C.Branch
    plus: C.SpecialPoint | None = None
    folded: C.Branch | None = None
    minus: C.SpecialPoint | None = None
    junction: C.SpecialPoint | None = None
    seconds: float = 0.0
    others: list = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class Cascade:
    legs: list[CascadeLeg]
    seconds: float

    def points_deg(self) -> dict[str, float]:
        """``{"1+": deg, "3-": deg, ...}`` of the located points (``m-`` from the planar loop
        where it was traced, else from the folded branch)."""
        out = {}
        for leg in self.legs:
            if leg.plus is not None:
                out[f"{leg.loops}+"] = math.degrees(leg.plus.params["gamma"])
            at = leg.junction or leg.minus
            if at is not None:
                out[f"{leg.loops + 2}-"] = math.degrees(at.params["gamma"])
        return out

    def branches(self) -> list[C.Branch]:
        return [b for leg in self.legs for b in (leg.planar, leg.folded) if b is not None]


def _opts(options):
    return {**DEFAULT_OPTIONS, **(options or {})}


def planar_single_loop(scene, gamma_to: float, *, gamma_from: float = math.radians(2.0), params=None,
                       options=None, name: str = "1-loop", path=None) -> C.Branch:
    """The all-``I`` planar single loop from the circle guess at ``gamma_from`` (rad) up to ``gamma_to``."""
    P = scene.problem
    values = {**(params or {}), "gamma": gamma_from}
    # The trace's first correction is Newton at fixed gamma with the continuation kernel
    # itself, so the circle guess needs no separately compiled Newton solve.
    return C.trace(P, np.asarray(scene.start(gamma_from, "circle")), "gamma", params=values,
                   bounds=(gamma_from, gamma_to), name=name, path=path, force=path is not None, **_opts(options))


def _first_bp(branch: C.Branch, *, after_index: int = 0, planar_tol: float | None = None,
              after_gamma: float | None = None):
    for sp in branch.specials("bp"):
        if sp.index <= after_index:
            continue
        if after_gamma is not None and sp.params["gamma"] <= after_gamma:
            continue
        if planar_tol is not None and abs(sp.measures["z_max"]) > planar_tol:
            continue
        return sp
    return None


def switched_lead(branch: C.Branch, label: str, problem, offset: float, bounds, options: dict, points: int,
                  name: str) -> C.Branch:
    """A short trace (``points`` points, no detection) onto the branch born at ``label``.

    The directions of :func:`continuation.switch` (``tangent="secant"``, ``offset``) are tried
    in turn; the first whose lead takes all ``points`` points without failing is returned
    (else the longest; ``ContinuationError`` if none starts). Why: at a double point of D15
    (the 15-ring's ``m+``) the cubic terms of the reduced equations are isotropic, every kernel direction solves them (the switch returns
    rounding's roots and a fixed fan, ``info["isotropic"]``), and next to the continuous family
    of folded states a start may not converge or may stall (at 1+: the first root's corrector
    failed after two points, 0.1 from the point; the fan's first two do not start).
    """
    best, why = None, []
    starts = C.switch(branch, label, problem=problem, tangent="secant", offset=offset)
    for start in starts:
        try:
            lead = C.trace(problem, start, bounds=bounds, name=name,
                           **{**options, "max_points": points, "detect_bps": False})
        except C.ContinuationError as error:  # e.g. the start did not converge onto a branch
            why.append(str(error))
            continue
        if len(lead) >= points and not lead.status.failed:
            return lead
        if best is None or len(lead) > len(best):
            best = lead
    if best is None:
        raise C.ContinuationError(f"no branch could be followed from {label} of {branch.name!r} "
                                  f"({len(starts)} directions: {'; '.join(why) or 'none found'})")
    return best


def _planar_from_junction(P, folded, minus, w_over_t, delta, gamma_hi, opts, name, path, phase=True):
    """The planar loop through the junction ``minus`` of ``folded``, traced up from ``delta`` below it.

    The folded branch meets the planar loop at a fold in ``gamma`` and exists only above
    it, so a Newton solve at ``gamma(minus) - delta`` from the junction state can only
    land on the planar loop; the trace up then passes the junction (a branch point).
    """
    junction = folded.point(minus.index)
    g1 = float(junction.params["gamma"]) - delta
    u = np.asarray(junction.u[:-1] if phase else junction.u)  # the phase-fixed unknowns end with sigma
    return C.trace(P, u, "gamma", params={"w_over_t": w_over_t, "gamma": g1},
                   bounds=(g1, gamma_hi), name=name, path=path, force=path is not None, **opts)


def _junction(planar: C.Branch, minus, delta: float):
    """The branch point of ``planar`` (traced up from ``delta`` below ``minus``) within ``delta`` of
    ``minus`` in ``gamma``, nearest to it: the junction located with the plain problem's ``F_u``."""
    g = float(minus.params["gamma"])
    near = [s for s in planar.specials("bp") if abs(s.params["gamma"] - g) <= delta]
    return min(near, key=lambda s: abs(s.params["gamma"] - g)) if near else None


PLANAR_TOL = 0.1
"""``z_max`` below which a branch point of a folded branch is its arrival at the planar loop.
The phase-fixed branch turns ``z_max ~ h`` off the plane, ``h`` set by where the phase
hyperplane was fixed (the switched lead's last point, a few hundredths off the plane), so the
threshold must sit well above ``h`` and well below the folded branch's ``z_max`` of order 1
elsewhere (the arrivals measured: docs/findings/2026-12-22-exported-kernels.md)."""

PLANAR_STOP = "planar branch point"
"""``info["reason"]`` of the ``end`` point of a folded branch that :func:`_trace_to_planar` ended."""


def _trace_to_planar(X, w0, values, data, direction, bounds, planar_tol, opts, name, path):
    """Trace the folded branch (phase-fixed ``X`` with ``data``, or the plain problem) until its first
    branch point where the ring is planar; the branch then ends there (status ``complete``, an
    ``end`` point with reason :data:`PLANAR_STOP`), so it can be stored like any other."""

    def stop(branch, index):
        return PLANAR_STOP if _first_bp(branch, planar_tol=planar_tol) is not None else None

    return C.trace(X, w0, "gamma", params=values, data=data, bounds=bounds, direction=direction, name=name,
                   path=path, force=path is not None, callback=stop, **opts)


def fold_cascade(scene=None, *, n: int = 15, w_over_t: float = 8.0, max_loops: int = 7,
                 gamma_lo: float = math.radians(2.0), gamma_hi: float = math.pi, planar_tol: float = PLANAR_TOL,
                 offset: float = 0.1, lead_points: int = 6, delta: float = 1e-3, options=None, path=None, first=None,
                 log: Callable[[str], None] | None = None) -> Cascade:
    """The folding cascade of the all-``I`` ring ``scene`` (default ``ring(n, w_over_t)``), without gravity.

    Legs ``m = 1, 3, ..., max_loops``:

    1. the planar ``m``-loop is traced up to ``gamma_hi``; ``m+`` is its first branch point;
    2. :func:`continuation.switch` (``tangent="secant"``) gives the folded directions there;
       ``lead_points`` points are traced from ``offset`` along the first one with the plain
       problem (whose ``F_u`` is singular along the folded branch: its solutions form a
       continuous family), then :func:`continuation.phase.phase_data` at the last one fixes
       the phase and the branch is traced with :func:`continuation.phase.phase_fixed` until
       its first branch point at which the ring is nearly planar (``z_max < planar_tol``), its arrival
       (``CascadeLeg.minus``, ~1e-4 deg off the junction: see the module docstring);
    3. the planar ``(m+2)``-loop is solved at ``gamma(minus) - delta`` from that
       point (below the junction, where the folded branch does not exist) and
       traced up; its branch point within ``delta`` of the arrival is ``(m+2)-``
       (``CascadeLeg.junction``, a double point of the plain problem), and its
       ``(m+2)+`` is its first branch point above the junction.

    With ``path`` every branch is streamed into that HDF5 file; ``first``: an
    already traced planar single loop (e.g. read back from a file).
    """
    scene = scene or ring(n, w_over_t)
    P = scene.problem
    X = phase_fixed(P)
    opts = _opts(options)
    say = log or (lambda s: None)
    t_all = time.perf_counter()
    legs: list[CascadeLeg] = []
    t0 = time.perf_counter()
    planar = first or planar_single_loop(scene, gamma_hi, gamma_from=gamma_lo, params={"w_over_t": w_over_t},
                                         options=opts, path=path)
    m = 1
    while True:
        leg = CascadeLeg(loops=m, planar=planar)
        legs.append(leg)
        # the planar loop starts just below its junction (m-): skip that branch point
        leg.plus = _first_bp(planar, after_gamma=float(planar.params["gamma"][0]) + 2 * delta if m > 1 else None)
        say(f"{m}-loop: {len(planar)} points, {planar.status}; {m}+ at "
            + (f"{math.degrees(leg.plus.params['gamma']):.4f} deg (multiplicity {leg.plus.multiplicity})"
               if leg.plus else "none"))
        if leg.plus is None or m >= max_loops:
            leg.seconds = time.perf_counter() - t0
            break
        lead = switched_lead(planar, leg.plus.label, P, offset, (gamma_lo, gamma_hi), opts, lead_points, f"{m}+ lead")
        last = lead.point(len(lead) - 1)
        values = {"w_over_t": w_over_t, "gamma": float(last.params["gamma"])}
        direction = 1 if last.tangent[-1] >= 0 else -1
        folded = _trace_to_planar(X, np.concatenate([last.u, [0.0]]), values, phase_data(P, last.u, values),
                                  direction, (gamma_lo, gamma_hi), planar_tol, opts, f"{m}-loop folded", path)
        leg.others.append(folded)
        leg.folded, leg.minus = folded, _first_bp(folded, planar_tol=planar_tol)
        say(f"  folded from {m}+ (phase condition): {len(folded)} points, {folded.status}; planar again at "
            + (f"{math.degrees(leg.minus.params['gamma']):.4f} deg (multiplicity {leg.minus.multiplicity})"
               if leg.minus else "none"))
        leg.seconds = time.perf_counter() - t0
        if leg.minus is None:
            break
        t0 = time.perf_counter()
        planar = _planar_from_junction(P, folded, leg.minus, w_over_t, delta, gamma_hi, opts, f"{m + 2}-loop", path)
        leg.junction = _junction(planar, leg.minus, delta)
        say(f"  {m + 2}- on the planar {m + 2}-loop: "
            + (f"{math.degrees(leg.junction.params['gamma']):.7f} deg (multiplicity {leg.junction.multiplicity})"
               if leg.junction else "no branch point there"))
        m += 2
    return Cascade(legs=legs, seconds=time.perf_counter() - t_all)


@dataclasses.dataclass
class GravityRoute:
    """The paper's route onto the folded branch: gravity on, past ``1+``, gravity off.

    Attributes:
        on: the branch continued in ``gamma`` with gravity ``g`` switched on.
        off: the branch continued in ``g`` from ``g_on`` to 0 at ``gamma_off``.
        down: the gravity-free branch traced on from there in ``gamma`` (``None`` if not asked).
        u_off: the gravity-free folded state at ``gamma_off``.
        epsilon_off: its energy.
        minus: the branch point on ``down`` where the ring is nearly planar again (``None`` if
            none): ``3-`` as seen from the phase-fixed branch, good to ~1e-4 deg.
        planar: the planar three-loop traced from ``delta`` below ``minus`` to ``delta`` above it.
        junction: ``3-`` located on ``planar`` (see :class:`CascadeLeg`).
    """

    on: C.Branch
    off: C.Branch
    down: C.Branch | None
    u_off: np.ndarray
    epsilon_off: float
    minus: C.SpecialPoint | None
    seconds: float
    planar: C.Branch | None = None
    junction: C.SpecialPoint | None = None


def _newton_at(P, u, values, what):
    r = newton(P, np.asarray(u), P.param_values(values), tol=1e-12, max_iter=40)
    if not bool(r.converged):
        raise C.ContinuationError(f"{what}: Newton did not converge")
    return np.asarray(r.u)


def gravity_route(*, n: int = 15, w_over_t: float = 8.0, g_on: float = 3e-5, gamma_on: float = math.radians(40.0),
                  gamma_off: float = math.radians(30.0), gamma_lo: float = math.radians(2.0), u_on=None,
                  trace_down: bool = True, planar_tol: float = PLANAR_TOL, delta: float = 1e-3, options=None, path=None,
                  log: Callable[[str], None] | None = None) -> GravityRoute:
    """The paper's route to the out-of-plane branch of the all-``I`` ring.

    On the planar single loop at ``gamma_on`` (below ``1+``; ``u_on`` that state, else
    traced from the circle) gravity ``-g z`` is switched on to ``g_on`` (Newton at
    fixed ``gamma``; ``g_on`` is small); with it on, ``gamma`` is increased. Gravity
    and the clamp (which now carries the ring's weight) break the dihedral symmetry,
    so the pitchfork ``1+`` is unfolded: the continued branch turns at a fold near
    ``1+`` and descends along the (perturbed) folded branch to ``gamma_off`` (a
    bound), where gravity is switched off (continuation in ``g``). The gravity-free
    state is then on the folded branch; with ``trace_down`` it is continued down in
    ``gamma`` to its return to the plane, and ``3-`` is located on the planar
    three-loop traced through it from ``delta`` below (as in :func:`fold_cascade`).

    Raises:
        C.ContinuationError: the branch under gravity did not come back to ``gamma_off``
            (e.g. it kept rising along the planar side of the broken pitchfork:
            try the other sign of ``g_on``), or a Newton solve failed.
    """
    t_all = time.perf_counter()
    say = log or (lambda s: None)
    opts = _opts(options)
    quiet = {**{k: v for k, v in opts.items() if k != "detect_bps"}, "detect_bps": False}
    scene = ring(n, w_over_t, gravity=True)
    P = scene.problem
    if u_on is None:
        planar = planar_single_loop(scene, gamma_on, gamma_from=gamma_lo, params={"w_over_t": w_over_t, "g": 0.0},
                                    options=quiet, name="1-loop (g = 0)")
        u_on = planar.point(len(planar) - 1).u
    u = _newton_at(P, u_on, {"w_over_t": w_over_t, "gamma": gamma_on, "g": g_on}, f"gravity on (g = {g_on})")
    on = C.trace(P, u, "gamma", params={"w_over_t": w_over_t, "gamma": gamma_on, "g": g_on},
                 bounds=(gamma_off, math.pi), name=f"gravity g = {g_on}", path=path, force=path is not None, **quiet)
    end = on.point(len(on) - 1)
    say(f"under gravity g = {g_on}: {len(on)} points, {on.status}, ends at {math.degrees(end.params['gamma']):.3f} deg, "
        f"folds at {[round(math.degrees(f.params['gamma']), 3) for f in on.specials('fold')]}")
    if abs(end.params["gamma"] - gamma_off) > 1e-9:
        raise C.ContinuationError(
            f"under gravity g = {g_on} the branch did not come back to {math.degrees(gamma_off):.3g} deg "
            f"(it ended at {math.degrees(end.params['gamma']):.4g} deg, {on.status}); try g_on = {-g_on}")
    # gravity off by continuation in g: as g -> 0 the state slides along the folded branch's
    # nearly neutral direction (the rotation of the fold pattern around the ring), which a
    # Newton solve at g = 0 from the loaded state cannot follow
    off = C.trace(P, end.u, "g", params={"w_over_t": w_over_t, "gamma": gamma_off, "g": g_on},
                  bounds=(min(0.0, g_on), max(0.0, g_on)), direction=-1 if g_on > 0 else 1, name="gravity off",
                  path=path, force=path is not None, **{**quiet, "max_points": 800})
    last = off.point(len(off) - 1)
    # the landing on g = 0 is re-corrected on the step's hyperplane, which moves g by ~1e-11 along
    # the neutral family; the state is then solved at g = 0 exactly with the phase condition
    if abs(last.params["g"]) > 1e-6 * abs(g_on):
        raise C.ContinuationError(f"switching gravity off stopped at g = {last.params['g']:.6g} ({off.status})")
    free = ring(n, w_over_t)  # the gravity-free ring: same unknowns, no gravity compiled
    F = free.problem
    values = {"w_over_t": w_over_t, "gamma": gamma_off}
    X = phase_fixed(F)
    data = phase_data(F, last.u, values)
    # the first point of a trace is the start corrected at fixed gamma (with the phase data)
    w = C.trace(X, np.concatenate([last.u, [0.0]]), "gamma", params=values, data=data,
                bounds=(gamma_off - 1e-9, gamma_off), direction=-1, name="phase fix", **{**opts, "max_points": 2})
    u_off = np.asarray(w.point(0).u[:-1])
    ms = dict(w.point(0).measures)
    sigma = float(ms["phase_sigma"])
    say(f"gravity off at {math.degrees(gamma_off):.3f} deg: epsilon = {ms['epsilon']:.10g}, theta_14 = "
        f"{math.degrees(ms['theta_14']):.6f} deg, z_max = {ms['z_max']:.4g}, phase sigma = {sigma:.2e}")
    down, minus = None, None
    if trace_down:
        # stopped at its first planar branch point: traced on, the phase-fixed curve runs round closed
        # loops through 1+ and back (1500 points to max_points, 3- passed three times)
        down = _trace_to_planar(X, np.concatenate([u_off, [0.0]]), values, phase_data(F, u_off, values), -1,
                                (gamma_lo, math.pi), planar_tol, opts, "folded (g = 0)", path)
        minus = _first_bp(down, planar_tol=planar_tol)
        say(f"gravity-free folded branch (phase condition): {len(down)} points, {down.status}; planar again at "
            + (f"{math.degrees(minus.params['gamma']):.4f} deg" if minus else "none"))
    planar, junction = None, None
    if minus is not None:
        planar = _planar_from_junction(F, down, minus, w_over_t, delta, float(minus.params["gamma"]) + delta, opts,
                                       "3-loop at 3-", path)
        junction = _junction(planar, minus, delta)
        say("3- on the planar 3-loop: " + (f"{math.degrees(junction.params['gamma']):.7f} deg (multiplicity "
                                           f"{junction.multiplicity})" if junction else "no branch point there"))
    return GravityRoute(on=on, off=off, down=down, u_off=u_off, epsilon_off=float(ms["epsilon"]), minus=minus,
                        seconds=time.perf_counter() - t_all, planar=planar, junction=junction)


def overcurvature_curve(n: int = 15, w_over_t: float = 8.0, *, segments: int = 4, steps: int = 8):
    """``gamma (rad) -> N_b alpha / 180 deg`` from one trace of the isolated bigon's buckled branch.

    The buckled branch born at the bigon's ``B1`` is traced once to 180 deg and
    ``|alpha|`` interpolated linearly in ``gamma`` (``0`` up to ``B1``), instead of
    one trace per ring point as :func:`rodnet.overcurvature.overcurvature` does.
    Returns a vectorised function.
    """
    scene, planar, b1 = _bigon_b1(float(w_over_t), segments, steps)
    if b1 is None:
        return lambda g: np.zeros_like(np.asarray(g, dtype=np.float64))
    start = C.switch(planar, b1.label)[0]
    best = None
    for st in (start, start.reversed()):
        half = C.trace(scene.problem, st, bounds=(b1.params["gamma"], math.pi), name="buckled",
                       **{**DEFAULT_OPTIONS, "detect_bps": False})
        if best is None or half.params["gamma"][-1] > best.params["gamma"][-1]:
            best = half
    g = np.asarray(best.params["gamma"])
    alpha = np.abs(np.asarray(best.measures["alpha"]))
    order = np.argsort(g)
    g, alpha = np.concatenate([[0.0, b1.params["gamma"]], g[order]]), np.concatenate([[0.0, 0.0], alpha[order]])

    def curve(gamma):
        return n * np.interp(np.asarray(gamma, dtype=np.float64), g, alpha) / math.pi

    return curve


def export_summary(path, branches: dict, marked: dict | None = None, extra: dict | None = None) -> None:
    """A small ``.npz`` of solution curves for plotting (no unknowns but at marked points).

    ``branches``: ``{label: Branch}``; stored per branch ``<label>/<name>`` for every
    parameter and measure, and ``<label>/special_{kind,label,index}``. ``marked``:
    ``{name: (u, params)}`` stored as ``marked/<name>/u`` and ``marked/<name>/<param>``.
    ``extra``: further arrays as they are.
    """
    out = {}
    for lab, b in branches.items():
        for k, v in b.params.items():
            out[f"{lab}/{k}"] = np.asarray(v)
        for k, v in b.measures.items():
            out[f"{lab}/{k}"] = np.asarray(v)
        out[f"{lab}/special_kind"] = np.array([s.kind for s in b.special])
        out[f"{lab}/special_label"] = np.array([s.label for s in b.special])
        out[f"{lab}/special_index"] = np.array([s.index for s in b.special], dtype=np.int64)
        out[f"{lab}/special_multiplicity"] = np.array([s.multiplicity for s in b.special], dtype=np.int64)
    for name, (u, params) in (marked or {}).items():
        out[f"marked/{name}/u"] = np.asarray(u)
        for k, v in params.items():
            out[f"marked/{name}/{k}"] = np.asarray(v)
    out.update({k: np.asarray(v) for k, v in (extra or {}).items()})
    np.savez_compressed(path, **out)


def closed_strip_circles(loops=(1, 3, 5), *, w_over_t: float = 8.0, c_range=(0.5, 8.0), segments_per_loop: int = 4,
                         steps: int = 8, options=None, log: Callable[[str], None] | None = None) -> dict[int, C.Branch]:
    """The planar ``m``-covered circles of the closed curved strip traced in ``c = k_n / (2 pi)``.

    Each is exact at every ``c`` (:mod:`rodnet.scenes.closed_strip`); the trace
    locates its out-of-plane branch points ``m-`` (below ``c = m``) and ``m+``
    (above), both double. ``segments_per_loop`` shooting segments per covering
    (the frame turns by ``2 pi m``). Returns ``{m: branch}``.
    """
    say = log or (lambda s: None)
    out = {}
    for m in loops:
        scene = closed_strip(w_over_t, segments=segments_per_loop * m, steps=steps)
        c0 = float(m)  # start on the stress-free circle
        params = {"overcurvature": c0, "w_over_t": w_over_t}
        halves = []
        for direction, bound in ((-1, c_range[0]), (1, c_range[1])):
            halves.append(C.trace(scene.problem, scene.start(c0, loops=m), "overcurvature", params=params,
                                  bounds=(min(c0, bound), max(c0, bound)), direction=direction,
                                  name=f"{m}-loop circle", **_opts(options)))

        b = join_halves(halves[0], halves[1], name=f"{m}-loop circle")
        b.problem = scene.problem
        out[m] = b
        say(f"closed strip, {m}-covered circle: branch points at c = "
            f"{[round(s.params['overcurvature'], 4) for s in b.specials('bp')]} "
            f"(multiplicities {[s.multiplicity for s in b.specials('bp')]})")
    return out


# -- refinement of located points ------------------------------------------------------------------

REFINEMENT_RESOLUTIONS = ((2, 8), (4, 8), (4, 16))
"""``(segments per strip M, Dopri8 steps per segment)`` of :func:`refine_point`, coarse to fine."""


@dataclasses.dataclass(frozen=True)
class RefinedPoint:
    """A branch point located at one shooting resolution.

    Attributes:
        label: the point's name (``"1+"``, ...).
        branch: the branch it is on (``"1-loop"``, ...).
        segments, steps: the resolution (``M`` segments per strip, RK steps per segment).
        n_unknowns: the size of ``u`` at that resolution.
        gamma: the located ``gamma`` (rad); ``nan`` when the window held no branch point.
        multiplicity: its kernel dimension (0 when none was found).
        seconds: wall time of the resample, the Newton solve and the window's trace.
    """

    label: str
    branch: str
    segments: int
    steps: int
    n_unknowns: int
    gamma: float
    multiplicity: int
    seconds: float


def continue_to(scene, u, gamma_from: float, gamma_to: float, *, w_over_t: float = 8.0, options=None) -> np.ndarray:
    """The state of ``scene`` continued in ``gamma`` from ``(u, gamma_from)`` to exactly ``gamma_to`` (rad).

    No branch-point test (the approach to a window need not locate anything); folds are followed.
    """
    if gamma_to == gamma_from:
        return np.asarray(u)
    lo, hi = sorted((gamma_from, gamma_to))
    b = C.trace(scene.problem, np.asarray(u), "gamma", params={"w_over_t": w_over_t, "gamma": gamma_from},
                bounds=(lo, hi), direction=1 if gamma_to > gamma_from else -1, name="approach",
                **{**_opts(options), "detect_bps": False})
    last = b.point(len(b) - 1)
    if abs(last.params["gamma"] - gamma_to) > 1e-9:
        raise C.ContinuationError(f"the approach to {math.degrees(gamma_to):.4f} deg stopped at "
                                  f"{math.degrees(last.params['gamma']):.4f} deg ({b.status})")
    return np.asarray(last.u)


def refine_point(u, gamma_a: float, gamma_b: float, *, label: str, branch: str, source=(2, 8),
                 resolutions=REFINEMENT_RESOLUTIONS, n: int = 15, w_over_t: float = 8.0, locate_tol: float = 1e-10,
                 options=None, log: Callable[[str], None] | None = None) -> list[RefinedPoint]:
    """The first branch point between ``gamma_a`` and ``gamma_b`` (rad) of a planar branch, per resolution.

    ``u`` solves ``ring(n, w_over_t, segments=source[0], steps=source[1])`` at ``gamma_a``.
    For each ``(M, steps)`` of ``resolutions`` it is carried over by
    :meth:`rodnet.shooting.Shooting.resample` (the states at the new segment starts
    integrated from the old ones, the node unknowns copied), corrected by Newton at
    ``gamma_a`` and traced towards ``gamma_b`` with branch points located to
    ``locate_tol`` in ``gamma``: only the short window is traced, so a fine resolution
    costs a few dozen points. The branch must be regular at ``gamma_a`` (Newton lands
    on the same branch because the resolutions differ by ``O(h^8)``).
    """
    say = log or (lambda s: None)
    src = ring(n, w_over_t, segments=source[0], steps=source[1])
    p = src.params(gamma=gamma_a, w_over_t=w_over_t)
    out = []
    for M, steps in resolutions:
        t0 = time.perf_counter()
        tgt = ring(n, w_over_t, segments=M, steps=steps)
        P = tgt.problem
        guess = np.asarray(src.shooting.resample(np.asarray(u), p, tgt.shooting))
        r = newton(P, guess, P.param_values({"w_over_t": w_over_t, "gamma": gamma_a}), tol=1e-12, max_iter=30)
        if not bool(r.converged):
            raise C.ContinuationError(f"{label}: Newton from the resampled state did not converge at M = {M}, "
                                      f"{steps} steps ({math.degrees(gamma_a):.4f} deg)")
        lo, hi = sorted((gamma_a, gamma_b))
        b = C.trace(P, np.asarray(r.u), "gamma", params={"w_over_t": w_over_t, "gamma": gamma_a}, bounds=(lo, hi),
                    direction=1 if gamma_b > gamma_a else -1, name=f"{branch} M={M} steps={steps}",
                    **{**_opts(options), "locate_tol": locate_tol})
        bps = b.specials("bp")
        g = float(bps[0].params["gamma"]) if bps else float("nan")
        out.append(RefinedPoint(label, branch, M, steps, P.n_unknowns, g, bps[0].multiplicity if bps else 0,
                                time.perf_counter() - t0))
        say(f"{label} on {branch}, M = {M}, {steps} steps ({P.n_unknowns} unknowns): "
            + (f"{math.degrees(g):.7f} deg (x{out[-1].multiplicity})" if bps else "no branch point")
            + f", {len(b)} points, {out[-1].seconds:.1f} s")
    return out


# -- rings with O cells ----------------------------------------------------------------------------

ONE_O_CELL = "IIIIIIIIIIIIIIO"
"""The 15-ring with one cell bending outward (paper Figure bigonRingloopingmore (a-c))."""

TWO_O_CELLS = "IIIIIIIOIIIIIIO"
"""Two outward cells dividing the other 13 into runs of 7 and 6 (paper Figure bigonRingloopingmore (d-f))."""

PAPER_ONE_O = {"1": 54.8, "2": 19.4, "3": 103.9, "fold": 54.5, "4": 155.4}
"""The paper's numbered points of the one-O ring (deg, w/t = 8): 1 on the planar single loop, 2 where
its out-of-plane branch meets the planar three-offset-loop branch, 3 on that branch, a fold on the
out-of-plane branch from 3, 4 where the seven-offset-loop branch appears."""

PAPER_TWO_O = {"5": 65.2, "6": 17.7, "7": 166.7, "8": 68.5}
"""The two-O ring's points (deg): 5 on the single loop, 6 where its out-of-plane branch meets the
planar two-offset-loop branch, 7 on that branch, 8 where the out-of-plane branch from 7 meets the
branch continued to 180 deg."""


@dataclasses.dataclass
class OCellLeg:
    """One planar branch of an O-cell ring and the out-of-plane branch born on it.

    Attributes:
        planar: the planar branch, traced up in ``gamma``.
        plus: the branch point where ``folded`` leaves it (``None``: not switched there).
        folded: the out-of-plane branch from ``plus``.
        minus: the first branch point of ``folded`` at which the ring is planar again.
        junction: that point located on the next planar branch (traced from ``minus``), or ``None``.
        phase: whether ``folded`` was traced with :func:`continuation.phase.phase_fixed` (its
            states a continuous family, ``F_u`` singular) or with the plain problem.
        smin: ``s_min / s_max`` of ``F_u`` on the folded branch where that was decided.
        seconds: wall time of the leg.
    """

    planar: C.Branch
    plus: C.SpecialPoint | None = None
    folded: C.Branch | None = None
    minus: C.SpecialPoint | None = None
    junction: C.SpecialPoint | None = None
    phase: bool = False
    smin: float = float("nan")
    seconds: float = 0.0


@dataclasses.dataclass
class OCellCascade:
    """The branches of :func:`o_cell_cascade`: ``legs`` in the order traced, ``seconds`` in all."""

    cells: str
    legs: list[OCellLeg]
    seconds: float

    def rows(self) -> list[tuple[str, str, float, int]]:
        """``(branch, kind, gamma deg, multiplicity)`` of every special point of every traced branch."""
        out = []
        for leg in self.legs:
            for b in (leg.planar, leg.folded):
                if b is None:
                    continue
                out += [(b.name, s.kind, math.degrees(s.params["gamma"]), s.multiplicity) for s in b.special
                        if s.kind in ("bp", "fold")]
        return out


def _relative_smin(problem, u, values) -> float:
    """``s_min / s_max`` of ``F_u`` at ``u``: ~1e-9 or below on a continuous family of solutions."""

    J = np.asarray(jacobian_kernel(problem)(np.asarray(u), as_param_dict(problem.param_values(values))))
    s = np.linalg.svd(J, compute_uv=False)
    return float(s[-1] / s[0])


def o_cell_cascade(cells: str, *, n: int = 15, w_over_t: float = 8.0, legs: int = 2, fold_last: bool = True,
                   skip: tuple[int, ...] = (), near: tuple[float, ...] = (), gamma_start: float = math.radians(30.0), gamma_lo: float = math.radians(2.0),
                   gamma_hi: float = math.pi, planar_tol: float = PLANAR_TOL, offset: float = 0.1, lead_points: int = 6,
                   delta: float = 1e-3, phase: bool = False, folded_points: int = 600, u0=None, options=None,
                   log: Callable[[str], None] | None = None) -> OCellCascade:
    """The folding of a ring with ``O`` cells (pattern ``cells``), without gravity.

    The planar single loop is built by :func:`rodnet.scenes.ring_states.build_state`
    at ``gamma_start`` (or given as ``u0``) and traced up to ``gamma_hi``. Then for each
    of ``legs`` planar branches:

    1. its branch point where the folded branch leaves is the ``skip[k] + 1``-th branch
       point above the branch's start (``skip[k]`` default 0: the first), or, where
       ``near[k]`` (rad) is given, the one nearest to it (with ``O`` cells a planar branch has
       several simple branch points, and the paper numbers one of them);
    2. :func:`continuation.switch` there (``tangent="secant"``, ``offset`` along the first
       direction), ``lead_points`` points with the plain problem, then on (with
       :func:`continuation.phase.phase_fixed` if ``phase``, for a continuous family of
       solutions as on the all-``I`` ring; else the plain problem)
       until its first branch point where the ring is planar (``z_max < planar_tol``), at
       most ``folded_points`` points. ``s_min / s_max`` of ``F_u`` at the last lead point is
       recorded (``OCellLeg.smin``): with one ``O`` cell it is 2e-9 from point 1, yet the
       plain continuation went through (271 points, no stall);
    3. the next planar branch is solved ``delta`` below that junction and traced up.

    The last planar branch is switched at only with ``fold_last``. With an ``O`` cell the
    ring keeps only a mirror symmetry (through the ``O`` cell, for one cell) and the mirror
    in ``z``, so the all-``I`` ring's double points split into pairs of simple ones.
    """
    say = log or (lambda s: None)
    opts = _opts(options)
    t_all = time.perf_counter()
    scene = ring(n, w_over_t)
    P = scene.problem
    X = None
    t0 = time.perf_counter()
    u = np.asarray(u0) if u0 is not None else build_state(n, cells, gamma_start, w_over_t=w_over_t)
    say(f"{cells}: planar state at {math.degrees(gamma_start):.1f} deg ({time.perf_counter() - t0:.0f} s)")
    planar = C.trace(P, u, "gamma", params={"w_over_t": w_over_t, "gamma": gamma_start},
                     bounds=(gamma_start, gamma_hi), name=f"{cells} planar 1", **opts)
    out: list[OCellLeg] = []
    for k in range(legs):
        leg = OCellLeg(planar=planar)
        out.append(leg)
        bps = [s for s in planar.specials("bp") if k == 0 or s.params["gamma"] > planar.params["gamma"][0] + 2 * delta]
        say(f"{planar.name}: {len(planar)} points, {planar.status}; branch points at "
            f"{[round(math.degrees(s.params['gamma']), 4) for s in bps]} deg")
        j = skip[k] if k < len(skip) else 0
        if k < len(near) and bps:  # the branch point nearest to the asked angle
            j = int(np.argmin([abs(s.params["gamma"] - near[k]) for s in bps]))
        if (k == legs - 1 and not fold_last) or len(bps) <= j:
            leg.seconds = time.perf_counter() - t0
            break
        leg.plus = bps[j]
        lead = switched_lead(planar, leg.plus.label, P, offset, (gamma_lo, gamma_hi), opts, lead_points,
                             f"{planar.name} lead")
        last = lead.point(len(lead) - 1)
        values = {"w_over_t": w_over_t, "gamma": float(last.params["gamma"])}
        direction = 1 if last.tangent[-1] >= 0 else -1
        leg.smin = _relative_smin(P, last.u, values)
        leg.phase = phase
        fopts = {**opts, "max_points": folded_points}
        name = f"{cells} folded {k + 1}"
        if leg.phase:
            X = X or phase_fixed(P)
            leg.folded = _trace_to_planar(X, np.concatenate([last.u, [0.0]]), values, phase_data(P, last.u, values),
                                          direction, (gamma_lo, gamma_hi), planar_tol, fopts, name, None)
        else:
            leg.folded = _trace_to_planar(P, np.asarray(last.u), values, None, direction, (gamma_lo, gamma_hi),
                                          planar_tol, fopts, name, None)
        leg.minus = _first_bp(leg.folded, planar_tol=planar_tol)
        say(f"  from {math.degrees(leg.plus.params['gamma']):.4f} deg (s_min/s_max = {leg.smin:.1e}, "
            f"{'phase condition' if leg.phase else 'plain'}): {len(leg.folded)} points, {leg.folded.status}; "
            f"folds {[round(math.degrees(s.params['gamma']), 4) for s in leg.folded.specials('fold')]}; planar again at "
            + (f"{math.degrees(leg.minus.params['gamma']):.4f} deg" if leg.minus else "none"))
        leg.seconds = time.perf_counter() - t0
        if leg.minus is None or k == legs - 1:
            break
        t0 = time.perf_counter()
        planar = _planar_from_junction(P, leg.folded, leg.minus, w_over_t, delta, gamma_hi, opts,
                                       f"{cells} planar {k + 2}", None, phase=leg.phase)
        leg.junction = _junction(planar, leg.minus, delta)
        if k + 1 == legs - 1 and not fold_last:
            out.append(OCellLeg(planar=planar, seconds=time.perf_counter() - t0))
            say(f"{planar.name}: {len(planar)} points, {planar.status}; branch points at "
                f"{[round(math.degrees(s.params['gamma']), 4) for s in planar.specials('bp')]} deg")
            break
    return OCellCascade(cells=cells, legs=out, seconds=time.perf_counter() - t_all)


def one_o_cell(**kw) -> OCellCascade:
    """:func:`o_cell_cascade` of :data:`ONE_O_CELL` as in the paper: switched at its points 1 and 3.

    Two planar branches (the single loop, the three-offset-loop branch) and the
    out-of-plane branches from the branch points nearest to the paper's 1 (54.8 deg) and
    3 (103.9 deg); keywords go to :func:`o_cell_cascade`.
    """
    near = tuple(math.radians(PAPER_ONE_O[k]) for k in ("1", "3"))
    return o_cell_cascade(ONE_O_CELL, **{"legs": 2, "fold_last": True, "near": near, **kw})


def two_o_cells(**kw) -> OCellCascade:
    """:func:`o_cell_cascade` of :data:`TWO_O_CELLS` as in the paper: switched at its points 5 and 7.

    Three planar branches (the single loop, the two-offset-loop branch, the branch from 8
    continued to ``gamma_hi``) and the out-of-plane branches from the branch points nearest
    to the paper's 5 (65.2 deg) and 7 (166.7 deg).
    """
    near = tuple(math.radians(PAPER_TWO_O[k]) for k in ("5", "7"))
    return o_cell_cascade(TWO_O_CELLS, **{"legs": 3, "fold_last": False, "near": near, **kw})


# -- the seven-offset-loop state of the one-O ring ----------------------------------------------------

SEVEN_OFFSET_GAMMA = math.radians(160.0)
"""``gamma`` at which :func:`seven_offset_loops` returns its state (rad)."""


def seven_offset_loops(u_seven_loop, gamma_seven_loop: float, *, gamma: float = SEVEN_OFFSET_GAMMA,
                       gamma_load: float = math.radians(170.0), cell: int = 14, load_bound: float = 40.0,
                       load_points: int = 700, w_over_t: float = 8.0, options=None,
                       log: Callable[[str], None] | None = None) -> np.ndarray:
    """The planar one-``O`` state with seven offset loops of two bigons each, at ``gamma`` (rad).

    The paper's triangle of Figure bigonRingloopingmore (a): fourteen ``I`` cells in seven
    loops joined by the ``O`` cell. Built from the all-``I`` seven-loop ``u_seven_loop``
    (at ``gamma_seven_loop``, e.g. ``marked/d_7-loop_end`` of benchmarks/results/fifteen_cascade.npz,
    the end of :func:`fold_cascade`'s last leg) by a moment homotopy:

    1. the seven-loop is continued in ``gamma`` to ``gamma_load`` (170 deg);
    2. the moment pair of cell ``cell`` alone (``load_cells`` with one ``O``; ``+-load e_z``
       at its two nodes) is continued in ``load`` from 0, increasing first, within
       ``|load| <= load_bound``, at most ``load_points`` points; the loaded branch turns
       back several times (at 170 deg it crosses ``load = 0`` on two all-``I`` states of
       index 2 and 6) and first reads one ``O`` cell at ``load = -11.0``;
    3. at that point the loaded ring is continued in ``gamma`` to ``gamma``;
    4. the load is released: continued in ``load`` first away from 0 (it turns at -11.7 at
       160 deg), then the other way; at each ``load = 0`` crossing Newton on the free ring
       gives an equilibrium, returned if it is planar (``z_max < 1e-10``) and
       :func:`rodnet.scenes.ring.cell_pattern` reads exactly one ``O`` cell (``cell``).

    Raises:
        ContinuationError: a step did not reach its target, or no crossing is the state.
    """
    say = log or (lambda s: None)
    n = 15
    pattern = "I" * cell + "O" + "I" * (n - cell - 1)
    scene = ring(n, w_over_t)
    loaded = ring(n, w_over_t, load_cells=pattern)
    opts = {**_opts(options), "detect_bps": False}
    u = continue_to(scene, u_seven_loop, gamma_seven_loop, gamma_load, w_over_t=w_over_t, options=options)
    b = C.trace(loaded.problem, u, "load", params={"w_over_t": w_over_t, "gamma": gamma_load, "load": 0.0},
                bounds=(-load_bound, load_bound), direction=1, name="moment pair", **{**opts, "max_points": load_points})
    lam = b.params["load"]
    first = next((i for i in range(len(b)) if cell_pattern(
        loaded, b.point(i).u, as_param_dict(loaded.problem.param_values(
            {"w_over_t": w_over_t, "gamma": gamma_load, "load": float(lam[i])}))) == pattern), None)
    if first is None:
        raise C.ContinuationError(f"the moment pair of cell {cell + 1} never turned it outward "
                                  f"({len(b)} points, load {lam.min():.3g}..{lam.max():.3g})")
    load = float(lam[first])
    say(f"cell {cell + 1} outward at load {load:.4f} (row {first} of {len(b)})")
    lo, hi = sorted((gamma_load, gamma))
    bg = C.trace(loaded.problem, b.point(first).u, "gamma", params={"w_over_t": w_over_t, "gamma": gamma_load, "load": load},
                 bounds=(lo, hi), direction=1 if gamma > gamma_load else -1, name="under load", **opts)
    end = bg.point(len(bg) - 1)
    if abs(end.params["gamma"] - gamma) > 1e-9:
        raise C.ContinuationError(f"under load the ring stopped at {math.degrees(end.params['gamma']):.4f} deg ({bg.status})")
    P = scene.problem
    values = P.param_values({"w_over_t": w_over_t, "gamma": gamma})
    p = as_param_dict(values)
    reached = []
    for direction in ((-1, 1) if load < 0 else (1, -1)):  # away from 0 first
        br = C.trace(loaded.problem, end.u, "load", params={"w_over_t": w_over_t, "gamma": gamma, "load": load},
                     bounds=(-load_bound, load_bound), direction=direction, name="release",
                     **{**opts, "max_points": load_points})
        for i, v in zero_load_states(P, br, "load", values):
            if v is None:
                continue
            got = cell_pattern(scene, v, p)
            z = float(P.eval_measures(v, p)["z_max"])
            say(f"release {direction:+d}: load = 0 at row {i}: {got}, z_max {z:.2e}")
            if got == pattern and z < 1e-10:
                return v
            reached.append(f"{got} (z_max {z:.2g})")
    raise C.ContinuationError(f"releasing the moment pair at {math.degrees(gamma):.2f} deg reached "
                              f"{', '.join(reached) or 'no load = 0 crossing'}, not {pattern}")
