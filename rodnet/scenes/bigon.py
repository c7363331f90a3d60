r"""The single bigon (paper section 5): two strips joined at both ends at the angle ``gamma``.

Geometry (paper Fig. bigonKinematics, our choices stated where the figure is not
available as text):

* Node ``"A"``: clamped at the origin with the identity frame, so its shared
  normal is ``d2 = -y``, its ``d1 = z`` and the bisector ``d3 = x``.
* Node ``"B"``: free rigid; its unknowns ``B.psi, B.theta, B.phi`` are the
  3-1-2 Euler angles (eq. eulerparameter) of **strip 1's frame** at ``B``
  (strip 1 is attached there at angle 0).
* Strip ``"1"`` (index 0): ``0`` end at ``A`` at angle ``+gamma/2`` about ``d2``
  (its tangent ``cos(gamma/2) x + sin(gamma/2) z`` points up, the arc has
  ``z >= 0``), ``1`` end at ``B`` at angle 0.
* Strip ``"2"`` (index 1): ``0`` end at ``A`` at angle ``-gamma/2``, ``1`` end at
  ``B`` at angle ``+gamma`` (relative to strip 1's frame there).

Both tangents leave ``A`` and enter ``B`` (paper: "a strip with its tangent going
out of the node has a 0 end"). Forces and moments at ``B``: both are ``1`` ends, so
the balance is ``-(N_1(1) + N_2(1)) = 0``, ``-(M_1(1) + M_2(1)) = 0``.

Planar start (exact): both strips are circular arcs in the ``x-z`` plane with
``N = 0``, ``k1 = tau = 0``, ``k2 = -gamma/l`` (strip 1) and ``+gamma/l`` (strip 2),
``mu = 0``; the frame of strip ``i`` at ``s`` is the identity turned about ``d2``
by ``beta_i(s) = beta_i(0) + k2_i l s``; ``B = (2 l sin(gamma/2)/gamma, 0, 0)``;
Euler angles at ``B``: ``(0, 0, gamma/2)``.

Conditioning on the planar family: at ``gamma = 0`` (two coincident straight
strips) ``F_u`` is exactly singular -- a self-stress mode, axial tension in one
strip and compression in the other (``N3 = +-c``), deforms nothing; its singular
value grows like ``gamma^2`` (~2e-8 at 0.5 deg, ~8e-5 at 30 deg, M = 4). Start
continuation at ``gamma`` of a degree or more. Along the planar family the
bordered determinant changes sign at B1 = 45.49 deg and B2 = 91.11 deg for
``w/t = 2`` and at B1 = 3.30 deg for ``w/t = 8`` (paper: 45.5, 91.1, 3.3).

Measures:

* ``alpha`` (rad): the angle from the bisector ``x`` at ``A`` to the chord ``A -> B``,
  measured about ``+z`` (= ``d1`` at ``A``, the width direction), counter-clockwise
  seen from ``+z``: ``alpha = atan2(y_B, x_B)``. The chord turns in the ``x-y``
  plane (the plane of the bisector and the normal, the mirror plane ``z -> -z``
  that swaps the two strips); a chain of ``N_b`` bigons turns its bisector by
  ``2 alpha`` per cell, so ``N_b alpha / 180 deg`` is its number of loops. 0 on
  the planar branch.
* ``epsilon``: ``0.5 sum_i int_0^1 (a k1^2 + b k2^2 + tau^2) ds`` (quadrature state,
  measure-only integration). Planar: ``b gamma^2`` for ``l = 1``.
* ``psi, theta, phi`` (rad): Euler angles of strip 1's frame at ``B``.
* ``mu_max``: ``max_i |mu_i|``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from rodnet.errors import SceneError
from rodnet.material import scene_material
from rodnet.modes import planar_mode_class
from rodnet.network import Attach, Clamped, FreeRigid, Network, Node, Strip
from rodnet.params import Expr
from rodnet.rotations import about_d2
from rodnet.scenes.scene import Scene, takes_shooting_options
from rodnet.shooting import ShootingOptions

__all__ = ["bigon", "bigon_network", "planar_bigon_states"]


def bigon_network(material, length: float = 1.0) -> Network:
    """The bigon's :class:`Network` (nodes ``A`` clamped, ``B`` free rigid; strips ``1``, ``2``)."""
    strips = (Strip("1", material, length), Strip("2", material, length))
    half = Expr(coef=0.5, param="gamma")
    nodes = (
        Node("A", Clamped(), (Attach("1", 0, half), Attach("2", 0, Expr(coef=-0.5, param="gamma")))),
        Node("B", FreeRigid(), (Attach("1", 1, 0.0), Attach("2", 1, "gamma"))),
    )
    return Network(nodes, strips)


def planar_bigon_states(gamma, s, length: float = 1.0):
    """States of the planar two-arc bigon at arc lengths ``s`` (``(n_s,)``): ``(2, n_s, 13)``.

    Exact (smooth in ``gamma``, including ``gamma = 0`` via ``sin(h)/h``).
    """
    gamma = jnp.asarray(gamma, dtype=jnp.float64)
    s = jnp.asarray(s, dtype=jnp.float64)
    out = []
    for sign in (1.0, -1.0):  # strip 1: beta0 = +gamma/2, k2 = -gamma/l; strip 2 mirrored
        beta0 = sign * 0.5 * gamma
        turn = -sign * gamma * s  # k2 l s
        beta = beta0 + turn
        h = 0.5 * turn
        sinc = jnp.sinc(h / jnp.pi)  # sin(h)/h
        x = length * s * jnp.cos(beta0 + h) * sinc
        z = length * s * jnp.sin(beta0 + h) * sinc
        n = s.shape[0]
        zeros = jnp.zeros(n)
        k2 = jnp.full(n, -sign * gamma / length)
        q = about_d2(beta)
        out.append(
            jnp.stack([zeros, zeros, zeros, zeros, k2, zeros, q[:, 0], q[:, 1], q[:, 2], q[:, 3], x, zeros, z], axis=1)
        )
    return jnp.stack(out)


