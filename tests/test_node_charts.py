"""Charted Euler angles of free nodes (``FreeRigid(chart=...)``, ``FrameSpring(chart=...)``).

A strip clamped along ``x`` and twisted by a tip moment ``T`` about ``x`` is straight
with the uniform twist ``tau = T`` (moments normalised by ``GJ``, length 1), its tip
frame turned by ``T`` about its chain direction. At ``T = pi/2`` the tip's 3-1-2
angles sit on their lock (``theta = pi/2``: a turn about ``d3`` is a turn in ``theta``),
so ``F_u`` is singular in the identity chart; in the chart of the turned frame the
same state has angles 0 and a regular ``F_u``, and Newton converges there. One
compiled problem per chart.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)

import continuation as C  # noqa: E402
from continuation.problem import Problem  # noqa: E402
from rodnet.integrate import Integrator  # noqa: E402
from rodnet.material import AspectRatio  # noqa: E402
from rodnet.network import Attach, Clamped, FrameSpring, FreeRigid, Network, NetworkError, Node, Strip  # noqa: E402
from rodnet.rotations import axis_angle  # noqa: E402
from rodnet.shooting import Shooting  # noqa: E402

QUARTER = tuple(float(v) for v in np.asarray(axis_angle(jnp.array([1.0, 0.0, 0.0]), math.pi / 2)))


def _twisted_strip(chart):
    tip = FreeRigid(moment=({"coef": 1.0, "param": "T"}, 0.0, 0.0), chart=chart)
    net = Network((Node("A", Clamped(), (Attach("s", 0),)), Node("B", tip, (Attach("s", 1),))),
                  (Strip("s", AspectRatio(2.0)),))
    sh = Shooting(net, 2, Integrator("dopri8", 8))
    prob = Problem(sh.residual, sh.n_unknowns, {"w_over_t": 2.0, "T": math.pi / 2}, jacobian=sh.jacobian,
                   description={"scene": "test-node-charts"})
    return sh, prob, tip


def _exact(sh, tip, T):
    """The straight strip with uniform twist ``T``: ``q(s)`` the turn by ``T s`` about ``x``."""
    s = np.arange(sh.M) / sh.M
    Y = np.zeros((1, sh.M, 13))
    Y[0, :, 5] = T
    Y[0, :, 6:10] = np.asarray(axis_angle(jnp.array([1.0, 0.0, 0.0]), T * jnp.asarray(s)))
    Y[0, :, 10] = s
    own = tip.own_from_frame(axis_angle(jnp.array([1.0, 0.0, 0.0]), T))
    return np.asarray(sh.pack(jnp.asarray(Y), jnp.zeros(1), jnp.asarray(own))), own


def test_a_chart_moves_the_lock_of_the_euler_angles_away_from_a_quarter_turn():
    T = math.pi / 2
    out = {}
    for name, chart in (("identity", (1.0, 0.0, 0.0, 0.0)), ("quarter", QUARTER)):
        sh, prob, tip = _twisted_strip(chart)
        u, own = _exact(sh, tip, T)
        p = prob.param_values({"T": T})
        residual = float(np.max(np.abs(np.asarray(prob.residual(jnp.asarray(u), prob.inputs(p))))))
        sv = np.linalg.svd(np.asarray(prob.jac_u(jnp.asarray(u), prob.inputs(p))), compute_uv=False)
        out[name] = (residual, sv[-1] / sv[0], own)
        if name == "quarter":
            # Newton from a perturbed state converges in the turned chart (quadratically)
            rng = np.random.default_rng(3)
            r = C.newton(prob, u + 1e-3 * rng.standard_normal(u.shape), p, tol=1e-12, max_iter=12)
            assert bool(r.converged) and int(r.iterations) <= 6
            np.testing.assert_allclose(np.asarray(r.u), u, atol=1e-10)
    # the exact state solves both (integration error of dopri8 only)
    assert out["identity"][0] < 1e-12 and out["quarter"][0] < 1e-12
    # identity chart: theta = pi/2 exactly, F_u singular; the turned chart: angles 0, F_u regular
    assert abs(out["identity"][2][1] - math.pi / 2) < 1e-12
    np.testing.assert_allclose(out["quarter"][2], 0.0, atol=1e-12)
    assert out["identity"][1] < 1e-12
    assert out["quarter"][1] > 1e-4


def test_charts_round_trip_through_json_and_refuse_a_non_unit_quaternion():
    kinds = (FreeRigid(chart=QUARTER), FrameSpring(target=QUARTER, stiffness={"coef": 1.0, "param": "k"}, chart=QUARTER))
    for kind in kinds:
        net = Network((Node("A", Clamped(), (Attach("s", 0),)), Node("B", kind, (Attach("s", 1),))),
                      (Strip("s", AspectRatio(2.0)),))
        assert Network.from_json(net.to_json()).nodes[1].kind == kind
        q = kind.frame(jnp.array([0.3, -0.2, 0.1]))
        np.testing.assert_allclose(kind.own_from_frame(q), [0.3, -0.2, 0.1], atol=1e-12)
    assert "chart" not in FreeRigid().to_json()
    with pytest.raises(NetworkError, match="unit norm"):
        FreeRigid(chart=(1.0, 1.0, 0.0, 0.0))


def test_ring_charts_keep_the_frames_and_the_absolute_angles():
    """A charted ring node: the same frames after conversion, and ``theta_<n-1>`` etc. still the
    paper's (absolute) angles of node ``n-1``; charts on the clamp or twice on a node are refused."""
    from rodnet.rotations import euler312_to_quat, rotation_matrix
    from rodnet.scenes.ring import ring
    from rodnet.scenes.ring_states import convert_nodes

    plain = ring(3, segments=1, steps=2)
    u = np.asarray(plain.start(0.1, "circle"))
    charts = ((1, QUARTER), (2, tuple(float(v) for v in np.asarray(axis_angle(jnp.array([0.0, 0.6, 0.8]), 2.0)))))
    charted = ring(3, segments=1, steps=2, charts=charts)
    params = {"w_over_t": 8.0, "gamma": 0.1}
    uc = convert_nodes(plain, charted, u, params)
    own_plain = np.asarray(plain.shooting.unpack(jnp.asarray(u))[2]).reshape(2, 3)
    own_charted = np.asarray(charted.shooting.unpack(jnp.asarray(uc))[2]).reshape(2, 3)
    for j in range(2):
        kind = charted.shooting.network.nodes[charted.shooting.network.node_index(str(j + 1))].kind
        np.testing.assert_allclose(np.asarray(rotation_matrix(kind.frame(jnp.asarray(own_charted[j])))),
                                   np.asarray(rotation_matrix(euler312_to_quat(*own_plain[j]))), atol=1e-13)
    p = plain.problem.param_values(params)
    angles = [float(charted.problem.measures[m](jnp.asarray(uc), p)) for m in ("psi_2", "theta_2", "phi_2")]
    np.testing.assert_allclose(np.asarray(rotation_matrix(euler312_to_quat(*angles))),
                               np.asarray(rotation_matrix(euler312_to_quat(*own_plain[1]))), atol=1e-13)
    with pytest.raises(NetworkError, match="free nodes 1..2"):
        ring(3, charts=((3, QUARTER),))
    with pytest.raises(NetworkError, match="at most one chart"):
        ring(3, charts=((1, QUARTER), (1, QUARTER)))
