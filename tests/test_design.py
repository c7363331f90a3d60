"""Differentiable equilibria and special points (issue 8), against independent computations.

* Implicit-function-theorem gradients of equilibrium measures vs central finite
  differences of Newton solves (steps 1e-3 and 2e-3, Richardson-extrapolated, warm-started),
  to 1e-6 relative (to the derivative, or to 1e-3 for a smaller one), at three
  points of the bigon's buckled branch (w/t = 8) and at two points of the 6-cell ring
  with per-cell angles (the inward branch, the cells at different angles).
* d gamma_B1 / d(w/t) from the differentiable special point (minimally augmented
  system) vs the slope of the B1 locus traced by ``continuation.locus_values``
  (Richardson-extrapolated central differences of the traced locus), to 1e-6.
* The free chain composed from bigon cells is an exact equilibrium; the design
  history file round-trips and refuses a foreign file.

Default suite: the textbook problems (analytic derivatives, forward and reverse, and a
fold's location) and the design history file. Slow (``-m slow``), because compiling the
strip networks' derivative kernels takes minutes (run times: docs/findings/test-run-times.md):
the scene gradients, the locus slope, the composed chain, and the
optimisation studies of ``rodnet.studies.design``.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import continuation as C
from continuation.implicit import equilibrium, special_point, special_point_inputs
from continuation.newton import newton
from rodnet.scenes import build_scene

DEG = math.pi / 180
H = 1e-3  # finite-difference step (rad for angles, and for w/t), Richardson-extrapolated
REL = 1e-6


def central_difference(problem, u, params, name, measure):
    """Richardson-extrapolated central differences ``(4 D(h) - D(2h)) / 3`` (error O(h^4)),
    ``D(h) = (m(p + h) - m(p - h)) / 2h``, with Newton solves warm-started at ``u`` (tol 1e-13)."""
    vals = {}
    for s in (2.0, 1.0, -1.0, -2.0):
        q = dict(params)
        q[name] += s * H
        r = newton(problem, u, q, tol=1e-13, max_iter=30)
        assert bool(r.converged)
        vals[s] = float(measure(r.u, problem.inputs(q)))
    d1 = (vals[1.0] - vals[-1.0]) / (2 * H)
    d2 = (vals[2.0] - vals[-2.0]) / (4 * H)
    return (4 * d1 - d2) / 3


def assert_gradients_match(problem, u, params, measures, names):
    """IFT gradients of every measure in every parameter vs central differences."""
    p = problem.inputs(problem.param_values(params))
    jitted = {k: jax.jit(m) for k, m in measures.items()}

    def all_measures(q):
        sol = equilibrium(problem, u, q, tol=1e-13)
        return jnp.stack([jitted[k](sol.u, q) for k in measures])

    jac = jax.jacfwd(all_measures)(p)
    worst = 0.0
    for name in names:
        for i, (k, m) in enumerate(jitted.items()):
            fd = central_difference(problem, u, params, name, m)
            ift = float(jac[name][i])
            scale = max(abs(fd), 1e-3)  # measures of order 1; an exactly-zero derivative compares absolutely
            err = abs(ift - fd) / scale
            worst = max(worst, err)
            assert err <= REL, f"d{k}/d{name}: IFT {ift!r} vs central difference {fd!r} (rel {err:.2e})"
    return worst


@pytest.fixture(scope="module")
def bigon_scene():
    return build_scene("bigon", w_over_t=2.0, segments=4, steps=8)


@pytest.fixture(scope="module")
def buckled8(bigon_scene):
    from rodnet.studies.bigon import buckled_from_b1

    branch, _ = buckled_from_b1(bigon_scene, 8.0, to_deg=40.0)
    return branch


@pytest.mark.slow
def test_bigon_gradients_match_central_differences(bigon_scene, buckled8):
    from rodnet.studies.bigon import point_near

    P = bigon_scene.problem
    for gdeg in (10.0, 20.0, 35.0):
        pt = point_near(buckled8, gdeg)
        assert abs(pt.measures["alpha"]) > 0.1  # a buckled, non-trivial point
        measures = {k: P.measures[k] for k in ("alpha", "epsilon", "psi", "theta")}
        assert_gradients_match(P, pt.u, dict(pt.params), measures, ("gamma", "w_over_t"))


@pytest.mark.slow
def test_ring_gradients_match_central_differences():
    from rodnet.scenes.chain import chain, gamma_names, node_positions
    from rodnet.scenes.ring import ring

    sc = chain(6, 8.0, ends="ring")
    P = sc.problem
    names = gamma_names(6)
    g0 = 2 * DEG
    u = np.asarray(ring(6, 8.0).start(g0, "circle"))  # same unknown layout as the ring scene
    params = P.param_values({n: g0 for n in names})
    # natural continuation to cells at different angles (12, 14, ..., 22 deg)
    for t in np.linspace(0.0, 1.0, 11)[1:]:
        for i, n in enumerate(names):
            params[n] = g0 + t * (10 + 2 * i) * DEG
        r = newton(P, u, params, tol=1e-12, max_iter=30)
        assert bool(r.converged)
        u = np.asarray(r.u)
    measures = {
        "epsilon": P.measures["epsilon"],
        "x_3": lambda u_, p_: node_positions(sc, u_, p_)[3, 0],
        "y_3": lambda u_, p_: node_positions(sc, u_, p_)[3, 1],
    }
    for step in range(2):
        if step:
            params = dict(params, w_over_t=6.0)
            r = newton(P, u, params, tol=1e-12, max_iter=30)
            assert bool(r.converged)
            u = np.asarray(r.u)
        assert_gradients_match(P, u, params, measures, names + ("w_over_t",))


@pytest.mark.slow
def test_b1_gradient_matches_the_slope_of_the_traced_locus(bigon_scene):
    P = bigon_scene.problem
    w0 = 2.0
    g0 = 40 * DEG
    planar = C.trace(P, np.asarray(bigon_scene.start(g0)), "gamma", params={"gamma": g0, "w_over_t": w0},
                     bounds=(g0, 50 * DEG), ds=0.05, ds_max=0.1, tol=1e-12, locate_tol=1e-10)
    b1 = planar.find("B1")
    pt = planar.point(b1.index)
    aug, w_guess, p = special_point_inputs(P, "gamma", "bp", pt.u, dict(pt.params))

    def gamma_b1(wt):
        return special_point(aug, w_guess, {**p, "w_over_t": wt}, tol=1e-12).u[-1]

    wt = jnp.asarray(np.float64(w0))
    g_b1 = float(gamma_b1(wt))
    assert g_b1 == pytest.approx(b1.params["gamma"], abs=1e-8)  # the special point is B1
    slope_ift = float(jax.jacfwd(gamma_b1)(wt))
    # slope of the locus traced by continuation: central differences at h and 2h, Richardson
    opts = dict(ds=0.01, ds_max=0.01, tol=1e-12)
    at = {}
    for h in (1e-3, 2e-3):
        for s in (1, -1):
            (point,) = C.locus_values(planar, "B1", "w_over_t", [w0 + s * h], problem=P, **opts)
            at[s * h] = point.params["gamma"]
    d1 = (at[1e-3] - at[-1e-3]) / 2e-3
    d2 = (at[2e-3] - at[-2e-3]) / 4e-3
    slope_locus = (4 * d1 - d2) / 3
    assert abs(slope_ift - slope_locus) <= REL * abs(slope_locus), (slope_ift, slope_locus)


@pytest.mark.slow
def test_free_chain_of_bigon_cells_is_exact(bigon_scene):
    from continuation.problem import as_param_dict
    from rodnet.scenes.chain import chain, chain_start, node_positions
    from rodnet.studies.bigon import buckled_cells

    gammas = np.radians([12.0, 20.0, 30.0])
    cells, cell_params = buckled_cells(bigon_scene, 8.0, gammas, to_deg=40.0)
    sc = chain(3, 8.0, ends="free")
    u, params = chain_start(sc, cells, gammas, bigon_scene, cell_params)
    p = as_param_dict(params)
    assert float(jnp.max(jnp.abs(sc.problem.residual(jnp.asarray(u), p)))) <= 1e-10
    X = np.asarray(node_positions(sc, jnp.asarray(u), p))
    # each chord has the single bigon's length |B| and the cells turn in the x-y plane
    for i, (c, q) in enumerate(zip(cells, cell_params)):
        xb = bigon_scene.describe(c, q)["B_position"]
        assert np.linalg.norm(X[i + 1] - X[i]) == pytest.approx(np.linalg.norm(xb), abs=1e-10)
    np.testing.assert_allclose(X[:, 2], 0.0, atol=1e-10)


def test_design_history_round_trips_and_refuses_foreign_files(tmp_path):
    import h5py

    from rodnet.design import Bounded, DesignError, History, load_history

    h = History(names=("gamma_1",), units={"gamma_1": "rad"}, info={"study": "t"})
    h.append(1.0, 0.5, 0.0, 3, 0.1, {"gamma_1": 0.3})
    h.append(0.25, 0.1, 1.0, 2, 0.2, {"gamma_1": 0.35})
    h.status = "converged"
    path = tmp_path / "h.h5"
    h.save(str(path))
    back = load_history(str(path))
    assert back.loss == h.loss and back.params == h.params and back.status == "converged"
    assert back.units == {"gamma_1": "rad"} and back.info == {"study": "t"} and back.iterations == 1
    foreign = tmp_path / "other.h5"
    with h5py.File(foreign, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(DesignError, match="not a rodnet design history"):
        load_history(str(foreign))
    with pytest.raises(DesignError, match="lo < hi"):
        Bounded(1.0, 0.5)
    b = Bounded(0.1, 2.0)
    assert float(b.value(b.latent(0.7))) == pytest.approx(0.7, abs=1e-14)


# -- the optimisation studies (slow: minutes each on 2 cores) ---------------------------------------------
@pytest.mark.slow
def test_b1_designed_to_30_degrees_is_confirmed_by_a_trace():
    from rodnet.studies.design import b1_at

    r = b1_at(30.0)
    assert abs(r["gamma_deg"] - 30.0) < 1e-7
    assert abs(r["confirm_deg"] - 30.0) < 1e-6  # independent planar trace at the found w/t


@pytest.mark.slow
def test_three_loop_stability_designed_to_50_degrees_is_confirmed_by_a_trace():
    from rodnet.studies.design import three_loop_at

    r = three_loop_at(50.0)
    assert r["multiplicity"] == 2
    assert abs(r["confirm_deg"] - 50.0) < 1e-6
    assert 4.0 < r["w_over_t"] < 8.0  # Table 1: 55.64 deg at w/t = 4, 48.47 at 8


@pytest.mark.slow
def test_arch_inverse_problem_recovers_hidden_angles():
    from rodnet.studies.design import arch_inverse

    r = arch_inverse()
    assert min(abs(a - b) for a, b in zip(r["start_deg"], r["hidden_deg"])) >= 20.0
    assert r["max_error_deg"] * DEG < 1e-6


@pytest.mark.slow
def test_arch_shape_puts_the_nodes_on_the_half_ellipse_without_crossing():
    from rodnet.studies.design import arch_shape

    r = arch_shape(rise_ratio=0.9)
    assert r["start_fit_error"] > 1e-2  # the target is not the start
    assert r["fit_error"] < 1e-8
    assert r["clearance"] > 0.05  # no two cells that share no node come near each other


def test_ellipse_radial_gap_is_the_distance_along_the_ray():
    """A point at ``(1 + f) r_e(theta)`` lies ``f r_e`` outside the ellipse, ``r_e = ab/sqrt(b^2c^2 + a^2s^2)``;
    points on the ellipse ``(a cos t, b sin t)`` have gap 0."""
    from rodnet.studies.design import ellipse_radial_gap

    a, b = 2.0, 1.0
    for theta in (0.0, 0.7, 1.5, 2.9):
        r_e = a * b / np.hypot(b * np.cos(theta), a * np.sin(theta))
        for f in (-0.3, 0.1):
            gap = float(ellipse_radial_gap((1 + f) * r_e * np.cos(theta), (1 + f) * r_e * np.sin(theta), a, b))
            assert abs(gap - f * r_e) < 1e-13
    t = np.linspace(0.1, 3.0, 7)
    assert np.max(np.abs(np.asarray(ellipse_radial_gap(a * np.cos(t), b * np.sin(t), a, b)))) < 1e-14


def test_implicit_derivatives_of_textbook_problems_are_analytic():
    """``u^3 + a u = b`` (and ``v = a u^2``): ``du/db = 1/(3u^2 + a)``, ``du/da = -u/(3u^2 + a)``, forward
    and reverse; the fold of ``u^2 + eta u = lam`` at ``lam* = -eta^2/4``: ``dlam*/deta = -eta/2``."""
    from continuation.problem import Problem

    P = Problem(residual=lambda u, p: jnp.stack([u[0] ** 3 + p["a"] * u[0] - p["b"], u[1] - p["a"] * u[0] ** 2]),
                n_unknowns=2, params={"a": 1.5, "b": 2.0})
    p = P.inputs(P.param_values())
    sol = lambda q: equilibrium(P, jnp.array([1.0, 1.0]), q, tol=1e-14).u
    x = float(sol(p)[0])
    assert x**3 + 1.5 * x == pytest.approx(2.0, abs=1e-13)
    J = jax.jacfwd(sol)(p)
    assert float(J["b"][0]) == pytest.approx(1 / (3 * x * x + 1.5), rel=1e-13)
    assert float(J["a"][0]) == pytest.approx(-x / (3 * x * x + 1.5), rel=1e-13)
    G = jax.grad(lambda q: sol(q)[1])(p)  # reverse mode through the same rule: v = a u^2
    assert float(G["a"]) == pytest.approx(x * x + 2 * 1.5 * x * float(J["a"][0]), rel=1e-12)
    assert float(G["b"]) == pytest.approx(2 * 1.5 * x * float(J["b"][0]), rel=1e-12)
    Q = Problem(residual=lambda u, p: jnp.stack([u[0] ** 2 + p["eta"] * u[0] - p["lam"]]), n_unknowns=1,
                params={"lam": 0.0, "eta": 1.0})
    aug, w0, pa = special_point_inputs(Q, "lam", "fold", jnp.array([-0.4]), {"lam": -0.2, "eta": 1.0})
    lam = lambda eta: special_point(aug, w0, {**pa, "eta": eta}, tol=1e-14).u[-1]
    for eta in (1.0, 0.6):
        e = jnp.asarray(np.float64(eta))
        assert float(lam(e)) == pytest.approx(-eta * eta / 4, abs=1e-13)
        assert float(jax.jacfwd(lam)(e)) == pytest.approx(-eta / 2, rel=1e-12)
