"""The 15-bigon ring's folding without gravity, and the closed naturally curved strip (paper section 6.2).

The planar single loop's out-of-plane pitchfork 1+ is double, so det B keeps its sign there;
the eigenvalue test must find it. Ours: 43.552 deg (M = 2, 8 steps) against the paper's printed
43.4; the folded branch returns to the plane (3-) at 11.708 deg against the paper's 12.0, reached
both by switching at 1+ and by the paper's gravity route (agreeing to 5e-5 deg). We do not explain
the 0.15 / 0.29 deg differences away: with gravity g = 3e-5 the broken pitchfork turns at 43.23 deg,
so a gravity-based location of 1+ depends on g. The closed strip's 1+ is at k_n / (2 pi) = 4.842,
the paper's 4.84.

The gravity-free folded states form a continuous family at fixed gamma (F_u singular along the
branch); they are traced with a phase condition (continuation.phase.phase_fixed).
"""

import math

import numpy as np
import pytest

import continuation as C
from continuation.newton import newton
from continuation.problem import as_param_dict
from continuation.phase import phase_data, phase_fixed
from continuation.switch import ISOTROPIC_FAN, secant_tangent
from rodnet.material import rigidity_ratios
from rodnet.network import NetworkError
from rodnet.scenes.closed_strip import circle_energy, closed_strip
from rodnet.scenes.ring import ring
from rodnet.study import DEFAULT_OPTIONS

ONE_PLUS_DEG = 43.5521  # M = 2, 8 steps; 43.5521199 at M = 4 (benchmarks/fifteen_refinement.py)


@pytest.fixture(scope="module")
def strip():
    return closed_strip(8.0, segments=4)


@pytest.fixture(scope="module")
def strip_single_loop(strip):
    P = strip.problem
    return C.trace(P, strip.start(4.0), "overcurvature", params={"overcurvature": 4.0, "w_over_t": 8.0},
                   bounds=(4.0, 5.5), name="1-loop", **DEFAULT_OPTIONS)


@pytest.fixture(scope="module")
def ring15():
    return ring(15, 8.0)


@pytest.fixture(scope="module")
def single_loop(ring15):
    """The planar all-I single loop of the 15-ring from 2 to 46 deg (no gravity compiled)."""
    P = ring15.problem
    g0 = math.radians(2.0)
    r = newton(P, ring15.start(g0, "circle"), P.param_values({"gamma": g0}), tol=1e-12, max_iter=40)
    assert bool(r.converged)
    b = C.trace(P, np.asarray(r.u), "gamma", params={"gamma": g0, "w_over_t": 8.0},
                bounds=(g0, math.radians(46.0)), name="1-loop", **DEFAULT_OPTIONS)
    b.problem = P
    return b


def test_closed_strip_circles_are_exact(strip):
    a = rigidity_ratios(8.0)[0]
    for loops, c in ((1, 0.7), (1, 4.84), (3, 2.5), (3, 3.0)):
        d = strip.describe(strip.start(c, loops=loops), strip.params(overcurvature=c))  # one compiled call
        assert d["residual_max"] <= 1e-10
        assert d["epsilon"] == pytest.approx(circle_energy(a, c, loops), rel=1e-10, abs=1e-12)
    with pytest.raises(NetworkError, match="odd number of loops"):
        strip.start(1.0, loops=2)


def test_closed_strip_single_loop_folds_at_4_84(strip_single_loop):
    b = strip_single_loop
    assert b.status == "complete"
    (bp,) = b.specials("bp")
    # double by the shift symmetry of the circle: the determinant keeps its sign
    assert bp.multiplicity == 2 and bp.info["det_changes"] is False
    assert bp.params["overcurvature"] == pytest.approx(4.84, abs=0.005)  # the paper's printed digits
    # the branch is the planar circle: energy 2 pi^2 a (1 - c)^2 at every point, no z
    a = rigidity_ratios(8.0)[0]
    np.testing.assert_allclose(b.measures["epsilon"], circle_energy(a, b.params["overcurvature"], 1), rtol=1e-9)
    assert np.max(b.measures["z_max"]) < 1e-8


