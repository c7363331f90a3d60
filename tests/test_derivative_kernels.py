"""Derivatives of F_u without nested forward mode: central differences of F_u itself
(``continuation.differences``, the ``second_derivatives="differences"`` augmented systems), the
host special-point solver on the compiled continuation kernels (``continuation.host_special``)
and the host locus continuation (``continuation.host_locus``, ``second_derivatives="host"``),
against analytic values and the exact forward-mode path."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import continuation as C
from continuation.differences import differenced
from continuation.host_special import HostSpecialPoint
from continuation.implicit import special_point, special_point_inputs
from continuation.locus import locus_data


def symmetric_pair():
    # (lam - mu^2 - mu) x - x^3 - 2 x y^2 = 0 and the same with x <-> y: a double branch point at the
    # origin for lam = mu^2 + mu (the problem of tests/test_engine.py)
    def f(u, p):
        x, y = u
        c = p["lam"] - p["mu"] ** 2 - p["mu"]
        return jnp.array([c * x - x**3 - 2 * x * y**2, c * y - y**3 - 2 * y * x**2])

    return C.Problem(f, 2, {"lam": -0.5, "mu": 0.0}, measures={"x": lambda u, p: u[0]})


def test_differenced_tangent_matches_forward_mode():
    def fun(x):
        u, q = x
        return jnp.outer(jnp.sin(u * q["a"]), jnp.exp(0.3 * u)) * q["b"]

    g = differenced(fun)
    x = (jnp.array([0.3, -1.2, 2.0]), {"a": jnp.float64(1.7), "b": jnp.float64(-0.4)})
    for dx in ((jnp.array([1.0, 0.5, -2.0]), {"a": jnp.float64(0.0), "b": jnp.float64(0.0)}),
               (jnp.zeros(3), {"a": jnp.float64(3.0), "b": jnp.float64(0.0)}),
               (jnp.array([0.1, 0.0, 0.2]), {"a": jnp.float64(-0.5), "b": jnp.float64(2.0)})):
        exact = jax.jvp(fun, (x,), (dx,))[1]
        approx = jax.jvp(g, (x,), (dx,))[1]
        np.testing.assert_allclose(approx, exact, rtol=0, atol=1e-9 * float(jnp.max(jnp.abs(exact))))
    zero = (jnp.zeros(3), {"a": jnp.float64(0.0), "b": jnp.float64(0.0)})
    assert float(jnp.max(jnp.abs(jax.jvp(g, (x,), (zero,))[1]))) == 0.0


def test_cusp_fold_locus_by_differences():
    prob = C.Problem(lambda u, p: jnp.array([u[0] ** 3 - p["lam"] * u[0] - p["mu"]]), 1, {"lam": 3.0, "mu": 0.1},
                     measures={"x": lambda u, p: u[0]})
    b = C.trace(prob, np.array([-1.7]), "lam", bounds=(-1.0, 3.0), direction=-1, locate_tol=1e-12, tol=1e-13)
    loc = C.locus(b, "F1", "mu", bounds=(0.01, 0.5), tol=1e-13, second_derivatives="differences")
    lam, mu = loc.params["lam"], loc.params["mu"]
    assert loc.status == "complete" and len(loc) > 5
    assert mu.max() == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(27 * mu**2, 4 * lam**3, atol=1e-8)  # the cusp's fold curve


def test_double_branch_point_locus_by_differences():
    prob = symmetric_pair()
    b = C.trace(prob, np.zeros(2), "lam", bounds=(-0.5, 0.5), locate_tol=1e-12, tol=1e-12)
    (bp,) = b.specials("bp")
    loc = C.locus(b, bp.label, "mu", bounds=(0.0, 0.8), tol=1e-12, second_derivatives="differences")
    lam, mu = loc.params["lam"], loc.params["mu"]
    assert loc.status == "complete" and len(loc) > 5
    np.testing.assert_allclose(lam, mu**2 + mu, atol=1e-10)
    assert np.max(np.abs(loc.measures["delta"])) < 1e-12
    assert np.max(loc.measures["g_split"]) < 1e-10


def test_special_point_derivative_by_differences_is_analytic():
    # the fold of u^2 + eta u = lam at lam* = -eta^2/4: d lam*/d eta = -eta/2
    Q = C.Problem(residual=lambda u, p: jnp.stack([u[0] ** 2 + p["eta"] * u[0] - p["lam"]]), n_unknowns=1,
                  params={"lam": 0.0, "eta": 1.0})
    aug, w0, pa = special_point_inputs(Q, "lam", "fold", jnp.array([-0.4]), {"lam": -0.2, "eta": 1.0},
                                       second_derivatives="differences")
    lam = lambda eta: special_point(aug, w0, {**pa, "eta": eta}, tol=1e-14).u[-1]
    for eta in (1.0, 0.6):
        e = jnp.asarray(np.float64(eta))
        assert float(lam(e)) == pytest.approx(-eta * eta / 4, abs=1e-13)
        assert float(jax.jacfwd(lam)(e)) == pytest.approx(-eta / 2, rel=1e-9)


def test_host_special_point_fold_is_analytic():
    Q = C.Problem(residual=lambda u, p: jnp.stack([u[0] ** 2 + p["eta"] * u[0] - p["lam"]]), n_unknowns=1,
                  params={"lam": 0.0, "eta": 1.0})
    host = HostSpecialPoint(Q, "lam", "fold")
    data = locus_data(Q, np.array([-0.4]), {"lam": -0.2, "eta": 1.0}, param="lam")
    w = np.array([-0.4, -0.2])
    for eta in (1.0, 0.6):
        sol = host.solve(w, {"eta": eta}, data, tol=1e-14)
        assert sol.converged
        assert sol.w[-1] == pytest.approx(-eta * eta / 4, abs=1e-13)
        assert sol.w[0] == pytest.approx(-eta / 2, abs=1e-12)
        dw = host.derivative(sol.w, {"eta": eta}, data, ["eta"])
        assert dw.shape == (2, 1)
        assert dw[-1, 0] == pytest.approx(-eta / 2, rel=1e-9)
        assert dw[0, 0] == pytest.approx(-0.5, rel=1e-9)  # u* = -eta/2
        w = sol.w


def test_host_double_branch_point_matches_analytic_and_forward_mode():
    prob = symmetric_pair()
    b = C.trace(prob, np.zeros(2), "lam", bounds=(-0.5, 0.5), locate_tol=1e-12, tol=1e-12)
    (bp,) = b.specials("bp")
    pt = b.point(bp.index)
    host = HostSpecialPoint(prob, "lam", "bp", 2)
    aug, w_guess, p = special_point_inputs(prob, "lam", "bp", pt.u, dict(pt.params), 2)
    data = {k: np.asarray(p[k]) for k in aug.data}
    exact = lambda mu: special_point(aug, w_guess, {**p, "mu": mu}, tol=1e-13).u
    for mu in (0.0, 0.3):
        sol = host.solve(np.asarray(w_guess), {"mu": mu}, data, tol=1e-13)
        assert sol.converged
        assert sol.w[-1] == pytest.approx(mu * mu + mu, abs=1e-12)
        dw = host.derivative(sol.w, {"mu": mu}, data, ["mu"])[:, 0]
        assert dw[-1] == pytest.approx(2 * mu + 1, rel=1e-9)
        m = jnp.asarray(np.float64(mu))
        np.testing.assert_allclose(sol.w, np.asarray(exact(m)), atol=1e-12)
        np.testing.assert_allclose(dw, np.asarray(jax.jacfwd(exact)(m)), atol=1e-9)


def simple_pitchfork():
    # (lam - mu^2) x - x^3 + x y = 0, y - lam x^2 = 0: the trivial branch u = 0 has a pitchfork
    # (symmetric under x -> -x) at lam = mu^2
    def f(u, p):
        x, y = u
        return jnp.array([(p["lam"] - p["mu"] ** 2) * x - x**3 + x * y, y - p["lam"] * x**2])

    return C.Problem(f, 2, {"lam": -0.5, "mu": 0.2}, measures={"x": lambda u, p: u[0]})


@pytest.mark.parametrize("case", ["cusp_fold", "pitchfork", "double_point"])
def test_host_locus_matches_the_exact_locus_point_by_point(case):
    # the host continuation (continuation.host_locus) and the exact augmented problem (nested forward
    # mode) land on the same requested mu values; the residual is exact in both, so the points agree
    # to the corrector's tolerance, far below the tolerance stated here
    if case == "cusp_fold":
        prob = C.Problem(lambda u, p: jnp.array([u[0] ** 3 - p["lam"] * u[0] - p["mu"]]), 1, {"lam": 3.0, "mu": 0.1},
                         measures={"x": lambda u, p: u[0]})
        b = C.trace(prob, np.array([-1.7]), "lam", bounds=(-1.0, 3.0), direction=-1, locate_tol=1e-12, tol=1e-13)
        label, values, analytic = "F1", [0.2, 0.35, 0.5, 0.05, 0.02], lambda lam, mu: 27 * mu**2 - 4 * lam**3
    elif case == "pitchfork":
        prob = simple_pitchfork()
        b = C.trace(prob, np.zeros(2), "lam", bounds=(-0.5, 0.5), locate_tol=1e-12, tol=1e-13)
        label, values, analytic = b.specials("bp")[0].label, [0.4, 0.6, 0.0, -0.3], lambda lam, mu: lam - mu**2
    else:
        prob = symmetric_pair()
        b = C.trace(prob, np.zeros(2), "lam", bounds=(-0.5, 0.5), locate_tol=1e-12, tol=1e-12)
        label, values, analytic = b.specials("bp")[0].label, [0.3, 0.8], lambda lam, mu: lam - mu**2 - mu
    kw = dict(tol=1e-13, ds=0.05, ds_max=0.2)
    exact = C.locus_values(b, label, "mu", values, **kw)
    host = C.locus_values(b, label, "mu", values, second_derivatives="host", **kw)
    for pe, ph, v in zip(exact, host, values):
        assert ph.params["mu"] == v and pe.params["mu"] == pytest.approx(v, abs=1e-12)
        assert ph.params["lam"] == pytest.approx(pe.params["lam"], abs=1e-10)
        np.testing.assert_allclose(ph.u, pe.u, rtol=0, atol=1e-10)
        assert abs(analytic(ph.params["lam"], v)) < 1e-10
    # the whole locus: a branch with the exact path's columns, ending exactly on the bound
    mu0 = b.find(label).params["mu"]
    bounds = (min(values + [mu0]), max(values))
    loc = C.locus(b, label, "mu", bounds=bounds, second_derivatives="host", **kw)
    ref = C.locus(b, label, "mu", bounds=bounds, **kw)
    assert loc.status == "complete" and len(loc) > 3
    assert loc.param_names == ref.param_names and loc.measure_names == ref.measure_names
    assert loc.params["mu"][-1] == max(values) and loc.specials("end")[0].info["reason"] == "bound"
    np.testing.assert_allclose(analytic(loc.params["lam"], loc.params["mu"]), 0.0, atol=1e-10)
    if "delta" in loc.measure_names:
        assert np.max(np.abs(loc.measures["delta"])) < 1e-12
