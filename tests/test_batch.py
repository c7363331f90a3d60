"""Batched Newton solves (continuation.batch, rodnet.grid) equal single solves."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

import continuation as C
from continuation.batch import batch_newton, seeds_from_branches

DEG = math.pi / 180


def _cubic_system():
    """``u0^3 + u0 - lam = 0``, ``u1 - lam u0^2 = 0``: one regular solution for every ``lam``."""
    return C.Problem(
        lambda u, p: jnp.array([u[0] ** 3 + u[0] - p["lam"], u[1] - p["lam"] * u[0] ** 2]),
        2, {"lam": 0.0, "c": 1.0}, measures={"x": lambda u, p: u[0]},
    )


@pytest.mark.parametrize("refresh", ["always", "lazy", "broyden"])
def test_batched_equals_single_solves_on_a_textbook_system(refresh):
    prob = _cubic_system()
    lam = np.linspace(-3.0, 3.0, 23)  # 23 solves in chunks of 8: the last chunk is padded
    u0 = np.stack([np.zeros(23), np.ones(23)], axis=1)
    got = batch_newton(prob, u0, {"lam": lam}, tol=1e-13, chunk=8, refresh=refresh)
    assert got.converged.all() and len(got) == 23
    for i, v in enumerate(lam):
        one = C.newton(prob, u0[i], {"lam": v}, tol=1e-13)
        assert bool(one.converged)
        np.testing.assert_allclose(got.u[i], np.asarray(one.u), rtol=0, atol=1e-10)
        if refresh == "always":  # the same Newton iterates, solve by solve
            assert got.iterations[i] == int(one.iterations)
    np.testing.assert_allclose(got.measures["x"], got.u[:, 0], rtol=0, atol=0)
    if refresh != "always":
        always = batch_newton(prob, u0, {"lam": lam}, tol=1e-13, chunk=8)
        assert got.jacobians < always.jacobians  # chord / Broyden iterations reuse a Jacobian


def test_a_solve_that_cannot_converge_is_flagged_not_hidden():
    prob = C.Problem(lambda u, p: jnp.array([u[0] ** 2 + p["c"]]), 1, {"c": 1.0}, measures={"x": lambda u, p: u[0]})
    got = batch_newton(prob, np.array([[0.5], [0.5]]), {"c": np.array([1.0, -4.0])}, tol=1e-12, max_iter=40)
    assert got.converged.tolist() == [False, True]  # x^2 + 1 = 0 has no real root; x^2 = 4 has
    assert math.isnan(got.measures["x"][0]) and got.measures["x"][1] == pytest.approx(2.0, abs=1e-12)


def test_bad_inputs_have_clear_errors():
    prob = _cubic_system()
    with pytest.raises(C.ProblemError, match=r"shape \(B, 2\)"):
        batch_newton(prob, np.zeros((3, 5)))
    with pytest.raises(C.ProblemError, match="unknown parameter"):
        batch_newton(prob, np.zeros((3, 2)), {"mu": 1.0})
    with pytest.raises(C.ProblemError, match=r"shape \(3,\)"):
        batch_newton(prob, np.zeros((3, 2)), {"lam": np.zeros(4)})
    with pytest.raises(C.ProblemError, match="refresh"):
        batch_newton(prob, np.zeros((3, 2)), refresh="sometimes")


def test_seeds_interpolate_along_and_between_branches():
    branches = []
    for c in (1.0, 3.0):
        br = C.Branch("lam", ("lam", "c"), ("x",), 2, name=f"c={c}")
        for lam in (0.0, 1.0, 2.0):
            br.append(C.Point(u=np.array([lam, c * lam]), params={"lam": lam, "c": c}, measures={"x": lam},
                              tangent=np.zeros(3)))
        branches.append(br)
    u0, seeded = seeds_from_branches(branches, "lam", [0.5, 1.5, 5.0], "c", [1.0, 2.0, 4.0])
    assert seeded.tolist() == [[True, True, False]] * 3  # lam = 5 lies beyond both branches
    np.testing.assert_allclose(u0[1, 0], [0.5, 1.0])  # halfway between c = 1 and c = 3
    np.testing.assert_allclose(u0[2, 1], [1.5, 4.5])  # above the last branch: its values
    assert np.isnan(u0[0, 2]).all()


def test_bigon_grid_seeded_from_traced_branches_equals_single_solves():
    """A small (gamma, w/t) grid of the buckled bigon, seeded from branches traced at two w/t."""
    from rodnet.grid import solve_grid
    from rodnet.scenes import build_scene
    from rodnet.studies.bigon import buckled_from_b1

    scene = build_scene("bigon", segments=2, steps=4)
    opts = dict(ds=0.1, ds_max=0.5)
    seeds = [buckled_from_b1(scene, w, to_deg=30.0, options=opts)[0] for w in (4.0, 8.0)]
    gammas = np.array([15.0, 22.0, 29.0]) * DEG
    ws = np.array([4.0, 6.0, 8.0])
    grid = solve_grid(scene, "gamma", gammas, "w_over_t", ws, seeds, tol=1e-12, chunk=8, refresh="broyden")
    assert grid.seeded.all() and grid.converged.all()
    alpha = grid.measures["alpha"]
    assert np.all(alpha > 0.05)  # every point on the buckled (alpha > 0) family, not the planar one
    for wi, w in enumerate(ws):
        for gi, g in enumerate(gammas):
            start = seeds_from_branches(seeds, "gamma", [g], "w_over_t", [w])[0][0, 0]
            one = C.newton(scene.problem, start, {"gamma": g, "w_over_t": w}, tol=1e-12)
            assert bool(one.converged)
            np.testing.assert_allclose(grid.u[wi, gi], np.asarray(one.u), rtol=0, atol=1e-10)
    # alpha grows with gamma and with w/t on the buckled family (paper Fig. BigonAnisotropy c)
    assert np.all(np.diff(alpha, axis=1) > 0) and np.all(np.diff(alpha, axis=0) > 0)
