"""The strip ODE (rodnet.strip) and its fixed-step integration (rodnet.integrate)."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)

from rodnet import rotations as rot  # noqa: E402
from rodnet.integrate import Integrator  # noqa: E402
from rodnet.strip import StripParams, energy_density, rhs, rhs_with_energy  # noqa: E402

SP = StripParams(l=jnp.float64(1.3), a=jnp.float64(0.97), b=jnp.float64(3.88))
Q0 = rot.euler312_to_quat(0.3, 0.2, -0.4)
Y0 = jnp.concatenate([jnp.array([0.5, -0.3, 0.2, 1.0, -2.0, 0.7]), Q0, jnp.array([0.1, -0.2, 0.3])])


@jax.jit
def _flow(y0, mu, sp):
    return Integrator("dopri8", 32).path(rhs, y0, mu, 0.0, 1.0, sp)


@partial(jax.jit, static_argnums=(0, 1))
def _end(integ, vf, y0, mu, s1, sp):
    return integ.flow(vf, y0, mu, 0.0, s1, sp)


@partial(jax.jit, static_argnums=(0,))
def _end_dfx(integ, y0, mu, s1, sp):
    return integ.flow_diffeqsolve(rhs, y0, mu, 0.0, s1, sp)


@pytest.mark.parametrize("mu", [0.37, -0.8])
def test_quaternion_norm_grows_with_mu(mu):
    ys = _flow(Y0 * jnp.r_[jnp.ones(6), 1.1 * jnp.ones(4), jnp.ones(3)], jnp.float64(mu), SP)
    s = jnp.linspace(0.0, 1.0, ys.shape[0])
    n2 = jnp.sum(ys[:, 6:10] ** 2, axis=1)
    expected = n2[0] * jnp.exp(2 * mu * SP.l * s)
    np.testing.assert_allclose(n2, expected, rtol=1e-11)


def test_unit_norm_preserved_with_mu_zero():
    ys = _flow(Y0, jnp.float64(0.0), SP)
    assert float(jnp.max(jnp.abs(jnp.sum(ys[:, 6:10] ** 2, axis=1) - 1.0))) < 1e-12


def test_pure_moment_circular_arc_is_exact():
    """N = 0, k1 = tau = 0, k2 = c: a circle of curvature |c| in the plane of d3(0), d1(0),
    turning d3 towards d1 for c > 0, centre X(0) + d1(0)/c."""
    c = -2.3
    q0 = rot.euler312_to_quat(0.5, -0.3, 1.1)
    x0 = jnp.array([0.2, 0.1, -0.4])
    y0 = jnp.concatenate([jnp.zeros(3), jnp.array([0.0, c, 0.0]), q0, x0])
    ys = _flow(y0, jnp.float64(0.0), SP)
    np.testing.assert_allclose(ys[:, :6], np.broadcast_to(y0[:6], (ys.shape[0], 6)), atol=1e-15)
    D0 = rot.directors(q0)
    d1, d2, d3 = D0[:, 0], D0[:, 1], D0[:, 2]
    s = np.linspace(0.0, 1.0, ys.shape[0]) * float(SP.l)
    X = ys[:, 10:13]
    centre = x0 + d1 / c
    np.testing.assert_allclose(jnp.linalg.norm(X - centre, axis=1), 1.0 / abs(c), atol=1e-13)
    np.testing.assert_allclose((X - x0) @ d2, 0.0, atol=1e-13)  # plane normal d2
    exact = x0 + (np.sin(c * s)[:, None] * d3 + (1 - np.cos(c * s))[:, None] * d1) / c
    np.testing.assert_allclose(X, exact, atol=1e-13)
    # the frame: d2 fixed, d3 = cos(cs) d3 + sin(cs) d1 (a rotation about d2 by c s)
    np.testing.assert_allclose(
        ys[:, 6:10], rot.rotate_about_d2(jnp.broadcast_to(q0, (len(s), 4)), c * s), atol=1e-13
    )


def test_paper_equations_without_natural_curvature():
    """The general moment form reduces to the paper's a k1' = (b-1) k2 tau + N2 etc. when kn = 0."""
    kn0 = SP._replace(kn=jnp.zeros(3))
    np.testing.assert_allclose(rhs(Y0, 0.1, SP), rhs(Y0, 0.1, kn0), atol=1e-14)
    N1, N2, N3, k1, k2, tau = Y0[:6]
    a, b, l = SP.a, SP.b, SP.l
    d = rhs(Y0, 0.0, SP)
    np.testing.assert_allclose(d[3:6] / l, [((b - 1) * k2 * tau + N2) / a, ((1 - a) * k1 * tau - N1) / b, (a - b) * k1 * k2], atol=1e-14)


def test_natural_curvature_equilibrium_and_gravity_terms():
    """With k = kn the moment vanishes; a straight unloaded strip with its natural curvature
    equal to its curvature is stress free. Gravity adds g (z.d1, z.d2, z.d3) to N'."""
    kn = jnp.array([0.4, -1.2, 0.3])
    sp = SP._replace(kn=kn)
    y = jnp.concatenate([jnp.zeros(3), kn, Q0, jnp.zeros(3)])
    np.testing.assert_allclose(rhs(y, 0.0, sp)[:6], 0.0, atol=1e-15)
    np.testing.assert_allclose(energy_density(y, sp), 0.0, atol=1e-15)
    g = 0.7
    spg = SP._replace(g=jnp.float64(g))
    diff = (rhs(Y0, 0.0, spg) - rhs(Y0, 0.0, SP))[:3] / SP.l
    D = rot.directors(Y0[6:10])
    np.testing.assert_allclose(diff, g * D[2, :], atol=1e-14)  # z-components of d1, d2, d3


