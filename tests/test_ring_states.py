"""Named states of the 6-bigon ring, w/t = 8, built automatically (slow: several minutes each).

The paper's w/t = 8 angles sit 0.005-0.01 deg below ours throughout (fold 1: printed 16.00,
ours 16.0066; the three-loop branch point: 48.46 against 48.4704), while its Table 1 rows for
other w/t match ours to every printed digit; ours are converged to 1e-5 deg under refinement
(segments 2 -> 4, steps 8 -> 16; benchmarks/ring.py). The tests compare with the printed values
to 0.015 deg and with our converged values to 1e-3 deg. The IIIIIO_1,2 fold is 98.2004746 deg
(paper 98.21) and the ISIIIO fold 53.0705976 deg (paper 53.11), both unchanged to 1e-7 deg from
(segments, steps) = (2, 8) to (4, 16) (benchmarks/ring.py, Table E); the ISIIIO test allows the
paper 0.05 deg. Run times: docs/findings/test-run-times.md.
"""

import math

import numpy as np
import pytest

import continuation as C
from continuation.problem import as_param_dict
from rodnet.scenes.ring import cell_pattern, ring
from rodnet.scenes.ring_states import build_state
from rodnet.study import DEFAULT_OPTIONS

pytestmark = pytest.mark.slow

ISIIIO_FOLD = 53.0706
"""Our ISIIIO fold (deg) at the default accuracy; the paper prints 53.11 (see test_isiiio_fold)."""


def _trace(cells, g_deg, lo_deg, hi_deg, direction):
    scene = ring(6, 8.0)
    g = math.radians(g_deg)
    u = build_state(6, cells, g, w_over_t=8.0)
    assert cell_pattern(scene, u, as_param_dict(scene.problem.param_values({"gamma": g}))) == cells
    return scene, C.trace(scene.problem, u, "gamma", params={"gamma": g, "w_over_t": 8.0},
                          bounds=(math.radians(lo_deg), math.radians(hi_deg)), direction=direction, name=cells,
                          **{**DEFAULT_OPTIONS, "max_points": 400})


def _first(branch, kind):
    return math.degrees(branch.specials(kind)[0].params["gamma"])


def test_iiiiio_fold_and_pitchforks():
    _, down = _trace("IIIIIO", 60.0, 10.0, 60.0, -1)
    assert _first(down, "fold") == pytest.approx(16.0066, abs=1e-3)
    assert abs(_first(down, "fold") - 16.00) < 0.015
    _, up = _trace("IIIIIO", 60.0, 60.0, 130.0, 1)
    bps = [math.degrees(s.params["gamma"]) for s in up.specials("bp")]
    assert bps[0] == pytest.approx(98.7872, abs=1e-3) and abs(bps[0] - 98.78) < 0.015
    assert bps[-1] == pytest.approx(124.1339, abs=1e-3)


@pytest.mark.parametrize("cells, fold, printed", [("IOIIIO", 22.7355, 22.73), ("IIOIIO", 13.3587, 13.35)])
def test_two_outward_cells_folds(cells, fold, printed):
    scene, down = _trace(cells, 60.0, 5.0, 60.0, -1)
    got = _first(down, "fold")
    assert got == pytest.approx(fold, abs=1e-3) and abs(got - printed) < 0.015
    _, up = _trace(cells, 60.0, 60.0, 180.0, 1)
    assert up.specials("bp") == [] and up.specials("fold") == []  # stable up to 180 deg: nothing on the way
    end = up.point(len(up) - 1)
    assert cell_pattern(scene, end.u, as_param_dict(end.params)) == cells


def test_iiiiio_pair_fold():
    """IIIIIO_1,2 (the O cell out of plane, a mirror pair) from the subcritical branch point 98.7872 deg
    down to their fold (paper 98.21 deg) and back up; the halves are mirror images (theta_5, z)."""
    scene = ring(6, 8.0)
    g = math.radians(110.0)
    p = as_param_dict(scene.problem.param_values({"gamma": g}))
    u1, u2 = (build_state(6, name, g, w_over_t=8.0) for name in ("IIIIIO_1", "IIIIIO_2"))
    th = [float(scene.problem.measures["theta_5"](u, p)) for u in (u1, u2)]
    assert float(scene.problem.measures["z_max"](u1, p)) > 1e-2 and th[0] == pytest.approx(-th[1], abs=1e-8)
    assert abs(th[0]) > 1e-3
    b = C.trace(scene.problem, u1, "gamma", params={"gamma": g, "w_over_t": 8.0},
                bounds=(math.radians(95.0), g), direction=-1, name="IIIIIO_1", **{**DEFAULT_OPTIONS, "max_points": 400})
    fold = _first(b, "fold")
    assert fold == pytest.approx(98.2005, abs=1e-3) and abs(fold - 98.21) < 0.015


