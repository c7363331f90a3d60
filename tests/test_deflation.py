"""Deflation on problems with known solution counts (continuation.deflation)."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import continuation as C
from continuation.deflation import orbit


# -- problems and references -------------------------------------------------------------------
def quintic():
    """``p(x) = (x + 2.3)(x + 1)(x - 0.4)(x - 1.7)(x - 3)`` expanded: five distinct real roots."""
    coefficients = np.poly([-2.3, -1.0, 0.4, 1.7, 3.0])
    c = jnp.asarray(coefficients)
    return C.Problem(lambda u, p: jnp.array([jnp.polyval(c, u[0])]), 1, {"a": 0.0}), coefficients


def circle_hyperbola(problem_type=C.Problem, **kw):
    """``x^2 + y^2 = 5, x y = 2``: the four real roots ``+-(1, 2)``, ``+-(2, 1)``.

    Symmetric under the swap ``(x, y) -> (y, x)`` and the negation ``u -> -u``.
    """
    return problem_type(lambda u, p: jnp.array([u[0] ** 2 + u[1] ** 2 - 5.0, u[0] * u[1] - 2.0]), 2, {"a": 0.0},
                        **kw)


CIRCLE_HYPERBOLA_ROOTS = np.array([[1.0, 2.0], [2.0, 1.0], [-1.0, -2.0], [-2.0, -1.0]])


def swap(u):
    return u[::-1]


def negate(u):
    return -u


def bratu_fd(n):
    """Bratu ``u'' + lam e^u = 0`` on (0, 1), ``u(0) = u(1) = 0``, second-order central
    differences at the ``n`` interior points ``x_i = i h``, ``h = 1/(n + 1)``."""
    h = 1.0 / (n + 1)

    def residual(u, p):
        padded = jnp.concatenate([jnp.zeros(1), u, jnp.zeros(1)])
        return (padded[:-2] - 2.0 * padded[1:-1] + padded[2:]) / h**2 + p["lam"] * jnp.exp(u)

    return C.Problem(residual, n, {"lam": 1.0}, measures={"u_max": lambda u, p: jnp.max(u)},
                     description={"problem": "bratu_fd", "n": n})


def bratu_theta_fold():
    # sqrt(2 lam) = theta / cosh(theta / 4) is largest where 1 = (theta / 4) tanh(theta / 4)
    return brentq(lambda th: 1.0 - th / 4.0 * math.tanh(th / 4.0), 1.0, 10.0, xtol=1e-15)


def bratu_lambda_fold():
    th = bratu_theta_fold()
    return th**2 / (2.0 * math.cosh(th / 4.0) ** 2)


def bratu_exact(lam, x):
    """The two solutions ``u = -2 ln(cosh((x - 1/2) theta / 2) / cosh(theta / 4))`` (lower, upper),
    ``theta = sqrt(2 lam) cosh(theta / 4)``, below and above the fold's theta."""
    th_fold = bratu_theta_fold()
    out = []
    for lo, hi in ((1e-12, th_fold), (th_fold, 80.0)):
        th = brentq(lambda t: t - math.sqrt(2.0 * lam) * math.cosh(t / 4.0), lo, hi, xtol=1e-15)
        out.append(-2.0 * np.log(np.cosh((x - 0.5) * th / 2.0) / math.cosh(th / 4.0)))
    return out


