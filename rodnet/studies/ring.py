"""Studies of the 6-bigon ring (paper section 7): Table 1 and the three-loop pitchfork.

:func:`three_loop_table` reproduces Table 1: the intersection angle at which the
three-loop state of a 6-bigon ring gains stability, for several ``w/t``, by
two-parameter continuation in ``(gamma, w/t)`` of the branch point "0" found on
the three-loop branch at ``w/t = 8``, and the critical overcurvature
``N_b alpha / 180 deg`` from the isolated bigon (:mod:`rodnet.overcurvature`).

The branch point is *double*: the three loops are exchanged by a rotation of
order 3 (a shift by two cells), whose 2-dimensional representation carries the
kernel, so ``det F_u`` touches zero without changing sign; the eigenvalue test
finds it, and the locus follows it with the two-vector bordering of
:func:`continuation.locus.augmented_problem` (``multiplicity=2``).
"""

from __future__ import annotations

import math
import time

import continuation as C
from rodnet.overcurvature import overcurvature
from rodnet.scenes.ring import ring
from rodnet.study import DEFAULT_OPTIONS

__all__ = ["three_loop_pitchfork", "three_loop_table", "TABLE1_W_OVER_T", "TABLE1_PAPER"]

TABLE1_W_OVER_T = (20.0, 16.0, 12.0, 8.0, 4.0, 2.0, 1.75, 1.5, 1.0)
TABLE1_PAPER = {  # w/t: (critical angle deg, critical overcurvature) as printed in the paper
    20.0: (43.96, 1.5190), 16.0: (44.72, 1.5253), 12.0: (45.98, 1.5336), 8.0: (48.46, 1.5425),
    4.0: (55.64, 1.5122), 2.0: (68.20, 1.1397), 1.75: (71.36, 0.8834), 1.5: (75.32, 0.0), 1.0: (88.30, 0.0),
}


def three_loop_pitchfork(scene=None, *, w_over_t: float = 8.0, window_deg=(40.0, 56.0), options=None):
    """Trace the three-loop branch of ``scene`` (default ``ring(6, w_over_t)``) over
    ``window_deg`` and return ``(branch, special point)`` of its branch point "0"."""
    scene = scene or ring(6, w_over_t)
    g0, g1 = (math.radians(v) for v in window_deg)
    opts = {**DEFAULT_OPTIONS, **(options or {})}
    params = scene.problem.param_values({"gamma": g0, "w_over_t": w_over_t})
    branch = C.trace(scene.problem, scene.start(g0, "three-loop"), "gamma", params=params,
                     bounds=(g0, g1), name="three-loop", **opts)
    bps = branch.specials("bp")
    if not bps:
        raise C.ContinuationError(
            f"no branch point on the three-loop branch between {window_deg[0]} and {window_deg[1]} deg (w/t = {w_over_t})"
        )
    return branch, bps[0]


def three_loop_table(w_values=TABLE1_W_OVER_T, *, segments: int = 2, steps: int = 8, reference: float = 8.0,
                     with_overcurvature: bool = True, log=None) -> list[dict]:
    """Table 1: one row per ``w/t`` in ``w_values``.

    Each row: ``w_over_t``, ``gamma`` (rad), ``gamma_deg``, ``overcurvature``
    (``None`` unless ``with_overcurvature``), ``multiplicity`` of the branch point.
    The branch point is located on the three-loop branch at ``w/t = reference``
    and followed to the other values by :func:`continuation.locus_values`
    (upward and downward legs from the reference).
    """
    scene = ring(6, reference, segments=segments, steps=steps)
    t0 = time.perf_counter()
    branch, bp = three_loop_pitchfork(scene, w_over_t=reference)
    if log:
        log(f"three-loop branch point at w/t = {reference}: {math.degrees(bp.params['gamma']):.6f} deg "
            f"(multiplicity {bp.multiplicity}), {time.perf_counter() - t0:.1f} s")
    up = sorted(v for v in w_values if v > reference)
    down = sorted((v for v in w_values if v < reference), reverse=True)
    found = {reference: bp.params["gamma"]} if reference in w_values else {}
    opts = dict(ds=0.1, ds_max=1.0, tol=1e-11, max_points=400)
    for legs in (up, down):
        if legs:
            t0 = time.perf_counter()
            points = C.locus_values(branch, bp.label, "w_over_t", legs, problem=scene.problem, **opts)
            for v, pt in zip(legs, points):
                found[v] = pt.params["gamma"]
            if log:
                log(f"locus to w/t = {legs}: {time.perf_counter() - t0:.1f} s")
    rows = []
    for v in w_values:
        g = found[v]
        oc = overcurvature(6, g, v) if with_overcurvature else None
        rows.append({"w_over_t": v, "gamma": g, "gamma_deg": math.degrees(g), "overcurvature": oc,
                     "multiplicity": bp.multiplicity})
    return rows