def test_optional_terms_are_not_compiled():
    """No gravity / natural curvature: those inputs are absent from the traced computation."""
    jaxpr = str(jax.make_jaxpr(rhs)(Y0, 0.0, SP))
    jaxpr_g = str(jax.make_jaxpr(rhs)(Y0, 0.0, SP._replace(g=jnp.float64(1.0))))
    assert jaxpr.count("\n") < jaxpr_g.count("\n")


def test_energy_quadrature_state():
    c = 1.7
    y0 = jnp.concatenate([jnp.zeros(3), jnp.array([0.0, c, 0.0]), Q0, jnp.zeros(3), jnp.zeros(1)])
    ye = _end(Integrator("dopri8", 4), rhs_with_energy, y0, 0.0, 1.0, SP)
    np.testing.assert_allclose(ye[13], 0.5 * SP.b * c**2, rtol=1e-14)


@pytest.mark.parametrize("solver, methods", [("dopri8", ("tableau", "rolled", "step")), ("tsit5", ("tableau",))])
def test_drivers_agree_with_diffeqsolve(solver, methods):
    mu = jnp.float64(0.05)
    ref = _end_dfx(Integrator(solver, 8), Y0, mu, 0.25, SP)
    for method in methods:
        y1 = _end(Integrator(solver, 8, method), rhs, Y0, mu, 0.25, SP)
        np.testing.assert_allclose(y1, ref, atol=1e-14, rtol=0)


def test_dopri8_convergence_and_flow_jacobian():
    integ = Integrator("dopri8", 8)
    ref = _end(Integrator("dopri8", 64), rhs, Y0, 0.0, 0.25, SP)
    assert jnp.max(jnp.abs(_end(integ, rhs, Y0, 0.0, 0.25, SP) - ref)) < 1e-11
    y1, J = jax.jit(lambda y, m: integ.flow_and_jacobian(rhs, y, m, 0.0, 0.25, SP))(Y0, jnp.float64(0.02))
    assert J.shape == (13, 14)
    np.testing.assert_allclose(y1, _end(integ, rhs, Y0, 0.02, 0.25, SP), atol=1e-15)
    # central finite differences of the flow map, all 14 columns at once
    z = jnp.concatenate([Y0, jnp.array([0.02])])
    E = 1e-6 * jnp.eye(14)
    f = jax.jit(jax.vmap(lambda zz: integ.flow(rhs, zz[:13], zz[13], 0.0, 0.25, SP)))
    fd = (f(z + E) - f(z - E)).T / 2e-6
    np.testing.assert_allclose(J, fd, atol=1e-7)


def test_variational_jacobian_equals_jacfwd():
    """The variational-system Jacobian is jacfwd of the discrete flow map (to rounding)."""
    integ = Integrator("tsit5", 3)
    mu = jnp.float64(0.03)
    y1, J = jax.jit(lambda y, m: integ.flow_and_jacobian(rhs, y, m, 0.0, 0.25, SP))(Y0, mu)
    y1r, Jr = jax.jit(lambda y, m: integ.flow_and_jacobian_jacfwd(rhs, y, m, 0.0, 0.25, SP))(Y0, mu)
    np.testing.assert_allclose(y1, y1r, atol=1e-15, rtol=0)
    np.testing.assert_allclose(J, Jr, atol=1e-13, rtol=0)
