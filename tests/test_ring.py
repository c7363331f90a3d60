"""The bigon ring (paper section 6): kinematics, exact states, the 6-ring's three-loop pitchfork."""

import math

import numpy as np
import pytest

import continuation as C
from continuation.newton import newton
from continuation.problem import as_param_dict
from rodnet.network import NetworkError
from rodnet.scenes.ring import cell_pattern, ring, ring_network
from rodnet.material import AspectRatio, rigidity_ratios
from rodnet.study import DEFAULT_OPTIONS


@pytest.fixture(scope="module")
def ring6():
    return ring(6, 8.0)


def test_ring_counts_unknowns_like_the_paper():
    for n in (2, 6, 15):
        net = ring_network(n, AspectRatio("w_over_t"))
        # 14 per strip (28 n) + 3 Euler angles per free node: 31 n - 3 (paper section 6.1)
        assert 14 * net.n_strips + net.n_node_unknowns == 31 * n - 3
        counts = {c["node"]: (c["unknowns"], c["conditions"]) for c in net.counts()}
        assert counts[str(n)] == (28, 28) and counts["1"] == (31, 31)
    with pytest.raises(NetworkError, match="n >= 2"):
        ring_network(1, AspectRatio("w_over_t"))


def test_three_loop_state_is_exact_and_spherical(ring6):
    P = ring6.problem
    for gdeg in (1.0, 45.0, 90.0, 179.0):
        g = math.radians(gdeg)
        u = ring6.start(g, "three-loop")
        p = as_param_dict(P.param_values({"gamma": g}))
        assert float(np.max(np.abs(np.asarray(P.residual(u, p))))) <= 1e-12
        X, _ = ring6.centerlines(u, p, 17)
        # every centerline point on the sphere of radius 1/pi centred at (0, 1/pi, 0)
        r = np.linalg.norm(X - np.array([0.0, 1.0 / math.pi, 0.0]), axis=-1)
        np.testing.assert_allclose(r, 1.0 / math.pi, atol=1e-12)
    with pytest.raises(ValueError, match="even number"):
        ring(5, 8.0).start(0.5, "three-loop")


def test_three_loop_branch_and_its_double_pitchfork(ring6):
    """k1 = pi, k2 = tau = 0 along the branch, constant energy; pitchfork '0' (paper 48.46 deg) is double."""
    P = ring6.problem
    g0, g1 = math.radians(40.0), math.radians(56.0)
    b = C.trace(P, ring6.start(g0, "three-loop"), "gamma", params={"gamma": g0, "w_over_t": 8.0},
                bounds=(g0, g1), name="three-loop", **DEFAULT_OPTIONS)
    assert b.status == "complete"
    (bp,) = b.specials("bp")
    # the three loops' 3-fold symmetry keeps it double: the determinant does not change sign
    assert bp.multiplicity == 2
    assert math.degrees(bp.params["gamma"]) == pytest.approx(48.4704, abs=5e-4)
    sh = ring6.shooting
    for i in range(0, len(b), 5):
        pt = b.point(i)
        Y = np.asarray(sh.sample(pt.u, as_param_dict(pt.params), np.linspace(0, 1, 9)))
        np.testing.assert_allclose(Y[..., 3], math.pi, atol=1e-10)
        np.testing.assert_allclose(Y[..., 4:6], 0.0, atol=1e-10)
    eps = b.measures["epsilon"]
    assert np.ptp(eps) < 1e-10
    # epsilon = 0.5 * 12 strips * a * pi^2
    assert eps[0] == pytest.approx(6 * rigidity_ratios(8.0)[0] * math.pi**2, rel=1e-10)