# -- the deflated step ---------------------------------------------------------------------------
def test_deflated_step_is_the_newton_step_of_the_deflated_residual():
    # one iteration of the Sherman-Morrison update against Newton on G = M F with G_u by autodiff
    prob = circle_hyperbola()
    known = [np.array([2.0, 1.0]), np.array([-1.0, -2.0])]
    u0 = np.array([0.7, 0.3])
    power, shift = 2.0, 1.0
    weights = np.array([0.3, 0.7])

    def g(u):
        f = prob.residual(u, {"a": 0.0})
        m = 1.0
        for k in known:
            m = m * (jnp.sqrt(jnp.sum(weights * (u - k) ** 2)) ** -power + shift)
        return m * f

    step = -np.linalg.solve(np.asarray(jax.jacfwd(g)(jnp.asarray(u0))), np.asarray(g(jnp.asarray(u0))))
    one = C.deflated_newton(prob, u0, known=known, max_iterations=1, weights=weights, power=power, shift=shift)
    assert one.iterations == 1 and not one.converged
    np.testing.assert_allclose(one.u - u0, step, rtol=1e-12, atol=1e-14)
    # the undeflated Newton step differs: deflation acted
    plain = -np.linalg.solve(np.asarray(jax.jacfwd(lambda u: prob.residual(u, {}))(jnp.asarray(u0))),
                             np.asarray(prob.residual(jnp.asarray(u0), {})))
    assert np.linalg.norm(plain - step) > 1e-3 * np.linalg.norm(step)


def test_max_step_cuts_the_step_to_its_length_in_the_deflation_norm():
    # the same deflated step as above, cut to 1/10 of its weighted length, direction kept
    prob = circle_hyperbola()
    known = [np.array([2.0, 1.0]), np.array([-1.0, -2.0])]
    u0 = np.array([0.7, 0.3])
    weights = np.array([0.3, 0.7])
    full = C.deflated_newton(prob, u0, known=known, max_iterations=1, weights=weights)
    length = float(np.sqrt(np.sum(weights * (full.u - u0) ** 2)))
    cut = C.deflated_newton(prob, u0, known=known, max_iterations=1, weights=weights, max_step=0.1 * length)
    np.testing.assert_allclose(cut.u - u0, 0.1 * (full.u - u0), rtol=1e-12, atol=1e-15)
    # a limit above the step's length changes nothing
    same = C.deflated_newton(prob, u0, known=known, max_iterations=1, weights=weights, max_step=2.0 * length)
    np.testing.assert_array_equal(same.u, full.u)
    with pytest.raises(C.ProblemError):
        C.DeflationOptions(max_step=0.0)


def test_converging_to_a_known_solution_is_reported_as_not_new():
    prob = circle_hyperbola()
    # with no deflation at all (power tiny, shift 1 leaves M ~ 1), Newton from near (2, 1) returns it
    s = C.deflated_newton(prob, np.array([2.1, 0.9]), known=[np.array([2.0, 1.0])], power=1e-9)
    assert s.converged and not s.new and s.reason == "known solution" and s.nearest == 0
    assert s.distance < 1e-6
    # deflated properly, the same guess reaches another root
    s = C.deflated_newton(prob, np.array([2.1, 0.9]), known=[np.array([2.0, 1.0])])
    assert s.converged and s.new and s.residual_norm <= 1e-10
    assert np.min(np.linalg.norm(CIRCLE_HYPERBOLA_ROOTS - s.u, axis=1)) < 1e-10
    assert np.linalg.norm(s.u - [2.0, 1.0]) > 0.5


# -- (a) polynomial systems: all real roots from one guess -----------------------------------------
@pytest.mark.parametrize("line_search", ["none", "backtracking"])
def test_quintic_all_five_real_roots_from_one_guess(line_search):
    prob, coefficients = quintic()
    result = C.deflated_search(prob, None, [np.array([0.0])], line_search=line_search)
    found = np.sort([float(u[0]) for u in result.solutions])
    reference = np.sort(np.roots(coefficients).real)
    assert np.all(np.abs(np.roots(coefficients).imag) < 1e-12)
    assert len(found) == 5
    np.testing.assert_allclose(found, reference, rtol=0, atol=1e-10)
    # the search ends with one failed solve from the guess, and counts every solve
    assert result.n_solves == 6 and not result.solves[-1].new
    assert all(s.residual_norm <= 1e-10 for s in result.solves if s.new)