def test_phase_condition_traces_a_family_of_solutions():
    """F(u) = (|u|^2 - lam) u has the circle |u|^2 = lam as solutions at fixed lam (F_u = 2 u u^T,
    singular along it); with the phase condition fixed at u = (1, 0) the continuation in lam follows
    u = (sqrt(lam), 0) exactly, with multiplier sigma = 0."""
    P = C.Problem(residual=lambda u, p: (u @ u - p["lam"]) * u, n_unknowns=2, params={"lam": 1.0},
                  measures={"u1": lambda u, p: u[0]})
    u0 = np.array([1.0, 0.0])
    d = phase_data(P, u0, {"lam": 1.0})
    assert abs(d["phase_r"][1]) == pytest.approx(1.0, abs=1e-12)  # the kernel: the circle's tangent
    X = phase_fixed(P)
    b = C.trace(X, np.array([1.0, 0.0, 0.0]), "lam", params={"lam": 1.0}, data=d, bounds=(1.0, 4.0),
                **{**DEFAULT_OPTIONS, "detect_bps": False})
    assert b.status == "complete" and b.params["lam"][-1] == pytest.approx(4.0, abs=1e-12)
    np.testing.assert_allclose(b.measures["u1"], np.sqrt(b.params["lam"]), atol=1e-10)
    assert np.max(np.abs(b.measures["phase_sigma"])) < 1e-12


def test_fifteen_ring_1plus_is_found_without_gravity(single_loop):
    b = single_loop
    assert b.status == "complete" and b.problem.description.get("gravity") is None
    (bp,) = b.specials("bp")
    assert bp.multiplicity == 2 and bp.info["det_changes"] is False
    assert math.degrees(bp.params["gamma"]) == pytest.approx(ONE_PLUS_DEG, abs=1e-3)
    assert math.degrees(bp.params["gamma"]) == pytest.approx(43.4, abs=0.2)  # the paper, see the docstring
    # planar up to the point
    assert np.max(np.abs(b.measures["theta_14"][: bp.index])) < 1e-6


@pytest.mark.slow
def test_switch_uses_the_branch_tangent_at_1plus(single_loop, ring15):
    """At a located branch point B is singular and the stored tangent is not the branch's; the
    switch takes it from a central secant of two nearby solutions: a null vector of F_z there,
    aligned with the tangents of the neighbouring points."""
    import jax.numpy as jnp

    from continuation.kernels import kernels_for

    b, P = single_loop, ring15.problem
    bp = b.specials("bp")[0]
    pt = b.point(bp.index)
    t = secant_tangent(P, b, bp.index)
    assert t is not None
    z0 = np.concatenate([pt.u, [pt.params["gamma"]]])
    fz = np.asarray(kernels_for(P, "gamma").jac_z(jnp.asarray(z0), P.inputs({"w_over_t": 8.0})))
    assert np.linalg.norm(fz @ t) < 1e-6 * np.linalg.norm(fz, 2)
    for k in (bp.index - 1, bp.index + 1):
        assert t @ b.point(k).tangent > 0.99


@pytest.mark.slow
def test_switching_at_1plus_leaves_the_plane(single_loop, ring15):
    starts = C.switch(single_loop, single_loop.specials("bp")[0].label, problem=ring15.problem, tangent="secant",
                      offset=0.1)
    # a double point of the dihedral group D15: the quadratic part of the reduced equations
    # vanishes on the kernel, so the switch solves the cubic ones. D15's cubic terms are isotropic
    # (its 2-dimensional representation is broken only at order 14): every direction of the kernel
    # plane solves them; the switch says so and returns the rounding's roots, then its fixed fan.
    # Each direction leaves the plane.
    assert ISOTROPIC_FAN <= len(starts) <= 2 * ISOTROPIC_FAN
    assert all(s.info["reduced"] == "cubic" and s.info["isotropic"] for s in starts)
    for start in starts[:2]:
        b = C.trace(ring15.problem, start, bounds=(math.radians(2.0), math.pi), name="folded",
                    **{**DEFAULT_OPTIONS, "max_points": 6, "detect_bps": False})
        assert b.measures["z_max"][-1] > 5e-3