def test_all_inward_ring_has_no_branch_point_up_to_180(ring6):
    P = ring6.problem
    g0 = math.radians(2.0)
    r = newton(P, ring6.start(g0, "circle"), P.param_values({"gamma": g0}), tol=1e-12, max_iter=30)
    assert bool(r.converged)
    b = C.trace(P, np.asarray(r.u), "gamma", params={"gamma": g0, "w_over_t": 8.0}, bounds=(g0, math.pi),
                name="IIIIII", **DEFAULT_OPTIONS)
    assert b.status == "complete" and b.params["gamma"][-1] == pytest.approx(math.pi, abs=1e-12)
    assert b.specials("bp") == [] and b.specials("fold") == []
    assert np.max(np.abs(b.measures["theta_5"])) < 1e-10 and np.max(b.measures["z_max"]) < 1e-10
    assert np.max(b.measures["mu_max"]) < 1e-12
    for i in (0, len(b) // 2, len(b) - 1):
        pt = b.point(i)
        assert cell_pattern(ring6, pt.u, as_param_dict(pt.params)) == "IIIIII"


def test_ring_cli_refuses_bad_states(capsys):
    from rodnet.cli import main

    assert main(["trace", "ring", "--cells", "IIXIIO", "--from", "60", "--to", "61", "--out", "unused.h5"]) == 2
    assert "unknown letters" in capsys.readouterr().err
    assert main(["trace", "ring", "--n", "6", "--cells", "IIO", "--from", "60", "--to", "61", "--out", "unused.h5"]) == 2
    assert "3 cells but the ring has n = 6" in capsys.readouterr().err
    assert main(["trace", "bigon", "--cells", "IIO", "--from", "60", "--to", "61", "--out", "unused.h5"]) == 2
    assert "options of the ring scene" in capsys.readouterr().err


def test_resample_carries_a_solution_to_a_finer_discretisation():
    from rodnet.scenes.bigon import bigon

    coarse, fine = bigon(2.0, segments=2, steps=8), bigon(2.0, segments=4, steps=8)
    g = math.radians(30.0)
    u = coarse.start(g)
    p = as_param_dict(coarse.problem.param_values({"gamma": g}))
    v = coarse.shooting.resample(u, p, fine.shooting)
    # the planar start is exact: the resampled states are the exact ones at the finer starts
    np.testing.assert_allclose(np.asarray(v), np.asarray(fine.start(g)), atol=1e-12)


def test_three_loop_gains_stability_at_its_double_branch_point(ring6):
    """The paper: the three-loop state is stable on [48.46, 180] deg. Index of the second variation
    below (two unstable directions: the double point) and above the located 48.4704 deg."""
    import rodnet

    for g_deg, index in ((44.0, 2), (53.0, 0)):
        g = math.radians(g_deg)
        r = rodnet.stability(ring6, (ring6.start(g, "three-loop"), {"gamma": g, "w_over_t": 8.0}))
        assert r.index == index, (g_deg, r.index, r.eigenvalues[:4])


@pytest.mark.slow
def test_iiiiio_branch_point_is_located_to_its_tolerance(ring6):
    """IIIIIO's branch point near 98.787 deg (w/t = 8) met its location tolerance only on some paths:
    tracing 97 -> 100 deg it came out 1.35e-5 deg low (60 -> 130: 6e-6), where ``locate_tol`` asks
    for 1e-8 rad (5.7e-7 deg). The reference is independent of the tracer: Newton solves at fixed
    gamma and bisection on the sign of numpy's det F_u, to 1e-9 deg or until Newton at a fixed angle
    stops converging beside the point (there a bracket of ~2e-8 deg)."""
    from rodnet.scenes.ring_states import build_state

    P = ring6.problem
    g0 = math.radians(97.0)
    u0 = build_state(6, "IIIIIO", g0, w_over_t=8.0)
    branch = C.trace(P, u0, "gamma", params={"gamma": g0, "w_over_t": 8.0}, bounds=(g0, math.radians(100.0)),
                     direction=1, **{**DEFAULT_OPTIONS, "max_bps": 1})
    (bp,) = branch.specials("bp")
    g_bp = bp.params["gamma"]
    tol = DEFAULT_OPTIONS["locate_tol"] * max(1.0, g_bp)
    assert bp.multiplicity == 1 and bp.info["located_within"] <= tol, bp.info
    # the out-of-plane pair IIIIIO_1,2 is born here: the mode is antisymmetric under the mirror
    assert bp.info["plane"] == "out-of-plane" and bp.info["parity_residual"] < 1e-4, bp.info

    def det_sign(u, g_deg):
        """``(u, sign det F_u)`` at ``g_deg`` by Newton to 1e-12 from ``u``; ``(None, None)`` if it fails."""
        g = math.radians(g_deg)
        p = P.inputs(P.param_values({"gamma": g, "w_over_t": 8.0}))
        res = newton(P, u, {"gamma": g, "w_over_t": 8.0}, tol=1e-12)
        if not bool(res.converged):
            return None, None
        return np.asarray(res.u), np.linalg.slogdet(np.asarray(P.jac_u(np.asarray(res.u), p)))[0]

    lo, hi = math.degrees(g_bp) - 1e-4, math.degrees(g_bp) + 1e-4
    u_lo, s_lo = det_sign(branch.point(bp.index).u, lo)
    _, s_hi = det_sign(u_lo, hi)
    assert s_lo is not None and s_hi is not None and s_lo * s_hi < 0  # the bracket holds the sign change
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        u_mid, s_mid = det_sign(u_lo, mid)
        if s_mid is None:
            # within ~2e-8 deg of the pitchfork F_u is too near singular for Newton at a fixed angle
            # to reach 1e-12 (it stalls at ~1e-9): the reference ends there, far inside the tolerance
            assert hi - lo < 0.1 * math.degrees(tol), (lo, hi)
            break
        if s_mid == s_lo:
            lo, u_lo = mid, u_mid
        else:
            hi = mid
    assert abs(math.degrees(g_bp) - 0.5 * (lo + hi)) < math.degrees(tol), (math.degrees(g_bp), lo, hi)


def test_named_state_scene_shares_the_ring_problem_and_starts_on_the_state(ring6):
    """``--cells`` builds :func:`rodnet.scenes.ring_states.ring_state`: the plain ring's problem
    (so its compiled kernels), whose ``start(gamma)`` is the named state -- here the exact
    three-loop state, so the reference is ``ring6.start(gamma, "three-loop")`` -- and whose
    ``start(gamma, state)`` is the plain ring's."""
    from rodnet.scenes import build_scene
    from rodnet.scenes.ring_states import ring_state

    gamma = math.radians(40.0)
    named = build_scene("ring", n=6, w_over_t=8.0, cells="three-loop")
    assert named.problem is ring6.problem
    exact = np.asarray(ring6.start(gamma, "three-loop"))
    np.testing.assert_allclose(np.asarray(named.start(gamma)), exact, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.asarray(named.start(gamma, "circle")), np.asarray(ring6.start(gamma, "circle")),
                               rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="3 cells but the ring has n = 6"):
        ring_state(6, cells="IIO")