@takes_shooting_options(ShootingOptions(segments=4))
def bigon(
    w_over_t: float = 2.0,
    *,
    a: float | None = None,
    b: float | None = None,
    shooting_options: ShootingOptions,
    length: float = 1.0,
    gamma: float = math.radians(1.0),
) -> Scene:
    """Build the bigon scene.

    Args:
        w_over_t: aspect ratio; the rigidities come from it (parameter ``w_over_t``)
            unless ``a`` and ``b`` are both given (then parameters ``a``, ``b``).
        a, b: rigidity ratios given directly (both or neither).
        shooting_options: segments per strip ``M`` (default 4), Runge--Kutta steps per
            segment, solver and method (:class:`rodnet.shooting.ShootingOptions`; its
            fields may be given as keywords instead, ``segments=8``).
        length: strip length ``l`` (both strips).
        gamma: default value of the parameter ``gamma`` (rad); 1 degree, since
            ``F_u`` is singular at ``gamma = 0`` (see the module docstring).

    Returns:
        A :class:`Scene` whose ``problem`` has parameters ``gamma`` (rad) and
        ``w_over_t`` (or ``a``, ``b``), measures ``alpha``, ``epsilon``, ``psi``,
        ``theta``, ``phi``, ``mu_max``, the structured Jacobian, and whose
        ``start(gamma)`` is the exact planar two-arc solution.

    Raises:
        ValueError: (or its subclass ``NetworkError``) for bad settings.
    """
    for name, v in (("gamma", gamma), ("length", length)):
        if not math.isfinite(float(v)):
            raise SceneError(f"{name} must be finite, got {v!r}")
    if not float(length) > 0:
        raise SceneError(f"length must be positive, got {length!r}")
    material, rig = scene_material(w_over_t, a=a, b=b)
    params = {"gamma": float(gamma), **rig}
    network = bigon_network(material, float(length))
    network.check_params(params)
    shooting = shooting_options.shooting(network)
    K, M = shooting.K, shooting.M
    iB = network.node_unknown_offset[network.node_index("B")]
    s_starts = jnp.arange(M, dtype=jnp.float64) / M

    @jax.jit
    def planar_start(g):
        Y = planar_bigon_states(g, s_starts, float(length))  # (2, M, 13)
        node_u = jnp.stack([jnp.zeros(()), jnp.zeros(()), 0.5 * g])
        return shooting.pack(Y, jnp.zeros(K), node_u)

    def start(gamma_value, p=None):
        """The planar two-arc solution at ``gamma_value`` (rad): ``u0`` float64 ``(n,)``.

        One compiled call (run eagerly, its two dozen small operations would each be
        compiled, or read from the compilation cache, on a first run)."""
        return planar_start(jnp.asarray(gamma_value, dtype=jnp.float64))

    def end_B(u, p):
        return shooting.segment_ends(u, p)[0, -1, 10:13]

    def alpha(u, p):
        xB = end_B(u, p)
        return jnp.arctan2(xB[1], xB[0])

    def epsilon(u, p):
        return jnp.sum(shooting.strip_energies(u, p))

    def node_angle(j):
        return lambda u, p: shooting.unpack(u)[2][iB + j]

    def mu_max(u, p):
        return jnp.max(jnp.abs(shooting.unpack(u)[1]))

    measures = {
        "alpha": alpha,
        "epsilon": epsilon,
        "psi": node_angle(0),
        "theta": node_angle(1),
        "phi": node_angle(2),
        "mu_max": mu_max,
    }
    units = {"gamma": "rad", "alpha": "rad", "psi": "rad", "theta": "rad", "phi": "rad"}
    description = {
        "scene": "bigon",
        **rig,
        **shooting_options.to_json(),
        "length": float(length),
    }
    # Mode classification at branch points: the planar bigon lies in the x-z plane
    # (normal y); the mirror z -> -z exchanges strips 1 and 2.
    mirror = np.diag([1.0, 1.0, -1.0])

    def describe_kernel(u, p_values, kernel):
        # the mode's centreline displacements at every segment start of both strips (the
        # position entries of the shooting unknowns: no integration, nothing to compile)
        dY = shooting.unpack(np.asarray(kernel[:-1, 0]))[0]  # (K, M, 13)
        return planar_mode_class(dY[..., 10:13], (0.0, 1.0, 0.0), mirror, [(0, 1)])

    problem = shooting.problem(
        params,
        measures=measures,
        units=units,
        description=description,
        kernel_key=shooting.kernel_key(description),
        describe_kernel=describe_kernel,
        domains={"gamma": (0.0, math.pi)},  # the angle between the strips at their crossing
    )

    def extras(u, p):
        return {"B_position": end_B(u, p)}

    return Scene("bigon", problem, shooting, start, extras)
