r"""Quaternion conventions of the paper.

A quaternion is a float64 array ``q = (q1, q2, q3, q4)`` of shape ``(4,)`` (or
``(..., 4)``) with ``q1`` the scalar part. It acts as the *active* rotation

.. math::

    R(q) = \begin{pmatrix}
      2(q_1^2+q_2^2)-1 & 2(q_2q_3-q_1q_4) & 2(q_2q_4+q_1q_3)\\
      2(q_2q_3+q_1q_4) & 2(q_1^2+q_3^2)-1 & 2(q_3q_4-q_1q_2)\\
      2(q_2q_4-q_1q_3) & 2(q_3q_4+q_1q_2) & 2(q_1^2+q_4^2)-1
    \end{pmatrix},

the usual unit-quaternion rotation matrix written with the diagonal in the
form the paper uses (``x' = 2(q_1^2+q_2^2-1/2)`` in eq. fullsetgovern and
``2(q_1^2+q_4^2-1/2)`` in eq. Gravity); for ``|q| = 1`` it is the exact
rotation, off the unit sphere it is exactly what the paper's ODE integrates.

Directors (material frame) of a cross section with orientation ``q``:

.. math::  d_3 = R e_1 \;(\text{tangent}),\quad d_1 = R e_3 \;(\text{width}),\quad
           d_2 = -R e_2 \;(\text{thickness normal}),

so at ``q = (1,0,0,0)``: ``d1 = z``, ``d2 = -y``, ``d3 = x``, and
``d1 x d2 = d3`` (right-handed). A Darboux vector
``omega = k1 d1 + k2 d2 + tau d3`` has reference-basis components
``R^T omega = (tau, -k2, k1)``, and ``q' = q (x) (0, tau, -k2, k1) / 2`` is the
quaternion part of eq. fullsetgovern.

Euler angles (paper eq. eulerparameter, a 3-1-2 sequence): starting from
``d1, d2, d3 = z, -y, x``, rotate about ``d1`` by ``psi``, then about the new
``d3`` by ``theta``, then about the new ``-d2`` by ``phi``. Rotations about the
moving (body) axes compose by right multiplication:

.. math::  q = q_{e_3}(\psi) \otimes q_{e_1}(\theta) \otimes q_{e_2}(\phi),

because ``d1 = R e3``, ``d3 = R e1`` and ``-d2 = R e2``.

"Rotation of a frame about its own ``d2`` by ``beta``" (right-handed about
``d2``, turning ``d3`` towards ``d1``: ``d3 -> cos(beta) d3 + sin(beta) d1``) is
``q (x) (cos(beta/2), 0, -sin(beta/2), 0)``.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

__all__ = [
    "IDENTITY",
    "quat_mul",
    "quat_conj",
    "axis_angle",
    "rotation_matrix",
    "directors",
    "tangent",
    "euler312_to_quat",
    "quat_to_euler312",
    "quat_to_euler312_same_sign",
    "euler312_elementary",
    "rotate_about_d2",
    "about_d2",
    "twist_about",
    "twist_gradient",
    "roll_about",
    "roll_gradient",
    "frame_with_d1",
    "charted_frame",
    "chart_angles",
]

IDENTITY = (1.0, 0.0, 0.0, 0.0)


def quat_mul(p, q):
    """Hamilton product ``p (x) q`` of arrays of shape ``(..., 4)`` (scalar first)."""
    p1, p2, p3, p4 = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    q1, q2, q3, q4 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            p1 * q1 - p2 * q2 - p3 * q3 - p4 * q4,
            p1 * q2 + p2 * q1 + p3 * q4 - p4 * q3,
            p1 * q3 - p2 * q4 + p3 * q1 + p4 * q2,
            p1 * q4 + p2 * q3 - p3 * q2 + p4 * q1,
        ],
        axis=-1,
    )


def quat_conj(q):
    """Conjugate ``(q1, -q2, -q3, -q4)``; the inverse rotation for unit ``q``."""
    return q * jnp.asarray([1.0, -1.0, -1.0, -1.0])


def axis_angle(axis, angle):
    """Unit quaternion of a right-handed rotation by ``angle`` (rad) about the unit vector ``axis`` (3,)."""
    axis = jnp.asarray(axis, dtype=jnp.float64)
    half = 0.5 * jnp.asarray(angle, dtype=jnp.float64)
    return jnp.concatenate([jnp.cos(half)[..., None], jnp.sin(half)[..., None] * axis], axis=-1)


def rotation_matrix(q):
    """``R(q)`` of shape ``(..., 3, 3)`` in the paper's form (see module docstring)."""
    q1, q2, q3, q4 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [2 * (q1 * q1 + q2 * q2) - 1, 2 * (q2 * q3 - q1 * q4), 2 * (q2 * q4 + q1 * q3)],
        [2 * (q2 * q3 + q1 * q4), 2 * (q1 * q1 + q3 * q3) - 1, 2 * (q3 * q4 - q1 * q2)],
        [2 * (q2 * q4 - q1 * q3), 2 * (q3 * q4 + q1 * q2), 2 * (q1 * q1 + q4 * q4) - 1],
    ]
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def directors(q):
    """The material frame as a matrix ``D = [d1 | d2 | d3]`` of shape ``(..., 3, 3)`` (columns).

    ``D = R(q) @ [[0,0,1],[0,-1,0],[1,0,0]]``: ``d1 = R e3``, ``d2 = -R e2``,
    ``d3 = R e1``. A vector with frame components ``(v1, v2, v3)`` has
    Cartesian components ``D @ (v1, v2, v3)``.
    """
    R = rotation_matrix(q)
    return jnp.stack([R[..., :, 2], -R[..., :, 1], R[..., :, 0]], axis=-1)


