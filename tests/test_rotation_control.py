"""The rotation-control node (rodnet.network.RotationControl) on a single strip.

The default run has the pure twist (the multiplier against the exact torsional moment;
one compiled problem) and the JSON/error checks; the work-conjugacy check (three compiled
problems) and the PrescribedFrame and FrameSpring checks (one problem each) are slow
(run times: docs/findings/test-run-times.md).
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
from rodnet.network import Attach, Clamped, FrameSpring, Network, NetworkError, Node, PrescribedFrame, RotationControl, \
    Strip  # noqa: E402
from rodnet.rotations import axis_angle  # noqa: E402
from rodnet.shooting import Shooting  # noqa: E402

AXIS = (1.0, 0.4, 0.3)
TIP_FORCE = (0.0, 0.8, -0.5)


def _strip(kind):
    """One strip of w/t = 2 along x, clamped at its 0 end, ``kind`` at its 1 end."""
    net = Network((Node("A", Clamped(), (Attach("s", 0),)), Node("B", kind, (Attach("s", 1),))),
                  (Strip("s", AspectRatio(2.0)),))
    sh = Shooting(net, 2, Integrator("dopri8", 8))
    prob = Problem(sh.residual, sh.n_unknowns, {"w_over_t": 2.0, "phi": 0.0, "T": 0.0}, jacobian=sh.jacobian,
                   description={"scene": "test-rotation-control"})
    return sh, prob


def _straight(sh, own):
    """The straight unloaded strip along x (identity frames) with the tip node's ``own`` unknowns."""
    s = jnp.arange(sh.M) / sh.M
    Y = jnp.zeros((1, sh.M, 13)).at[0, :, 6].set(1.0).at[0, :, 10].set(s)
    return sh.pack(Y, jnp.zeros(1), jnp.asarray(own))


def _solve(prob, u, params):
    r = C.newton(prob, u, prob.param_values(params), tol=1e-12, max_iter=40)
    assert bool(r.converged), params
    return np.asarray(r.u)


def test_pure_twist_torque_is_the_torsional_moment():
    """A straight strip twisted at its tip by ``phi`` about its axis: ``tau = phi / L`` and the
    multiplier is the torsional moment ``GJ tau = phi`` (normalised ``GJ = 1``), exactly."""
    kind = RotationControl(axis=(1.0, 0.0, 0.0), angle="phi")
    sh, prob = _strip(kind)
    u = _straight(sh, kind.own_from_frame(jnp.array([1.0, 0.0, 0.0, 0.0])))
    phi = 2.5  # past a quarter turn, where a FreeRigid node's Euler angles lock
    for step in np.linspace(0.0, phi, 6):  # in steps: the condition fixes the twist modulo 2 pi
        u = _solve(prob, u, {"phi": step})
    Y, _, own = sh.unpack(jnp.asarray(u))
    assert float(own[3]) == pytest.approx(phi, abs=1e-10)
    np.testing.assert_allclose(np.asarray(Y[0, :, 5]), phi, atol=1e-10)  # tau along the strip
    q_tip = kind.frame(own)
    assert abs(float(jnp.dot(q_tip, axis_angle(jnp.array([1.0, 0.0, 0.0]), phi)))) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.slow