THREE_MINUS_DEG = 11.7078  # where the phase-fixed folded branch turns near the plane: 11.70774 (gravity), 11.70785 (switch)
THREE_MINUS_PLANAR_DEG = 11.7077321  # 3- on the planar 3-loop (double; the cascade's trace, M = 2, 8 steps)


@pytest.fixture(scope="module")
def gravity():
    from rodnet.studies.fifteen import gravity_route

    return gravity_route()


@pytest.mark.slow
def test_gravity_route_breaks_1plus_and_reaches_the_folded_branch(gravity):
    """The paper's route: g = 3e-5 on at 40 deg, gamma up past 1+ (the broken pitchfork turns at a
    fold just below the perfect one), down to 30 deg, g off; the gravity-free folded branch then
    returns to the plane at 3-."""
    (fold,) = gravity.on.specials("fold")
    assert 42.5 < math.degrees(fold.params["gamma"]) < ONE_PLUS_DEG
    assert gravity.on.measures["z_max"][-1] > 1.0  # folded at 30 deg
    # switching gravity off slides the state along the neutral family at constant energy
    eps = gravity.off.measures["epsilon"]
    assert np.ptp(eps[len(eps) // 2:]) < 1e-8
    assert gravity.minus is not None
    assert math.degrees(gravity.minus.params["gamma"]) == pytest.approx(THREE_MINUS_DEG, abs=2e-4)
    assert np.max(np.abs(gravity.down.measures["phase_sigma"])) < 1e-7  # solutions of the plain problem
    # 3- itself, on the planar 3-loop: a double point of the plain problem
    assert gravity.junction is not None and gravity.junction.multiplicity == 2
    assert math.degrees(gravity.junction.params["gamma"]) == pytest.approx(THREE_MINUS_PLANAR_DEG, abs=1e-5)


@pytest.mark.slow
def test_cascade_without_gravity_agrees_with_the_gravity_route(gravity):
    from rodnet.studies.fifteen import fold_cascade

    c = fold_cascade(max_loops=3)
    pts = c.points_deg()
    assert pts["1+"] == pytest.approx(ONE_PLUS_DEG, abs=1e-3)
    # the same 3-, reached from 1+ by the switch and by the paper's gravity route, each located on
    # the planar 3-loop traced from where its folded branch arrived (those arrivals differ by 1.1e-4
    # deg: each phase-fixed branch turns where its phase hyperplane stops cutting the orbit)
    assert c.legs[0].junction is not None and c.legs[0].junction.multiplicity == 2
    assert pts["3-"] == pytest.approx(math.degrees(gravity.junction.params["gamma"]), abs=1e-5)
    assert math.degrees(c.legs[0].minus.params["gamma"]) == pytest.approx(pts["3-"], abs=2e-4)
    assert pts["3-"] == pytest.approx(12.0, abs=0.35)  # the paper's 12.0 (see the module docstring)


@pytest.mark.slow
def test_1plus_is_converged_in_the_shooting_resolution():
    """1+ located on the planar single loop at M = 2 and M = 4 segments per strip (8 Dopri8 steps
    each, the state carried over by Shooting.resample): measured 43.5521198 and 43.5521199 deg
    (benchmarks/fifteen_refinement.py), so the 0.15 deg against the paper's 43.4 is not a
    discretisation error of ours. Tolerance 1e-5 deg: a hundred times the measured change."""
    from rodnet.studies.fifteen import continue_to, refine_point

    scene = ring(15, 8.0)
    P, g0 = scene.problem, math.radians(2.0)
    r = newton(P, scene.start(g0, "circle"), P.param_values({"gamma": g0}), tol=1e-12, max_iter=40)
    u = continue_to(scene, r.u, g0, math.radians(42.0))
    coarse, fine = refine_point(u, math.radians(42.0), math.radians(45.0), label="1+", branch="1-loop",
                                resolutions=((2, 8), (4, 8)))
    assert coarse.multiplicity == fine.multiplicity == 2
    assert math.degrees(coarse.gamma) == pytest.approx(ONE_PLUS_DEG, abs=1e-3)
    assert math.degrees(fine.gamma) == pytest.approx(math.degrees(coarse.gamma), abs=1e-5)


ONE_O_BPS_DEG = (39.8589, 54.7512)  # the planar single loop of IIIIIIIIIIIIIIO, M = 2, 8 steps
ONE_O_POINT_2_DEG = 19.3757  # its out-of-plane branch from 54.7512 meets the planar three-offset-loop branch
ONE_O_THREE_OFFSET_BP_DEG = 34.9463  # the three-offset-loop branch's next branch point (benchmarks/fifteen_ring.py, O1)


@pytest.mark.slow
def test_one_o_cell_splits_the_double_point_and_folds_to_three_offset_loops():
    """With one O cell the ring keeps a mirror symmetry only: the all-I double point 1+ (43.55 deg)
    is replaced by two simple branch points on the planar single loop, 39.86 and 54.75 deg (the
    paper's point 1 at 54.8); the out-of-plane branch born at 54.75 returns to the plane at 19.38
    deg (the paper's point 2 at 19.4), at a fold in gamma, on the planar three-offset-loop branch,
    where 2 is located again (the junction) with that branch's next branch point 34.95 below 60 deg.
    About 10 min (the state's build 4-5)."""
    from rodnet.scenes.ring_states import build_state
    from rodnet.studies.fifteen import ONE_O_CELL, PAPER_ONE_O, o_cell_cascade

    u = build_state(15, ONE_O_CELL, math.radians(30.0))
    c = o_cell_cascade(ONE_O_CELL, u0=u, legs=2, fold_last=False, skip=(1,), gamma_hi=math.radians(60.0))
    leg, three = c.legs
    bps = leg.planar.specials("bp")
    assert [round(math.degrees(s.params["gamma"]), 4) for s in bps] == pytest.approx(ONE_O_BPS_DEG, abs=1e-3)
    assert all(s.multiplicity == 1 and s.info["det_changes"] for s in bps)
    assert math.degrees(leg.plus.params["gamma"]) == pytest.approx(PAPER_ONE_O["1"], abs=0.1)
    assert np.max(leg.folded.measures["z_max"]) > 1.0  # out of plane between the two points
    assert leg.minus is not None and leg.minus.measures["z_max"] < 0.02
    assert math.degrees(leg.minus.params["gamma"]) == pytest.approx(ONE_O_POINT_2_DEG, abs=1e-3)
    assert math.degrees(leg.minus.params["gamma"]) == pytest.approx(PAPER_ONE_O["2"], abs=0.1)
    # 2 on the planar branch: the folded branch arrives 1.9e-6 deg from it (19.3756877 against 19.3756896)
    assert leg.junction is not None and leg.junction.multiplicity == 1
    assert math.degrees(leg.junction.params["gamma"]) == pytest.approx(math.degrees(leg.minus.params["gamma"]),
                                                                       abs=2e-4)
    assert np.max(three.planar.measures["z_max"]) < 1e-4
    assert [round(math.degrees(s.params["gamma"]), 4) for s in three.planar.specials("bp")] == pytest.approx(
        [ONE_O_POINT_2_DEG, ONE_O_THREE_OFFSET_BP_DEG], abs=1e-3)


TWO_O_POINTS_DEG = {"5": 65.2100, "6": 17.6587, "7": 166.7299, "8": 68.5488}  # M = 2, 8 steps; 6, 8 on the planar branches


@pytest.mark.slow
def test_two_o_cells_fold_through_points_5_to_8():
    """IIIIIIIOIIIIIIO (runs of 7 and 6 I cells between the O cells): the planar single loop's branch
    point 5, its out-of-plane branch back in the plane at 6 (planar two-offset-loop branch), that
    branch's point 7, the out-of-plane branch from 7 in the plane again at 8, and the planar branch
    there continued to 180 deg with no further branch point, as in the paper (65.2, 17.7, 166.7,
    68.5 deg). About 5 min (the state's build 2-5)."""
    from rodnet.studies.fifteen import PAPER_TWO_O, TWO_O_CELLS, o_cell_cascade

    c = o_cell_cascade(TWO_O_CELLS, legs=3, fold_last=False,
                       near=(math.radians(PAPER_TWO_O["5"]), math.radians(PAPER_TWO_O["7"])))
    first, second, third = c.legs
    # 6 and 8 located on the planar branches; the folded branches arrive at 17.658637 and 68.5487635,
    # at a fold in gamma, 5.6e-5 and 7.2e-5 deg from these
    got = {"5": first.plus, "6": first.junction, "7": second.plus, "8": second.junction}
    for leg in (first, second):
        assert math.degrees(leg.minus.params["gamma"]) == pytest.approx(math.degrees(leg.junction.params["gamma"]),
                                                                        abs=2e-4)
    for k, sp in got.items():
        assert sp is not None and sp.multiplicity == 1, k
        assert math.degrees(sp.params["gamma"]) == pytest.approx(TWO_O_POINTS_DEG[k], abs=1e-3), k
        assert math.degrees(sp.params["gamma"]) == pytest.approx(PAPER_TWO_O[k], abs=0.1), k
    for leg in (first, second):
        assert np.max(leg.folded.measures["z_max"]) > 0.5 and leg.minus.measures["z_max"] < 0.02
    assert third.planar.status == "complete" and third.planar.params["gamma"][-1] == pytest.approx(math.pi)
    # the last planar branch: no branch point but its junction with the out-of-plane branch
    assert [round(math.degrees(s.params["gamma"]), 3) for s in third.planar.specials("bp")] == [
        pytest.approx(TWO_O_POINTS_DEG["8"], abs=1e-3)]
    assert np.max(third.planar.measures["z_max"]) < 1e-4


SEVEN_OFFSET_DEG = {"bp below 160": 134.6682}  # M = 2, 8 steps; traced 160 -> 38 deg (benchmarks/fifteen_ring.py, O1)
SEVEN_OFFSET_EPSILON_160 = 207.668  # the built state's energy at 160 deg


@pytest.mark.slow
def test_seven_offset_loops_state_has_no_special_point_near_155():
    """The one-O ring's planar seven-offset-loop state (two bigons a loop, joined by the O cell),
    built at 160 deg from the all-I seven-loop (stored by benchmarks/fifteen_ring.py --part X) by
    the moment pair of cell 15, traced down in gamma: its first special point below 160 deg is a
    simple branch point at 134.668 deg, not the paper's 4 (155.4; |ours - 155.4| = 20.7 deg), and
    nothing lies between. About 3.5 min (197 s here)."""
    from pathlib import Path

    from rodnet.studies.fifteen import ONE_O_CELL, SEVEN_OFFSET_GAMMA, seven_offset_loops

    data = np.load(Path(__file__).parents[1] / "benchmarks" / "results" / "fifteen_cascade.npz")
    u7, g7 = data["marked/d_7-loop_end/u"], float(data["marked/d_7-loop_end/gamma"])
    scene = ring(15, 8.0)
    P = scene.problem
    params = {"w_over_t": 8.0, "gamma": SEVEN_OFFSET_GAMMA}
    u = seven_offset_loops(u7, g7)
    p = as_param_dict(P.param_values(params))
    from rodnet.scenes.ring import cell_pattern

    assert cell_pattern(scene, u, p) == ONE_O_CELL
    assert float(np.max(np.abs(P.residual(u, p)))) < 1e-9
    assert float(P.eval_measures(u, p)["epsilon"]) == pytest.approx(SEVEN_OFFSET_EPSILON_160, abs=1e-3)
    b = C.trace(P, u, "gamma", params=params, bounds=(math.radians(130.0), SEVEN_OFFSET_GAMMA), direction=-1,
                name="seven offset loops", **DEFAULT_OPTIONS)
    assert b.status == "complete"
    specials = [s for s in b.special if s.kind in ("bp", "fold")]
    assert [s.kind for s in specials] == ["bp"] and specials[0].multiplicity == 1
    assert math.degrees(specials[0].params["gamma"]) == pytest.approx(SEVEN_OFFSET_DEG["bp below 160"], abs=1e-3)
    assert np.max(b.measures["z_max"]) < 1e-6
