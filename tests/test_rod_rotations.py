"""Quaternion conventions, directors and 3-1-2 Euler angles (rodnet.rotations)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)

from rodnet import rotations as rot  # noqa: E402

RNG = np.random.default_rng(7)


def random_unit_quats(n):
    q = RNG.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_directors_at_identity():
    D = np.asarray(rot.directors(jnp.asarray(rot.IDENTITY)))
    np.testing.assert_array_equal(D[:, 0], [0, 0, 1])  # d1 = z
    np.testing.assert_array_equal(D[:, 1], [0, -1, 0])  # d2 = -y
    np.testing.assert_array_equal(D[:, 2], [1, 0, 0])  # d3 = x


def test_directors_orthonormal_right_handed():
    q = jnp.asarray(random_unit_quats(20))
    D = rot.directors(q)
    DtD = jnp.einsum("nij,nik->njk", D, D)
    np.testing.assert_allclose(DtD, np.broadcast_to(np.eye(3), DtD.shape), atol=1e-14)
    np.testing.assert_allclose(jnp.cross(D[:, :, 0], D[:, :, 1]), D[:, :, 2], atol=1e-14)


def test_tangent_is_R_e1_and_matches_rotation_of_vectors():
    q = jnp.asarray(random_unit_quats(20))
    R = rot.rotation_matrix(q)
    np.testing.assert_allclose(rot.tangent(q), R[:, :, 0], atol=1e-15)
    # R(q) v equals the quaternion sandwich q (0,v) q*
    v = jnp.asarray(RNG.normal(size=(20, 3)))
    vq = jnp.concatenate([jnp.zeros((20, 1)), v], axis=1)
    sandwich = rot.quat_mul(rot.quat_mul(q, vq), rot.quat_conj(q))[:, 1:]
    np.testing.assert_allclose(jnp.einsum("nij,nj->ni", R, v), sandwich, atol=1e-14)
    # the paper's x' = 2(q1^2+q2^2-1/2), y' = 2(q2q3+q1q4), z' = 2(q2q4-q1q3)
    q1, q2, q3, q4 = q.T
    paper = jnp.stack([2 * (q1**2 + q2**2 - 0.5), 2 * (q2 * q3 + q1 * q4), 2 * (q2 * q4 - q1 * q3)], axis=1)
    np.testing.assert_allclose(rot.tangent(q), paper, atol=1e-15)


def test_quaternion_ode_is_darboux_rotation():
    """q' = q (x) (0, tau, -k2, k1)/2 gives d_i' = omega x d_i with omega = k1 d1 + k2 d2 + tau d3."""
    q = jnp.asarray(random_unit_quats(1)[0])
    k1, k2, tau = 0.3, -1.1, 0.7
    dq = 0.5 * rot.quat_mul(q, jnp.asarray([0.0, tau, -k2, k1]))
    D, dD = jax.jvp(rot.directors, (q,), (dq,))
    omega = D @ jnp.asarray([k1, k2, tau])
    for i in range(3):
        np.testing.assert_allclose(dD[:, i], jnp.cross(omega, D[:, i]), atol=1e-14)


@pytest.mark.parametrize("angles", [(0.3, -0.7, 1.2), (2.5, 0.4, -2.9), (-1.0, 1.4, 0.05), (0.0, 0.0, 0.9)])
def test_euler312_formula_equals_elementary_composition(angles):
    q = rot.euler312_to_quat(*angles)
    np.testing.assert_allclose(q, rot.euler312_elementary(*angles), atol=1e-15)
    np.testing.assert_allclose(jnp.linalg.norm(q), 1.0, atol=1e-15)


def test_euler312_sequence_about_moving_directors():
    """psi about d1, then theta about the new d3, then phi about the new -d2."""
    psi, theta, phi = 0.8, -0.5, 1.3
    D0 = rot.directors(jnp.asarray(rot.IDENTITY))
    q = jnp.asarray(rot.IDENTITY)
    q = rot.quat_mul(rot.axis_angle(D0[:, 0], psi), q)  # spatial axis d1
    D1 = rot.directors(q)
    q = rot.quat_mul(rot.axis_angle(D1[:, 2], theta), q)  # new d3
    D2 = rot.directors(q)
    q = rot.quat_mul(rot.axis_angle(-D2[:, 1], phi), q)  # new -d2
    np.testing.assert_allclose(q, rot.euler312_to_quat(psi, theta, phi), atol=1e-15)


def test_euler312_round_trip():
    angles = np.stack(
        [RNG.uniform(-3, 3, 50), RNG.uniform(-1.5, 1.5, 50), RNG.uniform(-3, 3, 50)], axis=1
    )
    q = rot.euler312_to_quat(angles[:, 0], angles[:, 1], angles[:, 2])
    back = np.stack(rot.quat_to_euler312(q), axis=1)
    np.testing.assert_allclose(back, angles, atol=1e-12)
    # either sign of the quaternion gives the same angles
    back_neg = np.stack(rot.quat_to_euler312(-q), axis=1)
    np.testing.assert_allclose(back_neg, angles, atol=1e-12)


def test_rotate_about_d2():
    q = jnp.asarray(random_unit_quats(1)[0])
    beta = 0.6
    D = rot.directors(q)
    Db = rot.directors(rot.rotate_about_d2(q, beta))
    np.testing.assert_allclose(Db[:, 1], D[:, 1], atol=1e-15)
    np.testing.assert_allclose(Db[:, 2], np.cos(beta) * D[:, 2] + np.sin(beta) * D[:, 0], atol=1e-15)
    np.testing.assert_allclose(Db[:, 0], np.cos(beta) * D[:, 0] - np.sin(beta) * D[:, 2], atol=1e-15)
    # composition and inverse
    np.testing.assert_allclose(
        rot.rotate_about_d2(rot.rotate_about_d2(q, 0.2), 0.4), rot.rotate_about_d2(q, 0.6), atol=1e-15
    )
    np.testing.assert_allclose(rot.rotate_about_d2(rot.rotate_about_d2(q, beta), -beta), q, atol=1e-15)
    # about -d2 by phi (the Euler "2" rotation) is about d2 by -phi
    np.testing.assert_allclose(rot.euler312_to_quat(0.0, 0.0, 0.7), rot.rotate_about_d2(jnp.asarray(rot.IDENTITY), -0.7), atol=1e-15)