def test_torque_is_work_conjugate_and_moment_control_inverts_it():
    """A strip bent by a dead tip force and twisted about a skew axis: the multiplier is
    ``dPi/dphi`` (``Pi`` = elastic energy minus the force's work, central differences), the
    clamped tip at the same frame carries the reaction moment ``T g``, and moment control
    with ``torque = T`` returns the same state from a perturbed start."""
    ctrl = RotationControl(axis=AXIS, angle="phi", force=TIP_FORCE)
    sh, prob = _strip(ctrl)
    u = _straight(sh, ctrl.own_from_frame(jnp.array([1.0, 0.0, 0.0, 0.0])))
    # the force at phi = 0 first, then the twist in steps (each Newton solve starts at the last)
    for phi in np.linspace(0.0, 1.2, 7):
        u = _solve(prob, u, {"phi": phi})
    phi, h = 1.2, 1e-4
    _, _, own = sh.unpack(jnp.asarray(u))
    torque = float(own[3])
    assert abs(torque) > 0.1  # not vacuous

    @jax.jit
    def potential_jit(v, p):
        return jnp.sum(sh.strip_energies(v, p)) - jnp.dot(jnp.asarray(TIP_FORCE), sh.end_states(v, p)[1][0, 10:13])

    def potential(v, ph):
        return float(potential_jit(jnp.asarray(v), prob.param_values({"phi": ph})))

    plus, minus = _solve(prob, u, {"phi": phi + h}), _solve(prob, u, {"phi": phi - h})
    dpi = (potential(plus, phi + h) - potential(minus, phi - h)) / (2 * h)
    assert dpi == pytest.approx(torque, abs=1e-7)

    # the clamped tip at the node's frame and position: same strip states, reaction T g + 0
    q_tip = ctrl.frame(own)
    Y1 = jax.jit(sh.end_states)(jnp.asarray(u), prob.param_values({"phi": phi}))[1]
    clamp = Clamped(position=tuple(float(v) for v in Y1[0, 10:13]), frame=tuple(float(v) for v in q_tip / jnp.linalg.norm(q_tip)))
    shc, probc = _strip(clamp)
    Yc, muc, _ = sh.unpack(jnp.asarray(u))
    uc = _solve(probc, shc.pack(Yc, muc, jnp.zeros(0)), {})
    np.testing.assert_allclose(uc, np.asarray(shc.pack(Yc, muc, jnp.zeros(0))), atol=1e-9)
    from rodnet.strip import moment_cartesian

    pc = probc.param_values({})
    M1 = moment_cartesian(jax.jit(shc.end_states)(jnp.asarray(uc), pc)[1], shc.strip_params(pc))[0]
    # the strip's 1 end acts on the node with -M(1); the clamp's reaction balances it
    from rodnet.network import twist_gradient

    np.testing.assert_allclose(np.asarray(M1), torque * np.asarray(twist_gradient(ctrl.relative(q_tip), ctrl.axis)),
                               atol=1e-8)

    # moment control: torque T prescribed, the twist free
    free = RotationControl(axis=AXIS, torque="T", force=TIP_FORCE)
    shf, probf = _strip(free)
    Yf, muf, _ = sh.unpack(jnp.asarray(u))
    start = shf.pack(Yf, muf, jnp.asarray(free.own_from_frame(q_tip)) + 0.05)
    uf = _solve(probf, start, {"T": torque})
    np.testing.assert_allclose(uf, np.asarray(shf.pack(Yf, muf, jnp.asarray(own[:3]))), atol=1e-8)
    assert float(free.twist(free.frame(shf.unpack(jnp.asarray(uf))[2]))) == pytest.approx(phi, abs=1e-9)


def test_rotation_control_json_and_errors():
    kind = RotationControl(axis=(0.0, 0.0, 2.0), reference=(0.0, 1.0, 0.0, 0.0), angle={"coef": 2.0, "param": "phi"})
    assert kind.axis == (0.0, 0.0, 1.0) and kind.unknown_names == ("psi", "theta", "phi", "torque")
    net = Network((Node("A", Clamped(), (Attach("s", 0),)), Node("B", kind, (Attach("s", 1),))),
                  (Strip("s", AspectRatio(2.0)),))
    again = Network.from_json(net.to_json())
    assert again.nodes[1].kind == kind
    with pytest.raises(NetworkError, match="exactly one of angle"):
        RotationControl(axis=(1.0, 0.0, 0.0))
    with pytest.raises(NetworkError, match="exactly one of angle"):
        RotationControl(axis=(1.0, 0.0, 0.0), angle="phi", torque="T")
    with pytest.raises(NetworkError, match="axis"):
        RotationControl(axis=(0.0, 0.0, 0.0), angle="phi")


def _pure_twist_start(sh, own):
    return _straight(sh, jnp.asarray(own, dtype=jnp.float64))


@pytest.mark.slow
def test_prescribed_frame_holding_moment_is_the_torsional_moment():
    """A strip whose tip frame is turned by ``phi`` about its axis (position free): the
    holding moment (the node's unknowns) is ``(phi, 0, 0)`` exactly (``GJ = 1``, ``L = 1``)."""
    sh, prob = _strip(PrescribedFrame(axis=(1.0, 0.0, 0.0), angle="phi"))
    u = _pure_twist_start(sh, np.zeros(3))
    phi = 2.5
    for step in np.linspace(0.0, phi, 4):
        u = _solve(prob, u, {"phi": step})
    Y, _, own = sh.unpack(jnp.asarray(u))
    np.testing.assert_allclose(np.asarray(own), [phi, 0.0, 0.0], atol=1e-10)
    np.testing.assert_allclose(np.asarray(Y[0, :, 5]), phi, atol=1e-10)


@pytest.mark.slow
def test_frame_spring_pure_twist():
    """A strip tied at its tip by a rotational spring of stiffness ``k`` to the frame turned by
    ``phi`` about its axis: it twists by ``alpha`` with ``k sin(phi - alpha) = alpha`` (the
    spring's moment against the torsional one); bisection gives the reference."""
    phi, k = 1.5, 3.0  # alpha = 1.12 rad: clear of the Euler angles' lock at a quarter turn
    sh, prob = _strip(FrameSpring(target=tuple(float(v) for v in axis_angle(jnp.array([1.0, 0.0, 0.0]), phi)),
                                  stiffness="T"))
    u = _pure_twist_start(sh, np.zeros(3))
    for step in np.linspace(0.0, k, 4):
        u = _solve(prob, u, {"T": step})
    Y, _, own = sh.unpack(jnp.asarray(u))
    lo, hi = 0.0, phi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if k * math.sin(phi - mid) - mid > 0 else (lo, mid)
    np.testing.assert_allclose(np.asarray(Y[0, :, 5]), 0.5 * (lo + hi), atol=1e-10)
