r"""The hinged bigon arm (paper appendix, Fig. HingedBigonArmConfigSet): two continuous
strips interwoven at pin joints.

Network (``N_b = n`` cells, strips of unit length between adjacent joints):

* strips ``b1 .. bn`` (the black strip, piece ``i`` from joint ``i`` to joint ``i+1``) and
  ``r1 .. rn`` (the red strip); every piece leaves joint ``i`` by its ``0`` end and enters
  joint ``i+1`` by its ``1`` end;
* joint ``"1"``: clamped at the origin with the identity frame (normal ``d2 = -y``,
  width ``d1 = z``, bisector ``d3 = x``), ``b1`` at ``+gamma_1/2`` and ``r1`` at
  ``-gamma_1/2`` about ``d2``, exactly the bigon's fixed end;
* joints ``"2" .. "n"``: :class:`rodnet.network.Pin` with the groups ``(0, 0, 1, 1)`` of
  ends ``(b_{i-1}:1, b_i:0, r_{i-1}:1, r_i:0)``: each strip passes through with a
  continuous frame and a continuous moment about ``d2``, and the two strips turn freely
  about the pin (32 unknowns, 32 conditions);
* joint ``"n+1"``: a pin with ends ``(b_n:1, r_n:1)`` in two groups (18 and 18).

The node frame of a pin is the black strip's frame there (Euler angles
``<i>.psi, <i>.theta, <i>.phi``); ``<i>.delta1`` is the red strip's frame turned from it
about ``d2``. The strips cross alternately, so the intersection angle at joint ``i`` is
``gamma_i = (-1)^i delta1_i`` (positive for the arm's planar shape); these are the
measures ``gamma_2 .. gamma_{n+1}`` (rad; degrees in ``info``).

Start: the linear continuous-beam solution (:mod:`rodnet.beam_model`): the black piece
``i`` is the cubic Hermite deflection ``z(s) = eta_i (s - 2 s^2 + s^3) + eta_{i+1} (s^3 - s^2)``
over ``x in [i-1, i]`` with ``eta_i = (-1)^(i+1) gamma_i / 2``, its tangent angle ``z'``,
curvature ``k2 = z''``, shear ``N1 = -b z'''``; the red strip is its mirror image
``z -> -z``. Newton corrects it; it converges for ``gamma_1`` up to tens of degrees.

At ``gamma_1 = 0`` (coincident straight strips) ``F_u`` is singular -- the bigon's
self-stress mode in every cell, tension in one strip and compression in the other --
and its singular value grows like the local angle squared; the last cells of a long arm
have small angles (``gamma_{n+1} ~ gamma_1 / (2 (3.7)^(n-1))``), so start at a few degrees.

Measures: ``gamma_2 .. gamma_{n+1}``, ``epsilon`` (elastic energy, as the bigon's),
``y_max`` (largest ``|y|`` of any segment start: 0 while the arm is planar) and ``mu_max``.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from rodnet.beam_model import angle_sequence
from rodnet.errors import SceneError
from rodnet.material import scene_material
from rodnet.network import Attach, Clamped, Network, NetworkError, Node, Pin, Strip
from rodnet.params import Expr
from rodnet.rotations import about_d2
from rodnet.scenes.scene import Scene, takes_shooting_options
from rodnet.shooting import ShootingOptions

__all__ = ["hinged_arm", "hinged_arm_network", "linear_arm_states"]


def _check_n(n) -> int:
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise NetworkError(f"a hinged bigon arm needs a positive integer number of cells n, got {n!r}")
    return int(n)


def hinged_arm_network(n: int, material) -> Network:
    """The :class:`Network` of an ``n``-cell hinged bigon arm (see the module docstring)."""
    n = _check_n(n)
    strips = tuple(Strip(f"{c}{i}", material, 1.0) for c in "br" for i in range(1, n + 1))
    nodes = [Node("1", Clamped(), (Attach("b1", 0, Expr(coef=0.5, param="gamma_1")),
                                   Attach("r1", 0, Expr(coef=-0.5, param="gamma_1"))))]
    for i in range(2, n + 1):
        nodes.append(Node(str(i), Pin(groups=(0, 0, 1, 1)),
                          (Attach(f"b{i - 1}", 1), Attach(f"b{i}", 0), Attach(f"r{i - 1}", 1), Attach(f"r{i}", 0))))
    nodes.append(Node(str(n + 1), Pin(groups=(0, 1)), (Attach(f"b{n}", 1), Attach(f"r{n}", 1))))
    return Network(tuple(nodes), strips)


def linear_arm_states(n: int, gamma_1, b, s):
    """The linear-beam guess of the module docstring at arc lengths ``s`` (``(n_s,)``):
    states ``(2n, n_s, 13)`` in strip order ``b1..bn, r1..rn``, and the node unknowns
    ``(4n,)`` (per pin joint: Euler angles ``(0, 0, -eta_i)`` and ``delta1 = -2 eta_i``)."""
    gam = angle_sequence(n, 1.0)  # ratios gamma_i / gamma_1 of the linear model
    eta = jnp.asarray(gamma_1, dtype=jnp.float64) * 0.5 * jnp.asarray(gam * (-1.0) ** np.arange(n + 1))
    s = jnp.asarray(s, dtype=jnp.float64)
    out = []
    for mirror in (1.0, -1.0):
        for i in range(n):
            ea, eb = mirror * eta[i], mirror * eta[i + 1]
            z = ea * (s - 2 * s**2 + s**3) + eb * (s**3 - s**2)
            beta = ea * (1 - 4 * s + 3 * s**2) + eb * (3 * s**2 - 2 * s)
            k2 = ea * (6 * s - 4) + eb * (6 * s - 2)
            N1 = -b * 6.0 * (ea + eb) * jnp.ones_like(s)
            q = about_d2(beta)
            zeros = jnp.zeros_like(s)
            out.append(jnp.stack([N1, zeros, zeros, zeros, k2, zeros, q[:, 0], q[:, 1], q[:, 2], q[:, 3],
                                  i + s, zeros, z], axis=1))
    node_u = jnp.stack([v for i in range(1, n + 1) for v in (0.0 * eta[i], 0.0 * eta[i], -eta[i], -2.0 * eta[i])])
    return jnp.stack(out), node_u


@takes_shooting_options(ShootingOptions(segments=2))
def hinged_arm(
    n: int = 3,
    w_over_t: float = 1.2,
    *,
    a: float | None = None,
    b: float | None = None,
    shooting_options: ShootingOptions,
    gamma_1: float = math.radians(5.0),
) -> Scene:
    """Build the hinged bigon arm of ``n`` cells.

    Args:
        n: number of cells ``N_b`` (>= 1); ``2 n`` strips of unit length.
        w_over_t: aspect ratio (parameter ``w_over_t``) unless ``a`` and ``b`` are given.
        a, b: rigidity ratios given directly (both or neither).
        shooting_options: shooting and integration settings, default 2 segments
            (:class:`rodnet.shooting.ShootingOptions`; its fields may be given as keywords).
        gamma_1: default of the parameter ``gamma_1`` (rad), the clamped joint's angle.

    Returns:
        A :class:`Scene` with parameters ``gamma_1`` (rad) and ``w_over_t`` (or ``a, b``),
        measures ``gamma_2 .. gamma_{n+1}``, ``epsilon``, ``y_max``, ``mu_max``, and
        ``start(gamma_1)`` the linear-beam guess (Newton corrects it).
    """
    n = _check_n(n)
    if not math.isfinite(float(gamma_1)):
        raise SceneError(f"gamma_1 must be finite, got {gamma_1!r}")
    material, rig = scene_material(w_over_t, a=a, b=b)
    params = {"gamma_1": float(gamma_1), **rig}
    network = hinged_arm_network(n, material)
    network.check_params(params)
    shooting = shooting_options.shooting(network)
    K, M = shooting.K, shooting.M
    s_starts = jnp.arange(M, dtype=jnp.float64) / M
    b_default = float(network.strips[0].material(params)[1])
    delta_index = [network.node_unknown_offset[network.node_index(str(i))] + 3 for i in range(2, n + 2)]

    def start(gamma_value, p=None):
        """The linear-beam guess at ``gamma_1 = gamma_value`` (rad): ``u0`` float64 ``(n,)``."""
        Y, node_u = linear_arm_states(n, gamma_value, b_default, s_starts)
        return shooting.pack(Y, jnp.zeros(K), node_u)

    def joint_angle(i, idx):
        sign = (-1.0) ** i
        return lambda u, p: sign * shooting.unpack(u)[2][idx]

    measures = {f"gamma_{i}": joint_angle(i, idx) for i, idx in zip(range(2, n + 2), delta_index)}
    measures["epsilon"] = lambda u, p: jnp.sum(shooting.strip_energies(u, p))
    measures["y_max"] = lambda u, p: jnp.max(jnp.abs(shooting.unpack(u)[0][..., 11]))
    measures["mu_max"] = lambda u, p: jnp.max(jnp.abs(shooting.unpack(u)[1]))
    units = {"gamma_1": "rad", **{f"gamma_{i}": "rad" for i in range(2, n + 2)}}
    description = {
        "scene": "hinged-arm",
        "n": n,
        **rig,
        **shooting_options.to_json(),
    }
    problem = shooting.problem(
        params,
        measures=measures,
        units=units,
        description=description,
        kernel_key=shooting.kernel_key(description),
    )

    def extras(u, p):
        Y0, Y1 = shooting.end_states(u, p)
        return {"joint_positions": jnp.concatenate([Y0[:1, 10:13], Y1[:n, 10:13]])}

    return Scene("hinged-arm", problem, shooting, start, extras)