def test_isiiio_fold():
    """ISIIIO (one O cell of IOIIIO driven into S): stable at 60 deg, fold (paper 53.11 deg) on the way down."""
    import rodnet

    scene, down = _trace("ISIIIO", 60.0, 40.0, 60.0, -1)
    got = _first(down, "fold")
    # the paper's 53.11 is 0.04 deg above ours; the refinement (benchmarks/ring.py, Table D/F)
    # keeps ours: we compare with ours to 1e-3 and with the printed value to 0.05
    assert got == pytest.approx(ISIIIO_FOLD, abs=1e-3) and abs(got - 53.11) < 0.05
    first = down.point(0)
    assert rodnet.stability(scene, (first.u, first.params)).index == 0


T2_FOLD = 10.8287
"""Our T2 fold 6 (deg) at the default accuracy (paper 10.8)."""

T2_PITCHFORK = 77.8871
"""Our T2 pitchfork 5 (deg): planar IIIIOO gains stability there (paper 77.9)."""


def test_t2_pair_and_planar_branch():
    """T2: below pitchfork 5 one of the stable mirror pair out of plane (born at the branch point of
    planar IIIIOO), down to its fold 6; above it the planar, doubly symmetric IIIIOO (stable)."""
    import rodnet

    scene = ring(6, 8.0)
    g = math.radians(60.0)
    params = {"gamma": g, "w_over_t": 8.0}
    p = as_param_dict(scene.problem.param_values(params))
    u = build_state(6, "T2", g, w_over_t=8.0)
    assert float(scene.problem.measures["z_max"](u, p)) > 0.1  # out of plane
    assert cell_pattern(scene, u, p) == "IIIIOO"
    assert rodnet.stability(scene, (u, params)).index == 0
    down = C.trace(scene.problem, u, "gamma", params=params, bounds=(math.radians(5.0), g), direction=-1,
                   name="T2", detect_bps=False, **{**DEFAULT_OPTIONS, "max_points": 400, "max_folds": 1})
    fold = _first(down, "fold")
    assert fold == pytest.approx(T2_FOLD, abs=1e-3) and abs(fold - 10.8) < 0.05
    up = C.trace(scene.problem, u, "gamma", params=params, bounds=(g, math.radians(100.0)), direction=1, name="T2",
                 **{**DEFAULT_OPTIONS, "max_points": 200, "max_bps": 1})
    bp = _first(up, "bp")
    assert bp == pytest.approx(T2_PITCHFORK, abs=1e-3) and abs(bp - 77.9) < 0.05
    # the pair turns at its pitchfork: the branch point is the fold F1 (where B is singular), located
    # to the tolerance (it was 2.6e-5 deg above F1, within a bracket of 5e-3 deg)
    (sp,) = up.specials("bp")
    assert up.specials("fold") and abs(bp - _first(up, "fold")) < 1e-9 and "fold" in sp.info["located"]
    assert sp.info["located_within"] <= DEFAULT_OPTIONS["locate_tol"] * max(1.0, sp.params["gamma"])
    g_hi = math.radians(110.0)
    u_hi = build_state(6, "T2", g_hi, w_over_t=8.0)
    p_hi = as_param_dict(scene.problem.param_values({"gamma": g_hi}))
    assert float(scene.problem.measures["z_max"](u_hi, p_hi)) < 1e-10  # planar above the pitchfork
    assert rodnet.stability(scene, (u_hi, {"gamma": g_hi, "w_over_t": 8.0})).index == 0


T3_PITCHFORKS = (46.5821, 83.1443)
"""Our T3 pitchforks 6 and 7 (deg) at the default accuracy (paper 46.6 and 83.1)."""


