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
from rodnet.studies.ring_stability import interval_pieces, stable_intervals, state_interval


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


def test_a_pair_stopped_past_the_pitchfork_where_it_rejoins_its_parent_ends_there():
    # a bifurcated pair traced upwards, stable all along, stopped just past the branch point
    # where it rejoins its parent (option max_bps): the interval ends at that branch point,
    # not at the last point written (which lies a little back down, on the mirror half)
    g = np.concatenate([np.linspace(110.0, 124.0, 29), [124.13, 124.12, 124.10]])
    bp_row = 29
    br = _branch(g, lambda x: 0, [(bp_row, "bp", 1)], set(range(0, len(g), 4)) | {bp_row - 1, bp_row + 1, len(g) - 1})
    br.add_special(SpecialPoint(kind="end", label="END", index=len(g) - 1,
                                params={"gamma": math.radians(g[-1])}, measures={}, info={"reason": "max_bps"}))
    (iv,) = stable_intervals(br)
    assert iv.upper.what == "bp" and iv.upper.label == "B1"
    assert abs(iv.upper.gamma_deg - 124.13) < 1e-12
    # without the stop reason the run simply reaches the end of the branch
    br2 = _branch(g, lambda x: 0, [(bp_row, "bp", 1)], set(range(0, len(g), 4)) | {len(g) - 1})
    (iv2,) = stable_intervals(br2)
    assert iv2.upper.what == "end" and abs(iv2.upper.gamma_deg - 124.10) < 1e-12


def _stopped_at_bp(g, bp_row):
    """Upward, stable all along, stopped just past a branch point (option max_bps)."""
    br = _branch(g, lambda x: 0, [(bp_row, "bp", 1)], set(range(0, len(g), 4)) | {bp_row - 1, bp_row + 1})
    br.add_special(SpecialPoint(kind="end", label="END", index=len(g) - 1,
                                params={"gamma": math.radians(g[-1])}, measures={}, info={"reason": "max_bps"}))
    return br


def test_a_state_followed_through_two_supercritical_pitchforks_joins_the_stable_runs():
    # T3's pattern: a branch stable from its fold up to a pitchfork (46.58), the pair born
    # there stable up to the pitchfork where it merges into a planar branch (83.14), and the
    # planar branch stable from there to 180. Each followed leg starts at the branch point,
    # where the discrete index is ambiguous (here 1, on purpose).
    down = _branch(np.linspace(30.0, 1.0, 59), lambda x: 0 if x > 2.0 else 1, [(56, "fold", 1)],
                   set(range(0, 59, 5)) | {55, 57})
    up = _stopped_at_bp(np.concatenate([np.linspace(30.0, 46.5, 34), [46.58, 46.59, 46.60]]), 34)
    g2 = np.concatenate([[46.58], np.linspace(46.7, 83.0, 40), [83.14, 83.13, 83.12]])
    pair = _stopped_at_bp(g2, 41)
    pair.set_stability(0, 1)
    g3 = np.concatenate([[83.14], np.linspace(84.0, 180.0, 30)])
    planar = _branch(g3, lambda x: 0, [], set(range(0, len(g3), 3)) | {len(g3) - 1})
    planar.set_stability(0, 1)
    result = {"down": down, "up": up, "up2": pair, "up3": planar}
    lower, upper = state_interval(result)
    assert lower.what == "fold" and abs(lower.gamma_deg - down.params["gamma"][56] * 180 / math.pi) < 1e-9
    assert upper.what == "end" and abs(upper.gamma_deg - 180.0) < 1e-12
    assert [leg for leg, _ in interval_pieces(result)] == ["down", "up", "up2", "up3"]
    # a followed leg that is unstable where it starts does not join: the interval ends at the pitchfork
    unstable = _branch(g3, lambda x: 1, [], set(range(0, len(g3), 3)))
    lower, upper = state_interval({**result, "up3": unstable})
    assert upper.what == "bp" and abs(upper.gamma_deg - 83.14) < 1e-12
    assert [leg for leg, _ in interval_pieces({**result, "up3": unstable})] == ["down", "up", "up2"]


def test_a_followed_leg_may_read_index_1_only_right_next_to_its_pitchfork():
    # next to the pitchfork the discrete index is ambiguous: index 1 within JOIN_WINDOW
    # (0.05 deg) of the start still joins; index 1 farther out means the leg is not the
    # state's continuation
    up = _stopped_at_bp(np.concatenate([np.linspace(30.0, 46.5, 34), [46.58, 46.59, 46.60]]), 34)
    g2 = np.concatenate([[46.58, 46.581, 46.583], np.linspace(46.7, 83.0, 40), [83.14, 83.13, 83.12]])
    near = _stopped_at_bp(g2, 43)
    for row in (0, 1, 2):
        near.set_stability(row, 1)
    lower, upper = state_interval({"down": None, "up": up, "up2": near})
    assert upper.what == "bp" and abs(upper.gamma_deg - 83.14) < 1e-12
    far = _stopped_at_bp(g2, 43)
    for row in (0, 1, 2, 3, 4):
        far.set_stability(row, 1)  # row 4: 46.7 + 0.93 deg, beyond the window
    lower, upper = state_interval({"down": None, "up": up, "up2": far})
    assert upper.what == "bp" and abs(upper.gamma_deg - 46.58) < 1e-12
