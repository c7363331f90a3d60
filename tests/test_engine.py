"""The continuation engine on textbook problems with known answers."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

import continuation as C
from continuation.detect import Tracer
from continuation.locus import locus_data
from continuation.problem import ProblemError
from continuation.switch import ISOTROPIC_FAN


def scalar_problem(f, params, measures=None):
    return C.Problem(lambda u, p: jnp.array([f(u[0], p)]), 1, params,
                     measures=measures or {"x": lambda u, p: u[0]})


def test_newton_does_not_recompile_for_new_parameter_values():
    traces = []

    def residual(u, p):
        traces.append(1)  # runs at trace time only
        return u**3 - p["lam"]

    prob = C.Problem(residual, 3, {"lam": 1.0})
    r1 = C.newton(prob, np.ones(3), {"lam": 2.0})
    n_after_first = len(traces)
    r2 = C.newton(prob, np.ones(3), {"lam": 5.0})
    r3 = C.newton(prob, np.ones(3) * 2, {"lam": 0.3})
    assert len(traces) == n_after_first
    assert bool(r1.converged) and bool(r2.converged) and bool(r3.converged)
    np.testing.assert_allclose(np.asarray(r2.u), 5.0 ** (1 / 3), rtol=1e-12)
    assert int(r3.iterations) > 0


def test_continuation_does_not_recompile_for_new_fixed_parameters():
    traces = []

    def f(x, p):
        traces.append(1)
        return x**2 - p["lam"] + p["mu"]

    prob = scalar_problem(f, {"lam": 1.0, "mu": 0.0})
    C.trace(prob, np.array([1.0]), "lam", params={"lam": 1.0, "mu": 0.0}, bounds=(0.5, 2.0))
    n = len(traces)
    C.trace(prob, np.array([1.0]), "lam", params={"lam": 1.5, "mu": 0.5}, bounds=(0.9, 2.0))
    assert len(traces) == n


def test_fold_normal_form_located():
    prob = scalar_problem(lambda x, p: x**2 - p["lam"], {"lam": 1.0})
    b = C.trace(prob, np.array([1.0]), "lam", bounds=(-1.0, 2.0), direction=-1, locate_tol=1e-12, tol=1e-12)
    folds = b.specials("fold")
    assert len(folds) == 1 and folds[0].label == "F1"
    assert abs(folds[0].params["lam"]) < 1e-10
    assert abs(folds[0].measures["x"]) < 1e-5
    assert b.specials("bp") == []
    assert b.status == "complete"
    assert b.params["lam"][-1] == pytest.approx(2.0, abs=1e-14)  # ends exactly on the bound
    x, lam = b.measures["x"], b.params["lam"]
    assert np.max(np.abs(x**2 - lam)) < 1e-12


def test_pitchfork_located_and_switched():
    prob = scalar_problem(lambda x, p: p["lam"] * x - x**3, {"lam": -1.0})
    b = C.trace(prob, np.array([0.0]), "lam", bounds=(-1.0, 1.0), locate_tol=1e-12, tol=1e-12, name="trivial")
    bps = b.specials("bp")
    assert [s.label for s in bps] == ["B1"]
    assert abs(bps[0].params["lam"]) < 1e-10
    assert bps[0].multiplicity == 1
    starts = C.switch(b, "B1")
    assert len(starts) == 1
    up = C.trace(prob, starts[0], bounds=(-1.0, 1.0), tol=1e-12)
    down = C.trace(prob, starts[0].reversed(), bounds=(-1.0, 1.0), tol=1e-12)
    for half, sign in ((up, np.sign(up.measures["x"][-1])), (down, np.sign(down.measures["x"][-1]))):
        x, lam = half.measures["x"], half.params["lam"]
        np.testing.assert_allclose(x, sign * np.sqrt(lam), atol=1e-10)
        assert half.params["lam"][-1] == pytest.approx(1.0, abs=1e-12)
    assert np.sign(up.measures["x"][-1]) == -np.sign(down.measures["x"][-1])
    both = C.trace_both(prob, starts[0], bounds=(-1.0, 1.0), tol=1e-12)
    assert both.measures["x"].min() == pytest.approx(-1.0, abs=1e-10)
    assert both.measures["x"].max() == pytest.approx(1.0, abs=1e-10)
    assert both.parent == "trivial" and both.parent_point == bps[0].index


def test_switch_uses_the_branch_tangent_not_the_one_stored_at_the_branch_point():
    # at a branch point the kernel of F_z is 2-dim and the corrector's tangent there is any
    # vector of it; here it is made the *bifurcating* direction (x): switching must still
    # leave along x = +-sqrt(lam), found from the neighbours' tangents (along lam)
    import dataclasses

    prob = scalar_problem(lambda x, p: p["lam"] * x - x**3, {"lam": -1.0})
    b = C.trace(prob, np.array([0.0]), "lam", bounds=(-1.0, 1.0), locate_tol=1e-12, tol=1e-12, name="trivial")
    (bp,) = b.specials("bp")
    b._points[bp.index] = dataclasses.replace(b.point(bp.index), tangent=np.array([1.0, 0.0]))
    (start,) = C.switch(b, "B1")
    assert abs(start.direction[0]) > 0.999  # along x, not back along the trivial branch
    both = C.trace_both(prob, start, bounds=(-1.0, 1.0), tol=1e-12)
    np.testing.assert_allclose(both.measures["x"] ** 2, both.params["lam"], atol=1e-10)


def test_secant_tangent_switch_with_an_offset_start_leaves_along_the_new_branch():
    # the stored tangent at the pitchfork made the bifurcating direction (x), as above; the
    # secant of two solutions at lam -+ 1e-5 recovers the trivial branch's tangent (along lam)
    # to O(1e-10), and each start lies `offset` along x, off both branches, for trace to correct
    import dataclasses

    from continuation.switch import secant_tangent

    prob = scalar_problem(lambda x, p: p["lam"] * x - x**3, {"lam": -1.0})
    b = C.trace(prob, np.array([0.0]), "lam", bounds=(-1.0, 1.0), locate_tol=1e-12, tol=1e-12, name="trivial")
    (bp,) = b.specials("bp")
    b._points[bp.index] = dataclasses.replace(b.point(bp.index), tangent=np.array([1.0, 0.0]))
    np.testing.assert_allclose(np.abs(secant_tangent(prob, b, bp.index)), [0.0, 1.0], atol=1e-10)
    (start,) = C.switch(b, "B1", tangent="secant", offset=0.1)
    assert start.info["tangent"] == "secant" and not start.on_branch
    np.testing.assert_allclose(start.z, b.point(bp.index).u.tolist() + [bp.params["lam"]] + 0.1 * start.direction,
                               atol=1e-15)
    assert abs(start.direction[0]) > 0.999
    up = C.trace(prob, start, bounds=(-1.0, 1.0), tol=1e-12)
    assert up.status == "complete" and up.params["lam"][-1] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(up.measures["x"] ** 2, up.params["lam"], atol=1e-10)
    with pytest.raises(ProblemError, match="unknown tangent 'exact'"):
        C.switch(b, "B1", tangent="exact")


def test_transcritical_switch_follows_other_branch():
    prob = scalar_problem(lambda x, p: p["lam"] * x - x**2, {"lam": -1.0})
    b = C.trace(prob, np.array([0.0]), "lam", bounds=(-1.0, 1.0), locate_tol=1e-12, tol=1e-12)
    (bp,) = b.specials("bp")
    assert abs(bp.params["lam"]) < 1e-10
    (start,) = C.switch(b, bp.label)
    other = C.trace_both(prob, start, bounds=(-1.0, 1.0), tol=1e-12)
    x, lam = other.measures["x"], other.params["lam"]
    np.testing.assert_allclose(x, lam, atol=1e-10)  # the branch x = lam, not x = 0
    assert lam.min() == pytest.approx(-1.0, abs=1e-12) and lam.max() == pytest.approx(1.0, abs=1e-12)


def chebyshev_bratu(n):
    """Bratu ``u'' + lam exp(u) = 0`` on (0, 1), u(0) = u(1) = 0, by Chebyshev
    collocation at ``n`` interior Gauss-Lobatto points (spectral accuracy)."""
    k = np.arange(n + 2)
    x = np.cos(np.pi * k / (n + 1))  # [-1, 1]
    c = np.ones(n + 2)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** k
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(n + 2))
    d -= np.diag(d.sum(axis=1))
    d2 = (d @ d)[1:-1, 1:-1] * 4.0  # map [-1, 1] -> [0, 1]: d/dx = 2 d/dxi
    d2 = jnp.asarray(d2)
    mid = int(np.argmin(np.abs(x[1:-1])))
    return C.Problem(
        lambda u, p: d2 @ u + p["lam"] * jnp.exp(u), n, {"lam": 0.0},
        measures={"u_mid": lambda u, p: u[mid]},
    )


def test_bratu_fold():
    # Chebyshev collocation with 31 interior points: the discretisation error of
    # lambda* is below 1e-12, so the comparison tests the fold location itself.
    prob = chebyshev_bratu(31)
    b = C.trace(prob, np.zeros(31), "lam", params={"lam": 0.0}, bounds=(0.0, 3.6), ds=0.1, ds_max=0.3,
                max_points=200, tol=1e-11)
    folds = b.specials("fold")
    assert len(folds) == 1
    lam_star = 3.513830719125161
    assert abs(folds[0].params["lam"] - lam_star) / lam_star < 1e-6
    assert folds[0].measures["u_mid"] == pytest.approx(1.186842168634389, rel=1e-4)
    assert b.specials("bp") == []  # the continuous problem has no branch point


def two_bp_problem(gap):
    def f(u, p):
        x, y = u
        lam = p["lam"]
        return jnp.array([lam * x - x**3, (lam - gap) * y - y**3])

    return C.Problem(f, 2, {"lam": -1.0}, measures={"x": lambda u, p: u[0], "y": lambda u, p: u[1]})


def test_two_branch_points_within_one_step_are_both_located():
    gap = 1e-3
    prob = two_bp_problem(gap)
    # fixed large steps: the step from -0.0375 to 0.0625 contains both branch points
    b = C.trace(prob, np.zeros(2), "lam", params={"lam": -1.0}, bounds=(-1.0, 1.0), ds=0.1, ds_min=0.1,
                ds_max=0.1, locate_tol=1e-11, tol=1e-12)
    bps = b.specials("bp")
    assert [s.label for s in bps] == ["B1", "B2"]
    assert abs(bps[0].params["lam"] - 0.0) < 1e-10
    assert abs(bps[1].params["lam"] - gap) < 1e-10
    assert all(s.multiplicity == 1 for s in bps)
    # both fall between the same pair of accepted points: the step really jumped over both
    assert bps[0].info["bracket"] == bps[1].info["bracket"]
    # their determinant sign changes cancel across that step
    i0 = bps[0].index - 1
    assert b.tests["det_sign"][i0] == b.tests["det_sign"][bps[1].index + 1]


def symmetric_double_bp_problem():
    def f(u, p):
        x, y = u
        lam = p["lam"]
        return jnp.array([lam * x - x**3 - 2 * x * y**2, lam * y - y**3 - 2 * y * x**2])

    return C.Problem(f, 2, {"lam": -1.0}, measures={"x": lambda u, p: u[0], "y": lambda u, p: u[1]})


def test_double_branch_point_missed_by_determinant_found_by_eigenvalues():
    prob = symmetric_double_bp_problem()
    det_only = C.trace(prob, np.zeros(2), "lam", bounds=(-1.0, 1.0), eigen_test=False)
    assert det_only.specials("bp") == []
    assert np.all(det_only.tests["det_sign"] == det_only.tests["det_sign"][0])

    b = C.trace(prob, np.zeros(2), "lam", bounds=(-1.0, 1.0), locate_tol=1e-12, tol=1e-12)
    (bp,) = b.specials("bp")
    assert bp.multiplicity == 2
    assert abs(bp.params["lam"]) < 1e-10
    starts = C.switch(b, bp.label)
    assert len(starts) == 4  # the two axes and the two diagonals
    kinds = set()
    for start in starts:
        br = C.trace_both(prob, start, bounds=(-1.0, 1.0), tol=1e-12)
        x, y, lam = br.measures["x"], br.measures["y"], br.params["lam"]
        assert br.status == "complete"
        if np.max(np.abs(y)) < 1e-8:
            np.testing.assert_allclose(x**2, lam, atol=1e-10)
            kinds.add("x-axis")
        elif np.max(np.abs(x)) < 1e-8:
            np.testing.assert_allclose(y**2, lam, atol=1e-10)
            kinds.add("y-axis")
        else:
            np.testing.assert_allclose(np.abs(x), np.abs(y), atol=1e-10)
            np.testing.assert_allclose(3 * x**2, lam, atol=1e-10)
            kinds.add("diagonal+" if np.sign(x[-1]) == np.sign(y[-1]) else "diagonal-")
    assert kinds == {"x-axis", "y-axis", "diagonal+", "diagonal-"}
    assert not any(start.info["isotropic"] for start in starts)  # D4: four discrete directions


def test_isotropic_double_branch_point_gets_the_fixed_fan_of_directions():
    # O(2)-symmetric: every direction of the (x, y) plane carries a branch x^2 + y^2 = lam, and the
    # reduced cubic equations' angular part vanishes identically, so its "roots" would be rounding
    def f(u, p):
        x, y = u
        r2 = x**2 + y**2
        return jnp.array([(p["lam"] - r2) * x, (p["lam"] - r2) * y])

    prob = C.Problem(f, 2, {"lam": -1.0}, measures={"x": lambda u, p: u[0], "y": lambda u, p: u[1]})
    b = C.trace(prob, np.zeros(2), "lam", bounds=(-1.0, 1.0), locate_tol=1e-12, tol=1e-12)
    (bp,) = b.specials("bp")
    assert bp.multiplicity == 2
    starts = C.switch(b, bp.label)
    # the rounding's roots (at most ISOTROPIC_FAN) and then the fixed fan
    assert ISOTROPIC_FAN <= len(starts) <= 2 * ISOTROPIC_FAN
    assert all(start.info["isotropic"] and start.info["reduced"] == "cubic" for start in starts)
    d = np.array([np.asarray(start.direction) for start in starts])
    np.testing.assert_allclose(d[:, 2], 0.0, atol=1e-12)  # in the kernel plane, no parameter drift
    np.testing.assert_allclose(np.linalg.norm(d[:, :2], axis=1), 1.0, atol=1e-12)
    fan = d[-ISOTROPIC_FAN:]
    angles = np.sort(np.mod(np.arctan2(fan[:, 1], fan[:, 0]) - math.atan2(fan[0, 1], fan[0, 0]), math.pi))
    np.testing.assert_allclose(angles, np.arange(ISOTROPIC_FAN) * math.pi / ISOTROPIC_FAN, atol=1e-10)
    s = 0.1  # each direction points at a solution: F(s d, lam = s^2) = 0
    for row in d:
        assert np.max(np.abs(np.asarray(f(jnp.asarray(s * row[:2]), {"lam": s**2})))) < 1e-14


CROSSING = 0.3137  # not on a dyadic grid: no step lands on it exactly


def _split_double_bp_problem(split):
    """The symmetric double point with its second eigenvalue shifted by ``split``, and six
    regular unknowns (so that B has enough singular values to tell a kernel's dimension)."""
    def f(u, p):
        x, y, rest = u[0], u[1], u[2:]
        lam = p["lam"] - CROSSING
        return jnp.concatenate([jnp.array([lam * x - x**3 - 2 * x * y**2, (lam - split) * y - y**3 - 2 * y * x**2]),
                                (1.0 + jnp.arange(6.0)) * rest])

    return C.Problem(f, 8, {"lam": -1.0})


def test_nearly_double_branch_point_is_one_point_or_two_by_its_kernel():
    # split 1e-10 (100 location tolerances): at both located crossings B has a 2-dim kernel
    # to working accuracy -- one double point, reported once
    b = C.trace(_split_double_bp_problem(1e-10), np.zeros(8), "lam", bounds=(-1.0, 1.0), locate_tol=1e-12, tol=1e-12)
    bps = b.specials("bp")
    assert len(bps) == 1 and bps[0].multiplicity == 2, [(s.params["lam"], s.multiplicity) for s in bps]
    assert abs(bps[0].params["lam"] - CROSSING) < 1e-9
    # split 1e-4: two simple points, each located to the tolerance
    b = C.trace(_split_double_bp_problem(1e-4), np.zeros(8), "lam", bounds=(-1.0, 1.0), locate_tol=1e-12, tol=1e-12)
    bps = b.specials("bp")
    assert [s.multiplicity for s in bps] == [1, 1]
    np.testing.assert_allclose(sorted(s.params["lam"] for s in bps), [CROSSING, CROSSING + 1e-4], atol=1e-11)


def test_cusp_fold_locus():
    prob = C.Problem(lambda u, p: jnp.array([u[0] ** 3 - p["lam"] * u[0] - p["mu"]]), 1, {"lam": 3.0, "mu": 0.1},
                     measures={"x": lambda u, p: u[0]})
    b = C.trace(prob, np.array([-1.7]), "lam", bounds=(-1.0, 3.0), direction=-1, locate_tol=1e-12, tol=1e-13)
    (fold,) = b.specials("fold")
    assert fold.params["lam"] == pytest.approx(3 * (0.05) ** (2 / 3), rel=1e-10)
    loc = C.locus(b, "F1", "mu", bounds=(0.01, 0.5), tol=1e-13)
    lam, mu = loc.params["lam"], loc.params["mu"]
    assert loc.status == "complete" and len(loc) > 5
    assert mu.max() == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(27 * mu**2, 4 * lam**3, atol=1e-8)


def test_failure_keeps_points_and_says_why():
    # x = sqrt(1 - lam) ends at lam = 1, where F is not defined beyond: the corrector must fail
    prob = scalar_problem(lambda x, p: x - jnp.sqrt(1.0 - p["lam"]), {"lam": 0.0})
    b = C.trace(prob, np.array([1.0]), "lam", bounds=(-1.0, 2.0), ds_min=1e-4)
    assert b.status.startswith("failed: ")
    assert "minimum step" in b.status
    assert len(b) > 3
    lam = b.params["lam"]
    assert np.all(lam < 1.0) and lam.max() > 0.9
    np.testing.assert_allclose(b.measures["x"], np.sqrt(1 - lam), atol=1e-9)


def test_point_limit_and_bad_options():
    prob = scalar_problem(lambda x, p: x - p["lam"], {"lam": 0.0})
    b = C.trace(prob, np.array([0.0]), "lam", max_points=7, ds=0.01, ds_max=0.01)
    assert len(b) == 7 and b.status == "complete"
    assert b.special[-1].kind == "end" and b.special[-1].info["reason"] == "max_points"
    with pytest.raises(ProblemError, match="unknown parameter 'nope'"):
        C.trace(prob, np.array([0.0]), "nope")
    with pytest.raises(ProblemError, match="unknown continuation option"):
        C.trace(prob, np.array([0.0]), "lam", step_size=0.1)
    with pytest.raises(ProblemError, match="ds_min <= ds <= ds_max"):
        C.trace(prob, np.array([0.0]), "lam", ds=1.0, ds_max=0.1)
    with pytest.raises(ProblemError, match="non-finite"):
        C.Problem(lambda u, p: u, 1, {"lam": math.nan})


def test_two_branch_points_crossing_in_opposite_directions_are_both_located():
    # eigenvalues lam (up through 0) and gap - lam (down through gap): within one step the
    # determinant sign and the eigenvalue counts are unchanged; the singular triplets flip
    gap = 1e-3

    def f(u, p):
        x, y = u
        lam = p["lam"]
        return jnp.array([lam * x - x**3, (gap - lam) * y + y**3])

    prob = C.Problem(f, 2, {"lam": -1.0})
    b = C.trace(prob, np.zeros(2), "lam", params={"lam": -1.0}, bounds=(-1.0, 1.0), ds=0.1, ds_min=0.1,
                ds_max=0.1, locate_tol=1e-11, tol=1e-12, det_dip=50.0)  # no dip refinement: the test alone
    bps = b.specials("bp")
    assert [s.label for s in bps] == ["B1", "B2"]
    assert abs(bps[0].params["lam"]) < 1e-10
    assert abs(bps[1].params["lam"] - gap) < 1e-10
    assert bps[0].info["bracket"] == bps[1].info["bracket"]


def test_double_branch_point_locus_held_by_symmetry():
    # (lam - mu^2 - mu) x - x^3 - 2 x y^2 = 0, same with x <-> y: the swap x <-> y and the sign
    # flips keep the branch point at the origin double, at lam = mu^2 + mu for every mu
    def f(u, p):
        x, y = u
        c = p["lam"] - p["mu"] ** 2 - p["mu"]
        return jnp.array([c * x - x**3 - 2 * x * y**2, c * y - y**3 - 2 * y * x**2])

    prob = C.Problem(f, 2, {"lam": -0.5, "mu": 0.0}, measures={"x": lambda u, p: u[0]})
    b = C.trace(prob, np.zeros(2), "lam", bounds=(-0.5, 0.5), locate_tol=1e-12, tol=1e-12)
    (bp,) = b.specials("bp")
    assert bp.multiplicity == 2
    loc = C.locus(b, bp.label, "mu", bounds=(0.0, 0.8), tol=1e-12)
    lam, mu = loc.params["lam"], loc.params["mu"]
    assert loc.status == "complete" and len(loc) > 5
    assert mu.max() == pytest.approx(0.8, abs=1e-12)
    np.testing.assert_allclose(lam, mu**2 + mu, atol=1e-10)
    assert np.max(np.abs(loc.measures["delta"])) < 1e-12
    assert np.max(loc.measures["g_split"]) < 1e-10  # the symmetry keeps G = g I


def test_double_branch_point_locus_aligns_the_kernel_bases():
    # The problem of the test above with its two equations swapped: F_u = c P at the origin, P the
    # swap (a reflection). At the exact point (c = 0) F_u = 0 and the SVD returns the identity for
    # both kernel bases, so B^T dF_u C = P dc and tr G = 0 for every c: the test function alone
    # cannot see the singularity (the unaligned locus ran off along lam = 0, 1.44 off at mu = 0.8).
    # locus_data rotates the left basis so that B^T dF_u C is symmetric positive definite.
    def f(u, p):
        x, y = u
        c = p["lam"] - p["mu"] ** 2 - p["mu"]
        return jnp.array([c * y - y**3 - 2 * y * x**2, c * x - x**3 - 2 * x * y**2])

    prob = C.Problem(f, 2, {"lam": 0.0, "mu": 0.0}, measures={"x": lambda u, p: u[0]})
    b = C.Branch("lam", ("lam", "mu"), ("x",), 2, problem=prob)  # the point itself, exactly singular
    b.append(C.Point(u=np.zeros(2), params={"lam": 0.0, "mu": 0.0}, measures={"x": 0.0}, tangent=np.array([0.0, 0.0, 1.0])))
    b.add_special(C.SpecialPoint("bp", "B1", 0, {"lam": 0.0, "mu": 0.0}, {"x": 0.0}, multiplicity=2))
    data = locus_data(prob, np.zeros(2), {"lam": 0.0, "mu": 0.0}, 2, param="lam", direction=[0.0, 0.0, 1.0])
    dfu = np.array([[0.0, 1.0], [1.0, 0.0]])  # d F_u / d lam at the origin
    np.testing.assert_allclose(data["locus_b"].T @ dfu @ data["locus_c"], np.eye(2), atol=1e-9)
    loc = C.locus(b, "B1", "mu", bounds=(0.0, 0.8), tol=1e-12)
    lam, mu = loc.params["lam"], loc.params["mu"]
    assert loc.status == "complete" and mu.max() == pytest.approx(0.8, abs=1e-12)
    np.testing.assert_allclose(lam, mu**2 + mu, atol=1e-10)
    assert np.max(np.abs(loc.measures["delta"])) < 1e-12 and np.max(loc.measures["g_split"]) < 1e-10


def test_max_bps_ends_a_bifurcated_branch_just_past_the_pitchfork():
    # x (lam - x^2) = 0 traced on its bifurcated branch lam = x^2 from x = 1 downwards: at the
    # pitchfork (0, 0) it meets x = 0 and, in lam, turns back up along the mirror half x < 0
    prob = C.Problem(lambda u, p: jnp.array([u[0] * (p["lam"] - u[0] ** 2)]), 1, {"lam": 1.0},
                     measures={"x": lambda u, p: u[0]})
    full = C.trace(prob, np.ones(1), "lam", bounds=(-0.5, 1.0), direction=-1, tol=1e-12, max_points=60)
    once = C.trace(prob, np.ones(1), "lam", bounds=(-0.5, 1.0), direction=-1, tol=1e-12, max_bps=1)
    (bp,) = once.specials("bp")
    # F = x (lam - x^2) is O(|x| |lam|) near the point, so max|F| <= tol places it only to ~1e-5
    assert abs(bp.params["lam"]) < 1e-4
    assert once.status == "complete" and once.special[-1].info["reason"] == "max_bps"
    # a few points past it (the same point is a fold in lam: both are written), then the end,
    # where the full trace runs on up the mirror half to the bound lam = 1
    assert bp.index + 2 <= len(once) <= bp.index + 5
    assert once.measures["x"][-1] < 0 and once.params["lam"][-1] < 0.1
    assert full.measures["x"][-1] < 0 and full.params["lam"][-1] > 0.9
    with pytest.raises(C.ProblemError, match="max_bps"):
        C.trace(prob, np.ones(1), "lam", bounds=(-0.5, 1.0), max_bps=-1)


def test_max_folds_ends_the_branch_just_past_the_fold():
    # x^2 + lam^2 = 1 traced from (x, lam) = (1, 0) upwards in lam: its fold at lam = 1
    prob = C.Problem(lambda u, p: jnp.array([u[0] ** 2 + p["lam"] ** 2 - 1.0]), 1, {"lam": 0.0},
                     measures={"x": lambda u, p: u[0]})
    full = C.trace(prob, np.ones(1), "lam", bounds=(-0.5, 1.5), tol=1e-12)
    once = C.trace(prob, np.ones(1), "lam", bounds=(-0.5, 1.5), tol=1e-12, max_folds=1)
    (fold,) = once.specials("fold")
    assert abs(fold.params["lam"] - 1.0) < 1e-8
    assert once.status == "complete" and once.special[-1].info["reason"] == "max_folds"
    assert fold.index + 2 <= len(once) <= fold.index + 3  # the fold's row and a point or two past it
    assert once.measures["x"][-1] < 0 and len(full) > len(once) + 5  # the full trace goes on past it


def test_a_bracket_that_stops_shrinking_in_the_parameter_is_stalled():
    """``Tracer.stalled``: along one family the bracket's ``sigma`` and ``lam`` widths shrink
    together (any slope, any rate), beside two sheets the ``lam`` width stays while ``sigma``
    halves; only the second is stalled, and only after ``STALL_WINDOW`` evaluations."""
    k = Tracer.STALL_WINDOW
    for slope in (1e-3, 1.0, 30.0):
        for rate in (0.5, 0.1, 0.9):
            widths = [(0.3 * rate**i, slope * 0.3 * rate**i) for i in range(40)]
            assert not any(Tracer.stalled(widths[: j + 1]) for j in range(len(widths))), (slope, rate)
    # the lam width stuck at 7e-5 while sigma halves (the bigon's children beside 180 deg)
    widths = [(0.3 * 0.5**i, 7.3e-5) for i in range(40)]
    first = next(j for j in range(len(widths)) if Tracer.stalled(widths[: j + 1]))
    assert first == k  # sigma shrank 2**k >= 8 fold over the window, lam not at all
    # a lam width that still halves every other evaluation is progress, not a stall
    widths = [(0.3 * 0.5**i, 1e-4 * 0.5 ** (i // 2)) for i in range(40)]
    assert not any(Tracer.stalled(widths[: j + 1]) for j in range(len(widths)))


def test_chord_corrections_trace_the_branch_newton_traces_with_fewer_jacobians():
    # The Bratu branch through its fold, with chord updates on the previous point's LU
    # (default) and with Newton alone (chord_max = 0): the same fold to the location
    # tolerance, every point converged, and fewer Jacobians with the chord.
    from continuation.kernels import kernels_for

    prob = chebyshev_bratu(15)
    k = kernels_for(prob, "lam")
    step, counts = k.step, {}

    def run(chord_max):
        counts.update(jacobians=0, chord=0)

        def counting(*args, **kwargs):
            c, a = step(*args, **kwargs)
            counts["jacobians"] += int(c.iterations)
            counts["chord"] += int(c.chord_iterations)
            return c, a

        k.step = counting
        try:
            return C.trace(prob, np.zeros(15), "lam", params={"lam": 0.0}, bounds=(0.0, 3.6), ds=0.1, ds_max=0.3,
                           max_points=200, tol=1e-11, chord_max=chord_max), dict(counts)
        finally:
            k.step = step

    newton_only, n_counts = run(0)
    chord, c_counts = run(8)
    assert n_counts["chord"] == 0 and c_counts["chord"] > 0
    assert c_counts["jacobians"] < n_counts["jacobians"]
    (f_n,), (f_c,) = newton_only.specials("fold"), chord.specials("fold")
    assert abs(f_c.params["lam"] - f_n.params["lam"]) <= 1e-8 * f_n.params["lam"]
    for i in range(len(chord)):
        pt = chord.point(i)
        assert np.max(np.abs(np.asarray(prob.residual(jnp.asarray(pt.u), pt.params)))) <= 1e-11


def test_an_update_that_leaves_the_tolerance_beside_a_singular_jacobian_is_undone():
    # F(x) = x^2 - lam at lam = 5e-13 from x0 = 1e-8: |F(x0)| = 5e-13 - 1e-16 is within
    # tol = 1e-12 but F_x = 2e-8, so the Newton update (2.5e-5) lands where |F| = 6e-10.
    # The correction keeps x0 (one iteration, converged) instead of iterating on.
    from continuation.detect import Tracer
    from continuation.options import ContinuationOptions

    lam = 5e-13
    prob = scalar_problem(lambda x, p: x**2 - p["lam"], {"lam": lam})
    tr = Tracer(prob, "lam", {"lam": lam}, ContinuationOptions(tol=1e-12), None)
    e = np.array([0.0, 1.0])
    s = tr.evaluate(np.array([1e-8, lam]), e, e)
    assert s is not None
    assert s.iterations == 1
    assert s.z[0] == 1e-8
    assert abs(s.z[0] ** 2 - lam) <= 1e-12
