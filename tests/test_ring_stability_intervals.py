"""Stable intervals along a branch (rodnet.studies.ring_stability): each end at the located
special point where the index of the second variation changes.

The branches here are built point by point from a one-parameter family whose index is
known in closed form -- the stability logic is what is tested, not a ring (the ring's
intervals are a slow reproduction: benchmarks/ring_stability.py, notebooks/02_six_ring.ipynb).
"""

from __future__ import annotations

import math

import numpy as np

from continuation.branch import Branch, Point, SpecialPoint
from rodnet.studies.ring_stability import stable_intervals, state_interval


def _branch(gammas_deg, index_of, specials, evaluated):
    """A branch through ``gammas_deg`` with ``index_of(gamma)`` known at the rows in
    ``evaluated`` and the special points ``specials`` = [(row, kind, multiplicity)]."""
    br = Branch("gamma", ("gamma",), (), 1, name="test", units={"gamma": "rad"})
    for i, g in enumerate(gammas_deg):
        stab = index_of(g) if i in evaluated else -1
        br.append(Point(u=np.zeros(1), params={"gamma": math.radians(g)}, measures={}, tangent=np.zeros(2),
                        stability=stab))
    for k, (row, kind, mult) in enumerate(specials):
        br.add_special(SpecialPoint(kind=kind, label=f"{kind[0].upper()}{k + 1}", index=row,
                                    params={"gamma": math.radians(gammas_deg[row])}, measures={}, multiplicity=mult))
    return br


def test_interval_ends_at_located_points_and_index_off_by_resolution():
    g = np.linspace(60.0, 10.0, 101)  # traced downwards, 0.5 deg apart
    bp_row, fold_row = 60, 90  # a simple branch point at 30 deg, a fold at 15 deg
    exact = lambda x: 0 if x > g[bp_row] else (1 if x > g[fold_row] else 2)
    every = set(range(0, 101, 7)) | {bp_row - 1, bp_row + 1, fold_row - 1, fold_row + 1}
    br = _branch(g, exact, [(bp_row, "bp", 1), (fold_row, "fold", 1)], every)
    (iv, *rest) = stable_intervals(br)
    assert not rest
    assert iv.lower.what == "end" and abs(iv.lower.gamma_deg - 60.0) < 1e-12
    assert iv.upper.what == "bp" and iv.upper.width == 0.0
    assert abs(iv.upper.gamma_deg - g[bp_row]) < 1e-12
    # the discrete index seen on the wrong side of the branch point (one row below it
    # still 0): the change is put at the located point of matching multiplicity, and the
    # distance it was moved is recorded
    late = lambda x: 0 if x >= g[bp_row + 1] - 1e-9 else exact(x)
    br = _branch(g, late, [(bp_row, "bp", 1), (fold_row, "fold", 1)], every | {bp_row})
    (iv,) = stable_intervals(br)
    assert iv.upper.what == "bp" and abs(iv.upper.gamma_deg - g[bp_row]) < 1e-12
    assert abs(math.degrees(iv.upper.width) - 0.5) < 1e-9
    lower, upper = state_interval({"down": br, "up": None})
    assert lower == iv.upper and upper is None


def test_no_located_point_leaves_a_bracket():
    g = np.linspace(60.0, 10.0, 101)
    exact = lambda x: 0 if x > 30.0 else 1
    br = _branch(g, exact, [], set(range(0, 101, 10)))
    (iv,) = stable_intervals(br)
    assert iv.upper.what == "bracket" and abs(iv.upper.gamma_deg - 30.0) <= 2.5
    assert abs(math.degrees(iv.upper.width) - 5.0) < 1e-9
