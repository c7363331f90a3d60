"""The single bigon's physics (paper section 5), each number against a reference and a tolerance.

* w/t = 8: B1 of the planar branch at the paper's 3.3 deg (traced from 0.5 deg, below it);
  its second branch point next to Timoshenko's m = 2 prediction 2 pi sqrt(a / b^2).
* Pure-moment loading: the contact force vanishes and the energy density
  0.5 (a k1^2 + b k2^2 + tau^2) is constant along each strip -- on the buckled branch
  born at B1 (w/t = 2) and on the planar branch, where it is b gamma^2 / 2 exactly.
* Figure Bigontuakappaenergy (gamma = 90 deg): the w/t = 1.01 and 1.2 bigons are still
  planar (no branch point below 90 deg; k2 constant along the arc), w/t = 1.5, 2, 8 have
  buckled (B1 below 90 deg), and the tangent angle alpha at 90 deg grows with w/t (Fig. c).
* Timoshenko's lateral buckling gamma_B1 ~ pi sqrt(a / b^2): within 1% of B1 for w/t = 8,
  more than 1% off for w/t = 1.5.

One module-scoped scene (M = 4, 8 Dopri8 steps) serves every w/t: w_over_t is a
parameter, so changing it does not recompile.
"""

import math

import numpy as np
import pytest

import continuation as C
from continuation.problem import as_param_dict
from rodnet.material import rigidity_ratios
from rodnet.scenes import build_scene

DEG = math.pi / 180
S = np.linspace(0.0, 1.0, 41)  # arc lengths sampled on each strip
# fine enough steps that two branch points closer than one step are not skipped
OPTS = dict(ds=0.05, ds_max=0.1, locate_tol=1e-10, tol=1e-11)


@pytest.fixture(scope="module")
def scene():
    return build_scene("bigon", w_over_t=2.0, segments=4, steps=8)


@pytest.fixture(scope="module")
def planar(scene):
    """``planar(w_over_t, lo_deg, hi_deg)``: the planar branch traced from ``lo`` to ``hi`` (cached)."""
    cache = {}

    def get(w_over_t, lo_deg, hi_deg):
        key = (w_over_t, lo_deg, hi_deg)
        if key not in cache:
            g0 = lo_deg * DEG
            branch = C.trace(scene.problem, np.asarray(scene.start(g0)), "gamma",
                             params={"gamma": g0, "w_over_t": w_over_t}, bounds=(g0, hi_deg * DEG),
                             name=f"planar-{w_over_t:g}", **OPTS)
            assert branch.status == "complete", branch.status
            assert np.max(np.abs(branch.measures["alpha"])) < 1e-10  # it stays planar
            cache[key] = branch
        return cache[key]

    return get


def bp_degrees(branch):
    return [s.params["gamma"] / DEG for s in branch.specials("bp")]


def b1_degrees(planar, w_over_t):
    """B1 of the planar branch of ``w_over_t`` (w/t = 8 traced from 0.5 deg, the others from 1 deg)."""
    branch = planar(8.0, 0.5, 20.0) if w_over_t == 8.0 else planar(w_over_t, 1.0, 90.0)
    bps = bp_degrees(branch)
    assert bps, f"no branch point on the planar w/t = {w_over_t} branch"
    return bps[0]


def timoshenko_deg(w_over_t, m=1):
    a, b = rigidity_ratios(w_over_t)
    return m * math.pi * math.sqrt(a / b**2) / DEG


def density_spread(scene, u, p):
    """Energy density per strip at ``S``: ``(K, n_s)`` and its largest deviation from the mean,
    relative to the mean, over the strips."""
    e = np.asarray(scene.jitted("energy_density_samples")(np.asarray(u), as_param_dict(p), S))
    mean = e.mean(axis=1, keepdims=True)
    return e, float(np.max(np.abs(e - mean) / np.abs(mean)))


# -- w/t = 8 -------------------------------------------------------------------------------------


def test_B1_for_w_over_t_8_at_the_papers_3_3_degrees(planar):
    branch = planar(8.0, 0.5, 20.0)
    b1 = bp_degrees(branch)[0]
    assert round(b1, 1) == 3.3  # paper: "a small intersection angle 3.3 deg with w/t = 8"
    assert 0.5 < b1 < 20.0
    assert branch.find("B1").multiplicity == 1


def test_second_branch_point_w_over_t_8_matches_timoshenko_m2(planar):
    # the paper: "the analytical prediction of the B2 curve matches closely" (m = 2 sine waves)
    bps = bp_degrees(planar(8.0, 0.5, 20.0))
    assert len(bps) >= 2
    assert abs(bps[1] - timoshenko_deg(8.0, m=2)) / bps[1] < 0.01
    assert bps[1] == pytest.approx(2 * bps[0], rel=0.01)


# -- the conservation law of pure-moment loading ----------------------------------------------


