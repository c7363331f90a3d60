"""Multiple shooting (rodnet.shooting): structured Jacobian and exact solutions of small networks."""

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from continuation.problem import as_param_dict  # noqa: E402
from rodnet.integrate import Integrator  # noqa: E402
from rodnet.material import AspectRatio, Rigidities  # noqa: E402
from rodnet.network import Attach, Clamped, FreeRigid, Network, Node, Strip  # noqa: E402
from rodnet.params import Expr  # noqa: E402
from rodnet.rotations import about_d2, euler312_to_quat  # noqa: E402
from rodnet.shooting import Shooting  # noqa: E402

# cheap-to-compile integrators: exact-solution checks (Dopri8, rolled stages) and structure
# checks (the Jacobian assembly does not depend on the integrator)
INTEG = Integrator("dopri8", 4, "rolled")
INTEG_CHEAP = Integrator("tsit5", 2, "step")


def _rich_network():
    """Three strips, A clamped, B free rigid with three ends and applied loads; gravity and
    natural curvature switched on: every optional path of the residual."""
    nodes = (
        Node("A", Clamped(), (Attach("1", 0, Expr(coef=0.5, param="gamma")), Attach("2", 0, Expr(coef=-0.5, param="gamma")), Attach("3", 1, 0.3))),
        Node("B", FreeRigid(force=(0.0, "F", 0.1), moment=(0.2, 0.0, "F")), (Attach("1", 1), Attach("2", 1, "gamma"), Attach("3", 0, -0.4))),
    )
    strips = (
        Strip("1", AspectRatio("w_over_t")),
        Strip("2", Rigidities(1.1, "b2"), length=1.3),
        Strip("3", AspectRatio(1.5), length=0.8, natural=(0.2, "k2n", 0.1)),
    )
    return Network(nodes, strips, gravity="g")


def test_structured_jacobian_equals_jacfwd():
    sh = Shooting(_rich_network(), 3, INTEG_CHEAP)
    assert sh.n_unknowns == 3 * (13 * 3 + 1) + 3
    p = as_param_dict({"gamma": 0.7, "w_over_t": 2.0, "b2": 3.0, "k2n": -0.5, "F": 0.3, "g": 0.4})
    rng = np.random.default_rng(1)
    u = jnp.asarray(rng.normal(size=sh.n_unknowns) * 0.5)
    F, J = jax.jit(sh.residual_and_jacobian)(u, p)
    Jref, Fref = jax.jit(jax.jacfwd(lambda v: (sh.residual(v, p),) * 2, has_aux=True))(u)
    np.testing.assert_allclose(F, Fref, atol=1e-14)
    scale = float(jnp.max(jnp.abs(Jref)))
    assert float(jnp.max(jnp.abs(J - Jref))) / scale < 1e-10
    # M = 1 (no continuity rows) as well
    sh1 = Shooting(_rich_network(), 1, INTEG_CHEAP)
    u1 = jnp.asarray(rng.normal(size=sh1.n_unknowns) * 0.5)
    J1 = jax.jit(sh1.jacobian)(u1, p)
    J1ref = jax.jit(jax.jacfwd(sh1.residual))(u1, p)
    assert float(jnp.max(jnp.abs(J1 - J1ref))) / float(jnp.max(jnp.abs(J1ref))) < 1e-10


def _cantilever(kind_b, frame=(1.0, 0.0, 0.0, 0.0), gravity=None):
    nodes = (Node("A", Clamped(frame=frame), (Attach("1", 0),)), Node("B", kind_b, (Attach("1", 1),)))
    return Network(nodes, (Strip("1", Rigidities(0.9, 2.5)),), gravity=gravity)


def test_end_moment_gives_exact_arc():
    """Clamped at A (identity frame), applied moment M = b c d2 = (0, -b c, 0) at the free end B:
    the '1' end balance -M(1) + M_applied = 0 makes k2 = c, a circular arc in the x-z plane."""
    b, c = 2.5, 1.2
    net = _cantilever(FreeRigid(moment=(0.0, -b * c, 0.0)))
    sh = Shooting(net, 4, INTEG)
    s = jnp.arange(4) / 4
    beta = c * s
    q = about_d2(beta)
    X = jnp.stack([jnp.sin(beta) / c, 0 * s, (1 - jnp.cos(beta)) / c], axis=1)
    Y = jnp.concatenate([jnp.zeros((4, 3)), jnp.tile(jnp.array([0.0, c, 0.0]), (4, 1)), q, X], axis=1)
    # Euler angles of the end frame about_d2(c): about -d2 by -c  -> phi = -c
    u = sh.pack(Y[None], jnp.zeros(1), jnp.array([0.0, 0.0, -c]))
    np.testing.assert_allclose(euler312_to_quat(0.0, 0.0, -c), about_d2(c), atol=1e-15)
    r = jax.jit(sh.residual)(u, {})
    assert float(jnp.max(jnp.abs(r))) < 1e-12


def test_hanging_strip_under_gravity():
    """A strip clamped at A pointing down (d3 = -z), free end B, gravity -g z per length: straight,
    with tension N3(s) = g l (1 - s) (the part below pulls the part above down)."""
    g = 0.7
    frame = (np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0)  # rotation about y by 90 deg: x -> -z
    net = _cantilever(FreeRigid(), frame=frame, gravity="g")
    sh = Shooting(net, 4, INTEG)
    s = jnp.arange(4) / 4
    Y = jnp.zeros((4, 13))
    Y = Y.at[:, 2].set(g * (1 - s)).at[:, 6:10].set(jnp.asarray(frame)).at[:, 12].set(-s)
    u = sh.pack(Y[None], jnp.zeros(1), jnp.array([0.0, 0.0, np.pi / 2]))
    np.testing.assert_allclose(euler312_to_quat(0.0, 0.0, np.pi / 2), frame, atol=1e-15)
    r = jax.jit(sh.residual)(u, as_param_dict({"g": g}))
    assert float(jnp.max(jnp.abs(r))) < 1e-13
    # the wrong sign of gravity is not a solution
    r_wrong = jax.jit(sh.residual)(u, as_param_dict({"g": -g}))
    assert float(jnp.max(jnp.abs(r_wrong))) > 0.1
