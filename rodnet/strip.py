r"""The strip ODE: the paper's 13-state anisotropic Kirchhoff rod (eq. fullsetgovern).

State ``y`` (float64, shape ``(13,)``), over the normalised arc length ``s in [0, 1]``:

======  =========================================================
index   meaning
======  =========================================================
0..2    ``N1, N2, N3``: contact force in the frame ``(d1, d2, d3)``, normalised by ``GJ``
3..5    ``k1, k2, tau``: curvatures about ``d1`` (width), ``d2`` (thickness normal), twist
6..9    ``q1..q4``: orientation quaternion, ``q1`` scalar (:mod:`rodnet.rotations`)
10..12  ``x, y, z``: centerline position
======  =========================================================

Parameters per strip (:class:`StripParams`): length ``l``, rigidity ratios
``a = EI_1/GJ``, ``b = EI_2/GJ``, optional natural curvatures
``kn = (k1n, k2n, taun)`` and optional nondimensional gravity ``g`` (a load
``-g z_hat`` per unit length), plus the Healey--Mehta dummy ``mu``.

Equations (derivatives w.r.t. ``s``, ``' = d/ds``). With the moments
``M1 = a (k1 - k1n)``, ``M2 = b (k2 - k2n)``, ``M3 = tau - taun`` (constant
natural curvatures), the balances ``N' + omega x N = g (z.d_i)_i``,
``M' + omega x M + d3 x N = 0`` in frame components are

.. math::

    N_1' &= l\,(N_2\tau - N_3\kappa_2 + g\,\hat z\!\cdot\! d_1),\quad
    N_2'  = l\,(-N_1\tau + N_3\kappa_1 + g\,\hat z\!\cdot\! d_2),\quad
    N_3'  = l\,(-N_2\kappa_1 + N_1\kappa_2 + g\,\hat z\!\cdot\! d_3),\\
    a\,\kappa_1' &= l\,(\tau M_2 - \kappa_2 M_3 + N_2),\qquad
    b\,\kappa_2'  = l\,(\kappa_1 M_3 - \tau M_1 - N_1),\qquad
    \tau'         = l\,(\kappa_2 M_1 - \kappa_1 M_2),

with ``z.d1 = 2(q1^2+q4^2-1/2)``, ``z.d2 = -2(q3q4+q1q2)``,
``z.d3 = 2(q2q4-q1q3)`` (paper eq. Gravity). Without natural curvature
(``kn = 0``) these are exactly the paper's ``a k1' = l((b-1) k2 tau + N2)``,
``b k2' = l((1-a) k1 tau - N1)``, ``tau' = l (a-b) k1 k2``. The kinematics,

.. math::

    q' = l\,\big(\tfrac12\, q \otimes (0, \tau, -\kappa_2, \kappa_1) + \mu\, q\big),\qquad
    X' = l\, d_3(q) = l\,\big(2(q_1^2+q_2^2-\tfrac12),\, 2(q_2q_3+q_1q_4),\, 2(q_2q_4-q_1q_3)\big),

are unchanged by natural curvature. Since ``q . (q (x) (0, w)) = 0``,
``(|q|^2)' = 2 mu l |q|^2``: ``|q(s)|^2 = |q(0)|^2 exp(2 mu l s)``.

"Model only what a scene needs": natural curvature and gravity terms are
compiled only when ``StripParams.kn`` / ``StripParams.g`` are not ``None``
(a static property of the PyTree structure, not a multiplication by zero).

Exact solution used in tests (pure moment, no gravity): ``N = 0``,
``k1 = tau = 0``, ``k2 = c`` constant (with ``kn = 0``). The frame turns about
the fixed ``d2`` at rate ``c l``: ``d3' = c l d1``, ``d1' = -c l d3``, so the
centerline is a circle of radius ``1/|c|`` (curvature ``|c|``) in the plane
through ``X(0)`` spanned by ``d3(0)`` and ``d1(0)`` (normal ``d2``), curving
towards ``d1`` when ``c > 0``, centre ``X(0) + d1(0)/c``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from rodnet.rotations import directors

__all__ = [
    "N_STATES",
    "StripParams",
    "rhs",
    "rhs_with_energy",
    "energy_density",
    "moments",
    "force_cartesian",
    "moment_cartesian",
    "SLICE_N",
    "SLICE_K",
    "SLICE_Q",
    "SLICE_X",
    "STATE_NAMES",
]

N_STATES = 13
SLICE_N = slice(0, 3)
SLICE_K = slice(3, 6)
SLICE_Q = slice(6, 10)
SLICE_X = slice(10, 13)
STATE_NAMES = ("N1", "N2", "N3", "k1", "k2", "tau", "q1", "q2", "q3", "q4", "x", "y", "z")


class StripParams(NamedTuple):
    """Per-strip constants of the ODE (a PyTree; every leaf a float64 scalar, or a
    stack of them with a leading batch axis under ``vmap``).

    Attributes:
        l: strip length.
        a: ``EI_1/GJ`` (bending about ``d1``).
        b: ``EI_2/GJ`` (bending about ``d2``).
        kn: ``(k1n, k2n, taun)`` natural curvatures, shape ``(3,)``, or ``None`` (none).
        g: nondimensional gravity (load ``-g z_hat`` per length), or ``None`` (none).
    """

    l: jax.Array
    a: jax.Array
    b: jax.Array
    kn: jax.Array | None = None
    g: jax.Array | None = None


def moments(y, sp: StripParams):
    """Frame components ``(M1, M2, M3) = (a (k1-k1n), b (k2-k2n), tau-taun)`` of the
    moment normalised by ``GJ``; shape ``(..., 3)``."""
    k = y[..., SLICE_K]
    if sp.kn is not None:
        k = k - sp.kn
    scale = jnp.stack(jnp.broadcast_arrays(sp.a, sp.b, jnp.ones_like(sp.a)), axis=-1)
    return scale * k


def force_cartesian(y):
    """The contact force ``N = N1 d1 + N2 d2 + N3 d3`` in Cartesian components, shape ``(..., 3)``."""
    D = directors(y[..., SLICE_Q])
    return jnp.einsum("...ij,...j->...i", D, y[..., SLICE_N])


def moment_cartesian(y, sp: StripParams):
    """The moment ``M = M1 d1 + M2 d2 + M3 d3`` in Cartesian components, shape ``(..., 3)``."""
    D = directors(y[..., SLICE_Q])
    return jnp.einsum("...ij,...j->...i", D, moments(y, sp))


def rhs(y, mu, sp: StripParams):
    """``dy/ds`` of eq. fullsetgovern (with the optional terms), shape ``(13,)``.

    Args:
        y: state, float64 ``(13,)``.
        mu: the strip's dummy parameter, float64 scalar.
        sp: :class:`StripParams` of the strip (scalars).
    """
    N1, N2, N3, k1, k2, tau, q1, q2, q3, q4 = (y[i] for i in range(10))
    l, a, b = sp.l, sp.a, sp.b

    dN1 = N2 * tau - N3 * k2
    dN2 = -N1 * tau + N3 * k1
    dN3 = -N2 * k1 + N1 * k2
    if sp.g is not None:
        g = sp.g
        dN1 = dN1 + 2.0 * g * (q1 * q1 + q4 * q4 - 0.5)
        dN2 = dN2 - 2.0 * g * (q3 * q4 + q1 * q2)
        dN3 = dN3 + 2.0 * g * (q2 * q4 - q1 * q3)

    if sp.kn is None:
        dk1 = ((b - 1.0) * k2 * tau + N2) / a
        dk2 = ((1.0 - a) * k1 * tau - N1) / b
        dtau = (a - b) * k1 * k2
    else:
        M1 = a * (k1 - sp.kn[0])
        M2 = b * (k2 - sp.kn[1])
        M3 = tau - sp.kn[2]
        dk1 = (tau * M2 - k2 * M3 + N2) / a
        dk2 = (k1 * M3 - tau * M1 - N1) / b
        dtau = k2 * M1 - k1 * M2

    dq1 = 0.5 * (-q2 * tau + q3 * k2 - q4 * k1) + mu * q1
    dq2 = 0.5 * (q1 * tau + q4 * k2 + q3 * k1) + mu * q2
    dq3 = 0.5 * (q4 * tau - q1 * k2 - q2 * k1) + mu * q3
    dq4 = 0.5 * (-q3 * tau - q2 * k2 + q1 * k1) + mu * q4

    dx = 2.0 * (q1 * q1 + q2 * q2 - 0.5)
    dy = 2.0 * (q2 * q3 + q1 * q4)
    dz = 2.0 * (q2 * q4 - q1 * q3)

    return l * jnp.stack([dN1, dN2, dN3, dk1, dk2, dtau, dq1, dq2, dq3, dq4, dx, dy, dz])


def energy_density(y, sp: StripParams):
    """``0.5 (a (k1-k1n)^2 + b (k2-k2n)^2 + (tau-taun)^2)`` (elastic energy per length over ``GJ``)."""
    k = y[..., SLICE_K]
    if sp.kn is not None:
        k = k - sp.kn
    return 0.5 * (sp.a * k[..., 0] ** 2 + sp.b * k[..., 1] ** 2 + k[..., 2] ** 2)


def rhs_with_energy(ye, mu, sp: StripParams):
    """The 14-state system ``(y, e)`` with ``e' = energy_density(y)``: integrating it over
    ``[0, 1]`` from ``e = 0`` gives the paper's ``0.5 int_0^1 (a k1^2 + b k2^2 + tau^2) ds``.
    Used by measures only; the residual never carries ``e``."""
    y = ye[:N_STATES]
    return jnp.concatenate([rhs(y, mu, sp), energy_density(y, sp)[None]])