def test_circle_hyperbola_all_four_roots_from_one_guess():
    prob = circle_hyperbola()
    result = C.deflated_search(prob, None, [np.array([0.3, -0.2])])
    assert len(result.solutions) == 4
    found = np.array(sorted(map(tuple, np.round(np.array(result.solutions), 12))))
    np.testing.assert_allclose(found, np.array(sorted(map(tuple, CIRCLE_HYPERBOLA_ROOTS))), atol=1e-10)


@pytest.mark.parametrize("predictor", ["tangent", "previous"])
def test_deflated_continuation_follows_each_root_of_a_shifted_quintic(predictor):
    # p(x) - a on a in [0, 0.6]: five real roots all along (checked), each a branch
    prob0, coefficients = quintic()
    c = jnp.asarray(coefficients)
    prob = C.Problem(lambda u, p: jnp.array([jnp.polyval(c, u[0]) - p["a"]]), 1, {"a": 0.0})
    grid = np.linspace(0.0, 0.6, 7)
    result = C.deflated_continuation(prob, "a", grid, [np.array([0.0])], predictor=predictor, n_singular=1)
    assert len(result.branches) == 5 and result.counts() == [5] * 7
    for k, a in enumerate(grid):
        shifted = coefficients.copy()
        shifted[-1] -= a
        reference = np.roots(shifted)
        assert np.all(np.abs(reference.imag) < 1e-12)
        found = np.sort([float(u[0]) for u in result.solutions_at(k)])
        np.testing.assert_allclose(found, np.sort(reference.real), rtol=0, atol=1e-10)
    # a branch keeps its root: consecutive values of one branch are the nearest roots
    for b in result.branches:
        x = np.array([float(u[0]) for u in b.u])
        assert b.first == 0 and len(x) == 7 and np.all(np.abs(np.diff(x)) < 0.2)
    # 5 found at a = 0, then 5 continued per step and none new in the searches after it
    summary = result.summary()
    assert summary["search_new"] == 5 and summary["continue_new"] == 5 * 6
    assert all(s.grid_index == 0 for s in result.solves if s.new and s.stage == "search")
    # a lower iteration limit for the search solves only: the same branches, fewer iterations
    cheaper = C.deflated_continuation(prob, "a", grid, [np.array([0.0])], predictor=predictor, n_singular=1,
                                      search_max_iterations=25)
    assert cheaper.counts() == result.counts()
    for b, c in zip(result.branches, cheaper.branches):
        np.testing.assert_allclose(np.array(c.u), np.array(b.u), rtol=0, atol=1e-10)
    search_iterations = [max(s.iterations for s in r.solves if s.stage == "search") for r in (result, cheaper)]
    assert search_iterations == [100, 25]
    assert cheaper.summary()["newton_iterations"] < summary["newton_iterations"]


# -- (b) a discretised PDE with two solutions ------------------------------------------------------
def test_bratu_both_solutions_from_zero_guess_converge_with_the_mesh():
    # central differences are second order: max|u_h - u| <= C h^2. Measured C (lam = 2):
    # 0.09 (lower), 1.74 (upper) at h = 1/32; bound 2.5 h^2 and the error ratio
    # between h and h/2 must lie within 4 +- 0.5.
    lam = 2.0
    errors = []
    for n in (31, 63):
        prob = bratu_fd(n)
        h = 1.0 / (n + 1)
        x = np.arange(1, n + 1) * h
        result = C.deflated_search(prob, {"lam": lam}, [np.zeros(n)])
        assert len(result.solutions) == 2
        lower, upper = sorted(result.solutions, key=lambda u: u.max())
        exact_lower, exact_upper = bratu_exact(lam, x)
        e = (np.max(np.abs(lower - exact_lower)), np.max(np.abs(upper - exact_upper)))
        assert max(e) < 2.5 * h**2
        # the two are far apart: the upper solution is not a perturbed lower one
        assert upper.max() - lower.max() > 2.0
        errors.append(e)
    ratios = np.array(errors[0]) / np.array(errors[1])
    assert np.all(np.abs(ratios - 4.0) < 0.5), ratios