def tangent(q):
    """``d3 = R e1 = (2(q1^2+q2^2)-1, 2(q2q3+q1q4), 2(q2q4-q1q3))``, shape ``(..., 3)``: the
    right-hand side of the position equations of eq. fullsetgovern (without the length)."""
    q1, q2, q3, q4 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [2 * (q1 * q1 + q2 * q2) - 1, 2 * (q2 * q3 + q1 * q4), 2 * (q2 * q4 - q1 * q3)], axis=-1
    )


def euler312_to_quat(psi, theta, phi):
    """Unit quaternion of the 3-1-2 Euler angles, exactly paper eq. eulerparameter.

    Args: ``psi`` (about ``d1``), ``theta`` (about the new ``d3``), ``phi``
    (about the new ``-d2``), radians, scalars or broadcastable arrays.
    Returns: float64 array of shape ``(..., 4)``.
    """
    cps, sps = jnp.cos(0.5 * psi), jnp.sin(0.5 * psi)
    cth, sth = jnp.cos(0.5 * theta), jnp.sin(0.5 * theta)
    cph, sph = jnp.cos(0.5 * phi), jnp.sin(0.5 * phi)
    q1 = -sps * sth * sph + cps * cth * cph
    q2 = -sps * sph * cth + sth * cps * cph
    q3 = sps * sth * cph + sph * cps * cth
    q4 = sps * cth * cph + sth * sph * cps
    return jnp.stack(jnp.broadcast_arrays(q1, q2, q3, q4), axis=-1).astype(jnp.float64)


def euler312_elementary(psi, theta, phi):
    """The same rotation built as the product of the three elementary body rotations,
    ``q_e3(psi) (x) q_e1(theta) (x) q_e2(phi)`` (a cross-check of eq. eulerparameter)."""
    e1, e2, e3 = jnp.eye(3)
    return quat_mul(quat_mul(axis_angle(e3, psi), axis_angle(e1, theta)), axis_angle(e2, phi))


def quat_to_euler312(q):
    """Inverse of :func:`euler312_to_quat` for a unit quaternion (either sign).

    Returns ``(psi, theta, phi)`` with ``theta in [-pi/2, pi/2]`` and
    ``psi, phi in (-pi, pi]``. From ``R = R_z(psi) R_x(theta) R_y(phi)``:
    ``R32 = sin(theta)``, ``R12 = -sin(psi) cos(theta)``, ``R22 = cos(psi) cos(theta)``,
    ``R31 = -cos(theta) sin(phi)``, ``R33 = cos(theta) cos(phi)``.
    Singular (gimbal lock) at ``theta = +-pi/2``.
    """
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    R = rotation_matrix(q)
    theta = jnp.arcsin(jnp.clip(R[..., 2, 1], -1.0, 1.0))
    psi = jnp.arctan2(-R[..., 0, 1], R[..., 1, 1])
    phi = jnp.arctan2(-R[..., 2, 0], R[..., 2, 2])
    return psi, theta, phi


def quat_to_euler312_same_sign(q):
    """Euler angles ``(psi, theta, phi)`` of :func:`quat_to_euler312` whose quaternion is ``+q``.

    :func:`euler312_to_quat` of the angles of :func:`quat_to_euler312` is ``+q`` or
    ``-q``; node conditions compare quaternions, not rotations, so where it is ``-q``
    ``psi`` is moved by ``2 pi`` (``q_e3(psi + 2 pi) = -q_e3(psi)``). ``q`` of shape ``(4,)``.
    """
    q = jnp.asarray(q, dtype=jnp.float64)
    psi, theta, phi = quat_to_euler312(q)
    flip = jnp.dot(euler312_to_quat(psi, theta, phi), q) < 0.0
    return jnp.where(flip, psi + 2.0 * jnp.pi, psi), theta, phi


def about_d2(beta):
    """The body-frame quaternion ``(cos(beta/2), 0, -sin(beta/2), 0)``: a right-handed
    rotation by ``beta`` about ``d2 = -R e2``."""
    half = 0.5 * jnp.asarray(beta, dtype=jnp.float64)
    z = jnp.zeros_like(half)
    return jnp.stack([jnp.cos(half), z, -jnp.sin(half), z], axis=-1)


