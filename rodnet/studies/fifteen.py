r"""Folding of a bigon ring by a cascade of out-of-plane pitchforks (paper section 6.2).

The planar ``m``-covered loop of an ``n``-cell ring (``m = 1, 3, 5, ...``) loses
stability at a pitchfork ``m+`` where a pair of out-of-plane branches (mirror
images in ``z``, ``theta_<n-1> -> -theta_<n-1>``) is born; continued *down* in
``gamma`` that branch returns to the plane at ``(m+2)-``, on the planar
``(m+2)``-covered loop, which is then continued up to its own ``(m+2)+``, and
so on (paper Figure bigonRinglooping).

The ring's dihedral symmetry makes the out-of-plane pitchforks of the planar
loops *double* (the kernel carries a 2-dimensional representation of the
rotation by one cell), so ``det B`` does not change sign there: AUTO-07P missed
``1+`` and the paper broke the symmetry with a small gravity. Here the
eigenvalue test of :func:`continuation.trace` finds the points directly and
:func:`continuation.switch` leaves them along the reduced (cubic) bifurcation
equations; :func:`gravity_route` repeats the paper's route for comparison.

A leg of the cascade is identified by physics, not by its position in a list:

* ``m+`` is the first branch point of the planar ``m``-loop above its start;
* ``(m+2)-`` is the first branch point of the out-of-plane branch at which the
  ring is planar again (``z_max`` below ``planar_tol``);
* the planar ``(m+2)``-loop leaves ``(m+2)-`` along the direction of
  :func:`continuation.switch` farthest from the arriving tangent, oriented to
  increasing ``gamma``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

import continuation as C
from continuation.newton import newton
from rodnet.scenes.ring import ring
from rodnet.study import DEFAULT_OPTIONS

__all__ = ["CascadeLeg", "Cascade", "planar_single_loop", "fold_cascade", "PAPER_ALL_I"]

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
        minus: the branch point ``(m+2)-`` where ``folded`` is planar again (or ``None``).
        seconds: wall time of the leg.
        others: every folded branch traced from ``m+`` (``folded`` among them).
    """

    loops: int
    planar: C.Branch
    plus: C.SpecialPoint | None = None
    folded: C.Branch | None = None
    minus: C.SpecialPoint | None = None
    seconds: float = 0.0
    others: list = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class Cascade:
    legs: list[CascadeLeg]
    seconds: float

    def points_deg(self) -> dict[str, float]:
        """``{"1+": deg, "3-": deg, ...}`` of the located points."""
        out = {}
        for leg in self.legs:
            if leg.plus is not None:
                out[f"{leg.loops}+"] = math.degrees(leg.plus.params["gamma"])
            if leg.minus is not None:
                out[f"{leg.loops + 2}-"] = math.degrees(leg.minus.params["gamma"])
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
    r = newton(P, scene.start(gamma_from, "circle"), P.param_values(values), tol=1e-12, max_iter=40)
    if not bool(r.converged):
        raise C.ContinuationError(f"Newton did not converge from the circle guess at {math.degrees(gamma_from):.3g} deg")
    return C.trace(P, np.asarray(r.u), "gamma", params=values, bounds=(gamma_from, gamma_to), name=name,
                   path=path, force=path is not None, **_opts(options))


def _first_bp(branch: C.Branch, *, after_index: int = 0, planar_tol: float | None = None):
    for sp in branch.specials("bp"):
        if sp.index <= after_index:
            continue
        if planar_tol is not None and abs(sp.measures["z_max"]) > planar_tol:
            continue
        return sp
    return None


def _neighbour_tangent(branch: C.Branch, i: int) -> np.ndarray:
    """Unit mean of the tangents of the points beside row ``i`` (the stored one if it has none)."""
    nb = [branch.point(j).tangent for j in (i - 1, i + 1) if 0 <= j < len(branch)]
    t = np.sum(nb, axis=0) if nb else np.asarray(branch.point(i).tangent)
    return t / np.linalg.norm(t)