@pytest.mark.parametrize("line_search,shift", [("none", 0.1), ("backtracking", 1.0)])
def test_bratu_with_a_user_norm(line_search, shift):
    # a discrete H^1 seminorm sqrt(h sum ((u_{i+1} - u_i) / h)^2) instead of the weighted 2-norm.
    # Its values are larger (|u_lower|_H1 = 0.75 against an RMS of 0.24 at lam = 2), and with
    # shift 1 and no line search the second solve diverges (measured; see
    # docs/findings/2026-12-22-deflation.md): a smaller shift, or the backtracking line search
    # with shift 1, reaches the upper solution
    n = 31
    h = 1.0 / (n + 1)

    def h1(v):
        padded = jnp.concatenate([jnp.zeros(1), v, jnp.zeros(1)])
        return jnp.sqrt(h * jnp.sum(jnp.diff(padded) ** 2) / h**2)

    x = np.arange(1, n + 1) * h
    result = C.deflated_search(bratu_fd(n), {"lam": 2.0}, [np.zeros(n)], norm=h1, line_search=line_search,
                               shift=shift)
    assert len(result.solutions) == 2
    for u, e in zip(sorted(result.solutions, key=lambda u: u.max()), bratu_exact(2.0, x)):
        assert np.max(np.abs(u - e)) < 2.5 * h**2
    # distances are measured in that norm
    assert result.solves[1].distance == pytest.approx(float(h1(jnp.asarray(result.solutions[1] - result.solutions[0]))),
                                                      rel=1e-12)


# -- (c) symmetry: images deflated, not found twice --------------------------------------------------
def test_symmetry_images_are_deflated_and_not_found_again():
    plain = C.deflated_search(circle_hyperbola(), None, [np.array([0.3, -0.2])])
    by_swap = C.deflated_search(circle_hyperbola(), None, [np.array([0.3, -0.2])], symmetries=(swap,))
    sym_problem = circle_hyperbola(C.SymmetricProblem, symmetries=(swap, negate))
    by_group = C.deflated_search(sym_problem, None, [np.array([0.3, -0.2])])
    assert [len(r.solutions) for r in (plain, by_swap, by_group)] == [4, 2, 1]
    # no two solutions of the swap search are mirror images; together their orbits are all roots
    a, b = by_swap.solutions
    assert np.linalg.norm(swap(a) - b) > 0.5 and np.linalg.norm(a - b) > 0.5
    for result, gens in ((by_swap, (swap,)), (by_group, (swap, negate))):
        images = np.array([v for u in result.solutions for v in orbit(u, gens)])
        assert len(images) == 4
        assert all(np.min(np.linalg.norm(images - r, axis=1)) < 1e-10 for r in CIRCLE_HYPERBOLA_ROOTS)
    # fewer Newton solves where the group is known
    assert plain.n_solves > by_swap.n_solves > by_group.n_solves


def test_a_guess_beside_a_mirror_image_is_repelled_from_it():
    # known (2, 1); the guess lies beside its mirror image (1, 2). Without the symmetry Newton
    # converges to (1, 2), a new solution; with it the image is deflated too and the solve
    # reaches a root of the other orbit (a check of distinctness alone would end at (1, 2))
    known = [np.array([2.0, 1.0])]
    guess = np.array([1.1, 2.0])
    plain = C.deflated_newton(circle_hyperbola(), guess, known=known)
    assert plain.new and np.linalg.norm(plain.u - [1.0, 2.0]) < 1e-10
    deflated = C.deflated_newton(circle_hyperbola(), guess, known=known, symmetries=(swap,))
    assert deflated.new and deflated.residual_norm <= 1e-10
    assert min(np.linalg.norm(deflated.u - r) for r in ([-1.0, -2.0], [-2.0, -1.0])) < 1e-10