def test_energy_density_constant_on_buckled_branch_w_over_t_2(scene, planar):
    parent = planar(2.0, 1.0, 90.0)
    assert round(parent.find("B1").params["gamma"] / DEG, 1) == 45.5
    (start,) = C.switch(parent, "B1", problem=scene.problem)
    buckled = C.trace_both(scene.problem, start, bounds=(1.0 * DEG, 180.0 * DEG), ds=0.05, ds_max=0.5, tol=1e-11)
    assert buckled.status == "complete"
    gam, alpha = buckled.params["gamma"], buckled.measures["alpha"]
    assert np.all(gam >= parent.find("B1").params["gamma"] - 1e-8)  # supercritical: gamma >= B1 on both halves
    _, b = rigidity_ratios(2.0)
    picked = np.unique(np.linspace(0, len(buckled) - 1, 9).round().astype(int))
    checked = 0
    for i in picked:
        pt = buckled.point(int(i))
        g = pt.params["gamma"]
        ys = np.asarray(scene.jitted("sample")(pt.u, as_param_dict(pt.params), S))
        assert np.max(np.abs(ys[..., 0:3])) < 1e-8  # pure moments: no contact force in the strips
        e, spread = density_spread(scene, pt.u, pt.params)
        assert spread < 1e-8, (g / DEG, spread)
        # the density integrates to the energy measure
        assert e.mean(axis=1).sum() == pytest.approx(pt.measures["epsilon"], rel=1e-8)
        if abs(alpha[i]) > 5 * DEG:  # well off the planar branch
            assert pt.measures["epsilon"] < b * g**2  # buckling lowers the energy (paper Fig. b)
            checked += 1
    assert checked >= 4
    # both halves reach gamma = 180 deg, mirror images (alpha -> -alpha)
    assert gam[0] == pytest.approx(math.pi, abs=1e-12) and gam[-1] == pytest.approx(math.pi, abs=1e-12)
    assert alpha[0] == pytest.approx(-alpha[-1], abs=1e-8) and abs(alpha[-1]) > 45 * DEG


def test_energy_density_on_planar_branch_is_b_gamma_squared_over_two(scene, planar):
    branch = planar(2.0, 1.0, 90.0)
    _, b = rigidity_ratios(2.0)
    for i in range(0, len(branch), max(1, len(branch) // 6)):
        pt = branch.point(i)
        g = pt.params["gamma"]
        e, spread = density_spread(scene, pt.u, pt.params)
        assert spread < 1e-8
        np.testing.assert_allclose(e, 0.5 * b * g**2, rtol=1e-10)
        assert pt.measures["epsilon"] == pytest.approx(b * g**2, rel=1e-10)  # two arcs


# -- Figure Bigontuakappaenergy: gamma = 90 deg ----------------------------------------------------


@pytest.mark.parametrize("w_over_t", [1.01, 1.2])
def test_nearly_isotropic_bigons_are_planar_at_90_degrees(scene, planar, w_over_t):
    branch = planar(w_over_t, 1.0, 90.0)
    assert bp_degrees(branch) == []  # no branch point below 90 deg: still planar there
    end = branch.point(len(branch) - 1)
    assert end.params["gamma"] == pytest.approx(90 * DEG, abs=1e-12)
    ys = np.asarray(scene.jitted("sample")(end.u, as_param_dict(end.params), S))
    k1, k2, tau = ys[..., 3], ys[..., 4], ys[..., 5]
    assert np.max(np.abs(k2 - k2.mean(axis=1, keepdims=True))) < 1e-10  # constant along the arc
    np.testing.assert_allclose(k2[0], -math.pi / 2, atol=1e-10)  # a circular arc turning by gamma (l = 1)
    np.testing.assert_allclose(k2[1], +math.pi / 2, atol=1e-10)
    assert np.max(np.abs(k1)) < 1e-10 and np.max(np.abs(tau)) < 1e-10


def test_anisotropic_bigons_have_buckled_by_90_degrees_and_alpha_grows_with_w_over_t(scene, planar):
    alphas = {}
    for w_over_t in (1.5, 2.0, 8.0):
        b1 = b1_degrees(planar, w_over_t)
        assert b1 < 90.0
        parent = planar(8.0, 0.5, 20.0) if w_over_t == 8.0 else planar(w_over_t, 1.0, 90.0)
        (start,) = C.switch(parent, "B1", problem=scene.problem)
        half = C.trace(scene.problem, start, bounds=(0.5 * DEG, 90.0 * DEG), ds=0.05, ds_max=0.5, tol=1e-11)
        assert half.status == "complete"
        end = half.point(len(half) - 1)
        assert end.params["gamma"] == pytest.approx(90 * DEG, abs=1e-12)  # supercritical: reaches 90 deg
        alphas[w_over_t] = abs(end.measures["alpha"])
        _, spread = density_spread(scene, end.u, end.params)  # the figure's flat energy density
        assert spread < 1e-8
    # paper Fig. c: at fixed gamma, decreasing w/t decreases the tangent angle alpha
    assert 0.0 < alphas[1.5] < alphas[2.0] < alphas[8.0]


# -- Timoshenko's approximate lateral buckling -----------------------------------------------------


def test_timoshenko_formula_accurate_for_flat_strips_only(planar):
    err8 = abs(timoshenko_deg(8.0) - b1_degrees(planar, 8.0)) / b1_degrees(planar, 8.0)
    err15 = abs(timoshenko_deg(1.5) - b1_degrees(planar, 1.5)) / b1_degrees(planar, 1.5)
    assert err8 < 0.01  # "accurate only with w/t >> 1"
    assert err15 > 0.01  # "deviates quickly ... with w/t < 1.5"