def switch_starts(branch: C.Branch, label: str, problem) -> list[C.BranchStart]:
    """:func:`continuation.switch` at ``label`` with the branch tangent taken from the neighbours.

    At a located branch point ``B`` is singular, so the tangent stored with the
    point is not the branch's (on the 15-ring's ``1+`` it made an angle of 69 deg
    with both neighbours' tangents, and the double-point switch then mixed the
    planar tangent into the kernel and returned a direction back along the planar
    branch). The mean of the unit tangents of the two neighbouring points is
    the branch tangent to second order in the step; :func:`branch_directions`
    projects it on the kernel of ``F_z``.
    """
    from continuation.switch import branch_directions

    sp = branch.find(label)
    i = sp.index
    pt = branch.point(i)
    t0 = _neighbour_tangent(branch, i)
    z0 = np.concatenate([pt.u, [pt.params[branch.param]]])
    dirs = branch_directions(problem, branch.param, z0, t0, dict(pt.params), sp.multiplicity)
    return [C.BranchStart(z=z0, direction=d, param=branch.param, params=dict(pt.params), parent=branch.name,
                          parent_point=i, label=label, on_branch=True, info={**info, "tangent": "neighbours"})
            for d, info in dirs]


def _away_from(starts: list[C.BranchStart], tangent: np.ndarray) -> C.BranchStart:
    """The start whose direction is farthest from ``tangent`` (the other branch of a crossing)."""
    return min(starts, key=lambda s: abs(float(np.asarray(s.direction) @ tangent)))


def fold_cascade(scene=None, *, n: int = 15, w_over_t: float = 8.0, max_loops: int = 7,
                 gamma_lo: float = math.radians(2.0), gamma_hi: float = math.pi, planar_tol: float = 1e-6,
                 options=None, path=None, first=None, log: Callable[[str], None] | None = None) -> Cascade:
    """The folding cascade of the all-``I`` ring ``scene`` (default ``ring(n, w_over_t)``).

    Legs ``m = 1, 3, ..., max_loops``; the last planar loop is traced to
    ``gamma_hi`` (its ``plus`` is then whatever branch point it has there, or
    ``None``). With ``path`` every branch is streamed into that HDF5 file;
    ``first``: an already traced planar single loop (e.g. read back from a file).
    """
    scene = scene or ring(n, w_over_t)
    P = scene.problem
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
        leg.plus = _first_bp(planar)
        say(f"{m}-loop: {len(planar)} points, {planar.status}; {m}+ at "
            + (f"{math.degrees(leg.plus.params['gamma']):.4f} deg (multiplicity {leg.plus.multiplicity})"
               if leg.plus else "none"))
        if leg.plus is None or m >= max_loops:
            leg.seconds = time.perf_counter() - t0
            break
        # a double point of the dihedral group gives two kinds of folded branch (two
        # isotropy subgroups); each is traced and the first that returns to the plane is kept
        for k, start in enumerate(switch_starts(planar, leg.plus.label, P)):
            folded = C.trace(P, start, bounds=(gamma_lo, gamma_hi), name=f"{m}-loop folded {k}", path=path,
                             force=path is not None, **opts)
            leg.others.append(folded)
            minus = _first_bp(folded, planar_tol=planar_tol)
            say(f"  folded {k} from {m}+: {len(folded)} points, {folded.status}; planar again at "
                + (f"{math.degrees(minus.params['gamma']):.4f} deg" if minus else "none"))
            if minus is not None:
                leg.folded, leg.minus = folded, minus
                break
        if leg.minus is not None:
            say(f"  {m + 2}- at {math.degrees(leg.minus.params['gamma']):.4f} deg (multiplicity {leg.minus.multiplicity})")
        leg.seconds = time.perf_counter() - t0
        if leg.minus is None:
            break
        t0 = time.perf_counter()
        arrive = _neighbour_tangent(leg.folded, leg.minus.index)
        start = _away_from(switch_starts(leg.folded, leg.minus.label, P), arrive)
        if start.direction[-1] < 0:
            start = start.reversed()
        m += 2
        planar = C.trace(P, start, bounds=(gamma_lo, gamma_hi), name=f"{m}-loop", path=path,
                         force=path is not None, **opts)
    return Cascade(legs=legs, seconds=time.perf_counter() - t_all)