def test_t3_branches_and_no_fold_near_zero():
    """T3: the C2-symmetric branch (below pitchfork 6) is stable from 30 deg through gamma = 0 with no
    fold (the paper prints a fold 7 at 0.0017 deg); it splits at pitchfork 6 into pairs that rejoin
    planar IIIOOO at pitchfork 7; IIIOOO is stable above it."""
    import rodnet

    scene = ring(6, 8.0)

    def at(g_deg):
        g = math.radians(g_deg)
        return g, {"gamma": g, "w_over_t": 8.0}, build_state(6, "T3", g, w_over_t=8.0)

    g, params, u = at(30.0)
    p = as_param_dict(scene.problem.param_values(params))
    assert float(scene.problem.measures["z_max"](u, p)) > 0.1
    assert rodnet.stability(scene, (u, params)).index == 0
    down = C.trace(scene.problem, u, "gamma", params=params, bounds=(math.radians(-1.0), g), direction=-1,
                   name="T3", detect_bps=False, **{**DEFAULT_OPTIONS, "max_points": 300})
    end = down.point(len(down) - 1)
    assert down.specials("fold") == [] and abs(math.degrees(end.params["gamma"]) + 1.0) < 1e-9
    near0 = down.point(int(np.argmin(np.abs(down.params["gamma"]))))
    assert abs(math.degrees(near0.params["gamma"])) < 0.1
    assert rodnet.stability(scene, (near0.u, near0.params)).index == 0
    up = C.trace(scene.problem, u, "gamma", params=params, bounds=(g, math.radians(50.0)), direction=1, name="T3",
                 **{**DEFAULT_OPTIONS, "max_points": 200, "max_bps": 1})
    bp6 = _first(up, "bp")
    assert bp6 == pytest.approx(T3_PITCHFORKS[0], abs=1e-3) and abs(bp6 - 46.6) < 0.05
    # located within the bracket it reports (it was 46.58263988, 3.1e-4 deg high: the location loop
    # stopped at the first failed correction beside the point). Here the bracket closes to 1.9e-8 rad,
    # not 1e-8: closer to the point the corrector's bordered matrix is too singular to converge, and
    # the point says so
    sp6 = up.specials("bp")[0]
    tol = DEFAULT_OPTIONS["locate_tol"] * max(1.0, sp6.params["gamma"])
    assert sp6.info["located_within"] <= 3 * tol
    assert sp6.info["located_within"] <= tol or "did not close" in sp6.info["located"], sp6.info
    g, params, u = at(60.0)  # one of the pairs
    assert rodnet.stability(scene, (u, params)).index == 0
    up = C.trace(scene.problem, u, "gamma", params=params, bounds=(g, math.radians(90.0)), direction=1, name="T3",
                 **{**DEFAULT_OPTIONS, "max_points": 200, "max_bps": 1})
    bp7 = _first(up, "bp")
    assert bp7 == pytest.approx(T3_PITCHFORKS[1], abs=1e-3) and abs(bp7 - 83.1) < 0.05
    g, params, u = at(110.0)
    p = as_param_dict(scene.problem.param_values(params))
    assert float(scene.problem.measures["z_max"](u, p)) < 1e-10 and cell_pattern(scene, u, p) == "IIIOOO"
    assert rodnet.stability(scene, (u, params)).index == 0


def test_iooioo_double_point_is_located_where_f_u_loses_rank_two():
    # IOOIOO gains stability at a double branch point 0.0035 deg above a simple one (33.8130).
    # The two smallest singular values of F_u vanish together, linearly at 4.4e-4 per degree,
    # between 33.81646 and 33.81656 deg (a fine scan in 1e-4 deg steps: 3.1e-8 and 1.2e-8 there).
    # Bisection on eigenvalue counts used to stop 5.7e-4 deg short (33.81596, both singular
    # values 2.5e-7): next to the point the corrector from the step's start failed, and the
    # search returned its bracket's end; with the corrector retried, the counts of the non-normal
    # bordered matrix still changed 1e-4..3e-4 deg away, depending on the step. The located point
    # is now polished to the minimum of the second singular value of F_u (Tracer.polish_multiple).
    # Below 1e-7 means within ~2e-4 deg of the point.
    scene, branch = _trace("IOOIOO", 36.0, 33.0, 36.0, -1)
    doubles = [s for s in branch.specials("bp") if s.multiplicity == 2 and abs(_deg(s) - 33.8165) < 0.01]
    assert len(doubles) == 1, [(s.label, s.multiplicity, _deg(s)) for s in branch.specials("bp")]
    (bp,) = doubles
    pt = branch.point(bp.index)
    P = scene.problem
    fu = np.asarray(P.jac_u(pt.u, P.inputs(P.param_values(dict(pt.params)))))
    sv = np.linalg.svd(fu, compute_uv=False)
    assert sv[-2] < 1e-7, (_deg(bp), sv[-3:])
    assert sv[-3] > 1e-6  # the next one (the simple point's) stays apart: a double point, not triple
    assert abs(_deg(bp) - 33.8165) < 1e-4  # inside the scan's bracket [33.81646, 33.81656], +- its step
    assert abs(_deg(bp) - 33.8) < 0.05  # the paper's pitchfork 33.8


def _deg(s):
    return math.degrees(s.params["gamma"])