def test_orbit_closes_under_the_generators():
    u = np.array([1.0, 2.0])
    assert len(orbit(u, (swap, negate))) == 4
    assert len(orbit(np.array([1.0, 1.0]), (swap, negate))) == 2  # a fixed point of the swap
    with pytest.raises(C.ProblemError):
        orbit(u, (lambda v: v + 1.0,), max_size=16)  # translation: no finite group


def test_an_orbit_of_declared_orders_is_finite_where_the_map_returns_only_approximately():
    """A rotation by 2 pi / 3 that misses by 1e-6 rad (a symmetry only up to a discretisation
    error): closed by distance at tol 1e-6 the orbit never closes; with the order declared it
    is the 3 rotations (times the 2 of a commuting reflection)."""
    angle = 2.0 * math.pi / 3.0 + 1e-6

    def rotate(v):
        c, s = math.cos(angle), math.sin(angle)
        return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])

    def flip_z(v):
        return v * np.array([1.0, 1.0, -1.0])

    u = np.array([1.0, 0.0, 0.5])
    with pytest.raises(C.ProblemError, match="exceeds 64 elements"):
        orbit(u, (rotate,), max_size=64)
    group = (C.Symmetry(flip_z, 2), C.Symmetry(rotate, 3))
    images = orbit(u, group)
    assert len(images) == 6
    expected = [np.array([math.cos(a * angle), math.sin(a * angle), z]) for z in (0.5, -0.5) for a in range(3)]
    for e in expected:
        assert min(np.max(np.abs(e - w)) for w in images) < 1e-15
    assert len(orbit(np.array([0.0, 0.0, 0.0]), group)) == 1  # a fixed point of both
    with pytest.raises(C.ProblemError, match="has 6 elements .* more than the orbit limit 4"):
        orbit(u, group, max_size=4)
    with pytest.raises(C.ProblemError, match="order must be a positive integer, got 0"):
        C.Symmetry(rotate, 0)


# -- (d) deflated continuation of Bratu and the fold -------------------------------------------------
def test_deflated_continuation_bratu_finds_both_branches_and_the_fold(tmp_path):
    n = 31
    prob = bratu_fd(n)
    h = 1.0 / (n + 1)
    x = np.arange(1, n + 1) * h
    grid = np.round(np.arange(0.5, 3.4 + 1e-9, 0.1), 12)
    result = C.deflated_continuation(prob, "lam", grid, [np.zeros(n)])
    counts = result.counts()
    assert len(result.branches) == 2
    assert counts[-1] == 2 and max(counts) == 2 and counts[0] >= 1
    # each solution is a Bratu solution to the discretisation error C h^2 (both solutions, one
    # per branch); measured C at h = 1/32: at lam = 2.0 0.09 and 1.74, at lam = 3.4 (near the
    # fold, where F_u is nearly singular and the error constant grows) 1.71 and 3.15
    for k, bound in ((15, 2.5), (len(grid) - 1, 4.0)):
        assert grid[k] in (2.0, 3.4)
        solutions = result.solutions_at(k)
        assert len(solutions) == 2
        lower, upper = sorted(solutions, key=lambda u: u.max())
        exact_lower, exact_upper = bratu_exact(grid[k], x)
        assert np.max(np.abs(lower - exact_lower)) < bound * h**2
        assert np.max(np.abs(upper - exact_upper)) < bound * h**2
    # tracing the found branches: one curve through both, with the fold
    traced = C.trace_found(result, bounds=(0.4, 3.6), ds=0.05, ds_max=0.2, tol=1e-10)
    assert len(traced) == 1
    branch, through = traced[0]
    assert through == [0, 1]
    (fold,) = branch.specials("fold")
    lam_h = fold.params["lam"]
    # a traced branch is a branch like any other: it goes to HDF5 and back
    C.save(branch, tmp_path / "bratu.h5")
    again = C.load(tmp_path / "bratu.h5", branch.name)
    assert len(again) == len(branch) and again.find(fold.label).params["lam"] == lam_h
    lam_star = bratu_lambda_fold()
    assert abs(lam_star - 3.513830719125161) < 1e-12
    assert abs(lam_h - lam_star) / lam_star < 1e-3
    # the remaining gap is the O(h^2) discretisation error: a refined run (h/2, traced from
    # u = 0) is four times closer and Richardson extrapolation nearly removes it
    n2 = 2 * n + 1
    fine = C.trace(bratu_fd(n2), np.zeros(n2), "lam", params={"lam": 0.5}, bounds=(0.4, 3.6), ds=0.05, ds_max=0.2,
                   tol=1e-10)
    (fold2,) = fine.specials("fold")
    lam_h2 = fold2.params["lam"]
    assert abs((lam_star - lam_h) / (lam_star - lam_h2) - 4.0) < 0.05  # measured 4.0009
    assert abs((4.0 * lam_h2 - lam_h) / 3.0 - lam_star) / lam_star < 1e-6  # measured 3.8e-8


