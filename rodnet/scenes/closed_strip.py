r"""A closed naturally curved strip (paper section 6.2, Figure bigonRinglooping(d)).

One strip ``"1"`` of length 1 with rest curvature ``k1n = 2 pi c`` about its width
direction ``d1`` (bending in the plane of the strip's normal), closed on itself:
both ends sit at the clamped node ``"0"`` at the origin with the identity frame
(``d3 = x``, ``d2 = -y``, ``d1 = z``). The parameter is the overcurvature
``c = k_n L_s / (2 pi)`` (``L_s = 1``), named ``overcurvature``.

Clamping one material point of a free closed strip removes its rigid motions
only: the clamp is the strip's sole support, so global equilibrium makes its
reaction vanish, and the conditions close the loop (position and frame of the
two ends agree; the arriving quaternion is ``-q`` for an odd number of turns of
the frame, ``qsign = -1``). Unknowns ``14``, conditions ``14`` (before segmenting).

Exact states: the ``m``-covered planar circle (``m`` odd), ``k1 = 2 pi m``,
``k2 = tau = 0``, ``N = 0``, radius ``1 / (2 pi m)``, centre ``(0, 1/(2 pi m), 0)``,
is an equilibrium for *every* ``c`` (the bending moment ``a (k1 - k1n) d1`` is
constant, ``d1 = z``), with energy

    epsilon = 0.5 int_0^1 a (k1 - k1n)^2 ds = 2 pi^2 a (m - c)^2,

zero at ``c = m``. Its out-of-plane branch points ``m-`` and ``m+`` are double
(the circle is invariant under the shift ``s -> s + const``, whose rotations
carry the kernel). Off the plane the shift symmetry is continuous: every
non-circular solution comes in a one-parameter family of shifted copies, so
``F_u`` is singular along the folded branches and they cannot be traced with
this formulation (a phase condition would be needed); the planar branches and
their branch points can.

Measures: ``epsilon``, ``z_max`` (largest ``|z|`` at segment starts), ``tau_0``
(twist at ``s = 0``), ``mu_max``.
"""

from __future__ import annotations

import functools
import math

import jax.numpy as jnp

from rodnet.errors import SceneError
from rodnet.material import scene_material
from rodnet.network import Attach, Clamped, Network, NetworkError, Node, Strip
from rodnet.params import Expr
from rodnet.scenes.ring import arc_states
from rodnet.scenes.scene import Scene, takes_shooting_options
from rodnet.shooting import ShootingOptions

__all__ = ["closed_strip", "closed_strip_network", "circle_energy"]


def closed_strip_network(material) -> Network:
    """The :class:`Network` of the closed strip (see the module docstring)."""
    kn = Expr(coef=2.0 * math.pi, param="overcurvature")
    strip = Strip("1", material, 1.0, natural=(kn, 0.0, 0.0))
    node = Node("0", Clamped(), (Attach("1", 0, 0.0), Attach("1", 1, 0.0, -1)))
    return Network((node,), (strip,))


def circle_energy(a: float, overcurvature: float, loops: int) -> float:
    """``epsilon = 2 pi^2 a (m - c)^2`` of the ``m``-covered circle (exact)."""
    return 2.0 * math.pi**2 * a * (loops - overcurvature) ** 2


@takes_shooting_options(ShootingOptions(segments=4))
def closed_strip(w_over_t: float = 8.0, *, a: float | None = None, b: float | None = None,
                 shooting_options: ShootingOptions, overcurvature: float = 1.0) -> Scene:
    """Build the closed curved strip scene.

    Args:
        w_over_t: aspect ratio (parameter ``w_over_t``) unless ``a`` and ``b`` are given.
        a, b: rigidity ratios given directly (both or neither).
        shooting_options: segments of the strip (default 4: a 1-loop circle turns by
            ``2 pi``, a 7-loop one by ``14 pi``; see :func:`closed_strip` in the tests for
            the refinement) and integrator settings (:class:`rodnet.shooting.ShootingOptions`;
            its fields may be given as keywords).
        overcurvature: default value of ``c = k_n / (2 pi)``.

    Returns:
        A :class:`Scene` with parameters ``overcurvature`` and ``w_over_t`` (or ``a``,
        ``b``); ``start(c, loops=1)`` is the exact ``loops``-covered circle (odd ``loops``).
    """
    return _closed_core(None if a is not None else float(w_over_t), a, b, shooting_options, float(overcurvature))


@functools.lru_cache(maxsize=16)
def _closed_core(w_over_t, a, b, shooting_options, overcurvature) -> Scene:
    if not math.isfinite(overcurvature):
        raise SceneError(f"overcurvature must be finite, got {overcurvature!r}")
    material, rig = scene_material(w_over_t, a=a, b=b)
    network = closed_strip_network(material)
    params = {"overcurvature": overcurvature, **rig}
    network.check_params(params)
    shooting = shooting_options.shooting(network)
    s_starts = jnp.arange(shooting.M, dtype=jnp.float64) / shooting.M

    def start(c=None, loops: int = 1):
        """The exact ``loops``-covered planar circle (any ``c``; ``loops`` odd)."""
        if not isinstance(loops, int) or isinstance(loops, bool) or loops < 1 or loops % 2 == 0:
            raise NetworkError(f"the closed strip's circle needs an odd number of loops >= 1 (the clamp meets "
                               f"the arriving frame as -q), got {loops!r}")
        Y = arc_states(jnp.array([1.0, 0.0, 0.0, 0.0]), jnp.zeros(3), (2.0 * math.pi * loops, 0.0, 0.0), s_starts)
        return shooting.pack(Y[None], jnp.zeros(1), jnp.zeros(0))

    def epsilon(u, p):
        return jnp.sum(shooting.strip_energies(u, p))

    def z_max(u, p):
        return jnp.max(jnp.abs(shooting.unpack(u)[0][:, :, 12]))

    def tau_0(u, p):
        return shooting.unpack(u)[0][0, 0, 5]

    def mu_max(u, p):
        return jnp.max(jnp.abs(shooting.unpack(u)[1]))

    description = {"scene": "closed-strip", **rig, **shooting_options.to_json()}
    problem = shooting.problem(
        params,
        measures={"epsilon": epsilon, "z_max": z_max, "tau_0": tau_0, "mu_max": mu_max},
        units={},
        description=description,
        kernel_key=shooting.kernel_key(description),
    )
    return Scene("closed-strip", problem, shooting, start)
