"""The bigon scene (rodnet.scenes.bigon): exact planar start, counts, structured Jacobian,
and the paper's bifurcations B1 (45.5 deg) and B2 (91.1 deg) for w/t = 2 along the planar family."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)

from rodnet.material import rigidity_ratios  # noqa: E402
from rodnet.scenes import bigon, from_description  # noqa: E402
from rodnet.scenes.bigon import planar_bigon_states  # noqa: E402

DEG = math.pi / 180


@pytest.fixture(scope="module")
def scene():
    """The default scene (Dopri8, unrolled tableau, M = 4, 8 steps)."""
    return bigon(2.0)


@pytest.fixture(scope="module")
def scene_r():
    """The same discretisation driven by ``solver.step`` (same numbers to rounding, cheaper to
    compile, slower to run)."""
    return bigon(2.0, method="step")


@pytest.fixture(scope="module")
def kernels(scene_r):
    pr = scene_r.problem
    jac = jax.jit(pr.jacobian)
    res = jax.jit(pr.residual)
    F_gamma = jax.jit(lambda u, p: jax.jacfwd(lambda g: pr.residual(u, {**p, "gamma": g}))(p["gamma"]))
    dstart = jax.jit(jax.jacfwd(scene_r.start))
    return res, jac, F_gamma, dstart


def test_planar_start_is_exact(scene):
    res = jax.jit(scene.problem.residual)
    for gdeg in (1.0, 45.0, 90.0, 179.0):
        g = gdeg * DEG
        r = res(scene.start(g), scene.params(gamma=g))
        assert float(jnp.max(jnp.abs(r))) <= 1e-12, gdeg


def test_counts_and_parameters():
    for M in (1, 4):
        sc = bigon(2.0, segments=M)
        assert sc.problem.n_unknowns == 2 * (13 * M + 1) + 3
    assert bigon(2.0, segments=1).problem.n_unknowns == 31
    sc = bigon(2.0)
    assert set(sc.problem.params) == {"gamma", "w_over_t"}
    assert sc.problem.units["gamma"] == "rad" and sc.problem.units["alpha"] == "rad"
    assert set(sc.problem.measures) == {"alpha", "epsilon", "psi", "theta", "phi", "mu_max"}
    assert sc.problem.description["scene"] == "bigon"
    a, b = rigidity_ratios(8.0)
    sc_ab = bigon(a=a, b=b)
    assert set(sc_ab.problem.params) == {"gamma", "a", "b"} and sc_ab.problem.params["b"] == b
    rebuilt = from_description(json.loads(json.dumps(sc_ab.problem.description)))
    assert rebuilt.problem.description == sc_ab.problem.description
    assert rebuilt.problem.params == sc_ab.problem.params | {"gamma": rebuilt.problem.params["gamma"]}
    with pytest.raises(ValueError, match="w/t"):
        bigon(0.0)
    with pytest.raises(ValueError, match="w/t"):
        bigon(float("nan"))
    with pytest.raises(ValueError):
        bigon(a=1.0)
    with pytest.raises(ValueError):
        bigon(2.0, segments=0)
    with pytest.raises(ValueError):
        bigon(2.0, solver="euler")


def test_shooting_options_value_or_its_fields_as_keywords_build_the_same_scene():
    from rodnet.errors import SceneError
    from rodnet.network import NetworkError
    from rodnet.scenes import build_scene
    from rodnet.scenes.chain import chain
    from rodnet.shooting import ShootingOptions

    opts = ShootingOptions(segments=3, steps=4, solver="TSIT5", method="rolled")
    assert opts.solver == "tsit5" and opts.to_json() == {"segments": 3, "steps": 4, "solver": "tsit5", "method": "rolled"}
    by_value = bigon(2.0, shooting_options=opts)
    by_keywords = bigon(2.0, segments=3, steps=4, solver="tsit5", method="rolled")
    assert by_value.problem.description == by_keywords.problem.description
    assert by_value.shooting.options == opts and by_value.problem.n_unknowns == 2 * (13 * 3 + 1) + 3
    # a keyword replaces that field of the value; None is "not given"
    assert bigon(2.0, shooting_options=opts, steps=6, segments=None).shooting.options == opts.replace(steps=6)
    # a default that depends on the builder's arguments: the ring chain keeps 2 segments with other steps
    assert chain(3, ends="ring", steps=4).shooting.options == ShootingOptions(segments=2, steps=4)
    assert chain(3, steps=4).shooting.segments == 4
    # the registry checks options against the signature that lists the fields
    assert build_scene("bigon", segments=3).shooting.segments == 3
    with pytest.raises(SceneError, match="does not take these options"):
        build_scene("bigon", segment=3)
    with pytest.raises(NetworkError, match="segments per strip must be a positive integer"):
        ShootingOptions(segments=0)
    with pytest.raises(ValueError, match="steps per segment must be a positive integer"):
        bigon(2.0, steps=0)
    with pytest.raises(TypeError, match="must be a ShootingOptions"):
        bigon(2.0, shooting_options={"segments": 3})


def test_structured_jacobian_equals_jacfwd(scene_r, kernels):
    _, jac, _, _ = kernels
    g = 60 * DEG
    p = scene_r.params(gamma=g)
    rng = np.random.default_rng(3)
    u = scene_r.start(g) + 0.05 * jnp.asarray(rng.normal(size=scene_r.problem.n_unknowns))
    J = jac(u, p)
    Jref = jax.jit(jax.jacfwd(scene_r.problem.residual))(u, p)
    assert float(jnp.max(jnp.abs(J - Jref)) / jnp.max(jnp.abs(Jref))) < 1e-10


def test_measures_and_centerlines_on_planar_family(scene_r):
    g = 70 * DEG
    u, p = scene_r.start(g), scene_r.params(gamma=g)
    d = scene_r.describe(u, p)
    a, b = rigidity_ratios(2.0)
    assert abs(d["alpha"]) < 1e-14 and d["mu_max"] == 0.0
    assert d["epsilon"] == pytest.approx(b * g**2, rel=1e-13)  # two arcs of curvature gamma, l = 1
    assert (d["psi"], d["theta"]) == (0.0, 0.0) and d["phi"] == pytest.approx(g / 2, abs=1e-15)
    np.testing.assert_allclose(d["B_position"], [2 * math.sin(g / 2) / g, 0.0, 0.0], atol=1e-13)
    X, d1 = scene_r.centerlines(u, p, n_samples=33)
    assert X.shape == d1.shape == (2, 33, 3)
    exact = planar_bigon_states(g, jnp.linspace(0, 1, 33))[..., 10:13]
    np.testing.assert_allclose(X, exact, atol=1e-13)
    assert np.all(X[0, :, 2] >= -1e-15) and np.all(X[1, :, 2] <= 1e-15)  # strip 1 is the upper arc
    np.testing.assert_allclose(d1[0, 0], [-math.sin(g / 2), 0.0, math.cos(g / 2)], atol=1e-15)


def test_newton_returns_to_the_planar_solution(scene_r, kernels):
    res, jac, _, _ = kernels
    g = 30 * DEG
    u_star, p = scene_r.start(g), scene_r.params(gamma=g)
    u = u_star + 1e-3 * jnp.asarray(np.random.default_rng(5).normal(size=u_star.shape))
    for _ in range(8):
        u = u - jnp.linalg.solve(jac(u, p), res(u, p))
    assert float(jnp.max(jnp.abs(res(u, p)))) < 1e-12
    assert float(jnp.max(jnp.abs(u - u_star))) < 1e-9


def _bordered(scene_r, kernels, gamma):
    """Sign of det [[F_u, F_gamma], [t^T]] and the singular values of F_u on the planar family."""
    _, jac, F_gamma, dstart = kernels
    u, p = scene_r.start(gamma), scene_r.params(gamma=gamma)
    t = np.append(np.asarray(dstart(gamma)), 1.0)
    t /= np.linalg.norm(t)
    Fu = np.asarray(jac(u, p))
    A = np.block([[Fu, np.asarray(F_gamma(u, p))[:, None]], [t[None, :]]])
    return np.linalg.slogdet(A)[0], np.linalg.svd(Fu, compute_uv=False)


def test_bifurcations_B1_and_B2_w_over_t_2(scene_r, kernels):
    s30, sv30 = _bordered(scene_r, kernels, 30 * DEG)
    s45, _ = _bordered(scene_r, kernels, 45 * DEG)
    s46, _ = _bordered(scene_r, kernels, 46 * DEG)
    assert sv30[-1] > 1e-5  # nonsingular at 30 deg
    assert s30 == s45 and s45 != s46  # B1 between 45 and 46 deg
    lo, hi = 45.0, 46.0  # bisection on the sign: the paper's 45.5 deg
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _bordered(scene_r, kernels, mid * DEG)[0] == s45 else (lo, mid)
    assert 45.45 < lo < 45.55
    _, sv_b1 = _bordered(scene_r, kernels, 0.5 * (lo + hi) * DEG)
    assert sv_b1[-1] < 1e-2 * sv30[-1]  # the smallest singular value nearly vanishes at B1
    # B2 (the S mode) between 91.0 and 91.2 deg, paper 91.1
    assert _bordered(scene_r, kernels, 91.0 * DEG)[0] != _bordered(scene_r, kernels, 91.2 * DEG)[0]


@pytest.mark.slow
def test_default_method_structured_jacobian_equals_jacfwd(scene):
    g = 60 * DEG
    p = scene.params(gamma=g)
    u = scene.start(g) + 0.05 * jnp.asarray(np.random.default_rng(3).normal(size=scene.problem.n_unknowns))
    J = jax.jit(scene.problem.jacobian)(u, p)
    Jref = jax.jit(jax.jacfwd(scene.problem.residual))(u, p)
    assert float(jnp.max(jnp.abs(J - Jref)) / jnp.max(jnp.abs(Jref))) < 1e-10