# -- compile once ------------------------------------------------------------------------------
def test_deflated_newton_compiles_once_per_problem():
    traces = []

    def residual(u, p):
        traces.append(1)  # runs at trace time only
        return jnp.array([u[0] ** 3 - p["a"] * u[0]])

    prob = C.Problem(residual, 1, {"a": 1.0})
    first = C.deflated_search(prob, {"a": 1.0}, [np.array([0.3])])
    n_after_first = len(traces)
    second = C.deflated_search(prob, {"a": 4.0}, [np.array([0.5]), np.array([-3.0])], known=[np.array([0.0])],
                               power=3.0, shift=0.5, tol=1e-11)
    assert len(traces) == n_after_first
    for result, a in ((first, 1.0), (second, 4.0)):
        roots = {round(float(u[0]), 8) for u in result.solutions} | {round(float(k[0]), 8) for k in result.known}
        assert roots == {0.0, math.sqrt(a), -math.sqrt(a)}


def test_search_past_the_first_buffer_of_known_solutions_and_max_solutions():
    # sin(pi x) has a root at every integer; the known buffer starts with 8 rows and must grow
    prob = C.Problem(lambda u, p: jnp.sin(jnp.pi * u), 1, {"a": 0.0})
    result = C.deflated_search(prob, None, [np.array([0.3])], max_solutions=12)
    roots = np.array([float(u[0]) for u in result.solutions])
    assert len(roots) == 12 and result.n_solves == 12  # stops at the limit, every solve a new root
    np.testing.assert_allclose(roots, np.round(roots), rtol=0, atol=1e-10)
    assert len(set(np.round(roots).astype(int))) == 12


def test_min_capacity_compiles_the_kernel_once_past_the_first_buffer():
    # sin(pi x) again: 12 roots pass the default buffer of 8, which then doubles (a second
    # compilation); with min_capacity 16 the first compilation serves the whole search
    def residual(u, p):
        return jnp.sin(jnp.pi * u)

    for cap, expect in ((8, 2), (16, 1)):
        prob = C.Problem(residual, 1, {"a": 0.0})
        result = C.deflated_search(prob, None, [np.array([0.3])], max_solutions=12, min_capacity=cap)
        kernel = prob._kernels[("deflated_newton", None, "none")]
        assert len(result.solutions) == 12
        assert kernel._cache_size() == expect
    with pytest.raises(C.ProblemError):
        C.DeflationOptions(min_capacity=0)


def test_options_are_validated():
    with pytest.raises(C.ProblemError):
        C.DeflationOptions(power=0.0)
    with pytest.raises(C.ProblemError):
        C.DeflationOptions(line_search="wolfe")
    with pytest.raises(C.ProblemError):
        C.DeflationOptions().replace(powr=2.0)
    with pytest.raises(C.ProblemError):
        C.deflated_newton(circle_hyperbola(), np.zeros(2), weights=np.ones(3))
    assert dataclasses.replace(C.DeflationOptions(), shift=0.0).shift == 0.0