def rotate_about_d2(q, beta):
    """The frame ``q`` turned about its own ``d2`` by ``beta`` (rad): ``q (x) about_d2(beta)``.

    ``d2`` is unchanged, ``d3 -> cos(beta) d3 + sin(beta) d1``,
    ``d1 -> cos(beta) d1 - sin(beta) d3``. This is how a strip's frame at a
    node follows from the node frame and the strip's angle about the shared normal.
    """
    return quat_mul(q, about_d2(beta))


def frame_with_d1(axis: np.ndarray) -> tuple[float, float, float, float]:
    """A unit quaternion whose frame has ``d1 = R e3 = axis``: the shortest rotation from ``e3``."""
    e3 = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(e3, axis))
    if c < -1.0 + 1e-12:  # axis = -e3: half a turn about e1
        return (0.0, 1.0, 0.0, 0.0)
    # q = (1 + c, e3 x axis) normalised: the rotation by acos(c) about e3 x axis
    q = np.concatenate([[1.0 + c], np.cross(e3, axis)])
    return tuple(float(v) for v in q / np.linalg.norm(q))


def twist_about(r, axis):
    r"""The twist ``t`` of the rotation ``r`` (unit quaternion) about the unit vector ``axis``.

    Swing--twist split ``r = s (x) q_axis(t)`` with ``s`` a rotation about an axis
    orthogonal to ``axis``: ``t = 2 atan2(a . v, w)`` for ``r = (w, v)``
    (``t in (-2 pi, 2 pi]``; ``-r`` gives ``t -+ 2 pi``, the same rotation).
    Twists add under rotations about the same axis: ``twist(q_axis(c) (x) r) = c + twist(r)``.
    """
    a = jnp.asarray(axis, dtype=jnp.float64)
    return 2.0 * jnp.arctan2(jnp.dot(a, r[1:]), r[0])


def twist_gradient(r, axis):
    r"""The gradient of :func:`twist_about` with respect to a spatial rotation increment.

    With ``r -> (1, delta/2) (x) r`` (the rotation ``delta`` applied in space after
    ``r``), ``delta t = g . delta`` with

    .. math::  g = \frac{w\,(w\,a + v \times a) + (a\cdot v)\,v}{w^2 + (a\cdot v)^2},

    ``r = (w, v)``; ``g = a`` when ``r`` is a pure twist about ``a``. A moment ``T g``
    on a body does the virtual work ``T delta t``: ``T`` is the moment work-conjugate
    to the twist.
    """
    a = jnp.asarray(axis, dtype=jnp.float64)
    w, v = r[0], r[1:]
    s = jnp.dot(a, v)
    return (w * (w * a + jnp.cross(v, a)) + s * v) / (w * w + s * s)


def roll_about(q, direction):
    r"""The roll of the frame ``q`` about its own ``d3`` relative to the spatial unit vector ``direction``.

    With ``b = R(q)^T e`` (``e = direction`` in body components; ``d1 = R e3``,
    ``d2 = -R e2``) the roll is ``atan2(b_2, b_3) = atan2(-d2 . e, d1 . e)``: the angle
    by which ``d1`` has turned about ``d3`` away from ``e``. It is unchanged by turns
    about ``e`` and singular only where ``d3`` is parallel to ``e``.
    """
    b = rotation_matrix(q).T @ jnp.asarray(direction, dtype=jnp.float64)
    return jnp.arctan2(b[1], b[2])


def roll_gradient(q, direction):
    r"""The gradient of :func:`roll_about` with respect to a spatial rotation increment ``delta``:
    ``delta roll = g . delta`` with ``g = (R c) x e``, ``c = (0, b_3, -b_2) / (b_2^2 + b_3^2)``,
    ``b = R^T e`` (from ``delta b = R^T (e x delta)``)."""
    e = jnp.asarray(direction, dtype=jnp.float64)
    R = rotation_matrix(q)
    b = R.T @ e
    c = jnp.stack([jnp.zeros(()), b[2], -b[1]]) / (b[1] * b[1] + b[2] * b[2])
    return jnp.cross(R @ c, e)


def charted_frame(chart, angles):
    """``chart (x) q_312(angles[0], angles[1], angles[2])``: a frame from 3-1-2 Euler angles
    taken relative to the fixed unit quaternion ``chart`` (a tuple of 4 floats)."""
    q = euler312_to_quat(angles[0], angles[1], angles[2])
    if tuple(chart) == (1.0, 0.0, 0.0, 0.0):
        return q
    return quat_mul(jnp.asarray(chart, dtype=jnp.float64), q)


def chart_angles(chart, q):
    """The Euler angles ``(psi, theta, phi)`` (float64 NumPy ``(3,)``) with
    ``chart (x) q_312(psi, theta, phi) = +q``, the sign of ``q`` included."""
    rel = quat_mul(quat_conj(jnp.asarray(chart, dtype=jnp.float64)), jnp.asarray(q, dtype=jnp.float64))
    return np.asarray([float(v) for v in quat_to_euler312_same_sign(rel)], dtype=np.float64)
