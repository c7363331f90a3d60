r"""A single straight strip under an axial end load: Euler's columns (stability checks).

One strip ``"1"`` of length ``l`` along ``x``, its ``0`` end clamped at the origin
with the identity frame (``d3 = x``, ``d1 = z``, ``d2 = -y``), its ``1`` end at
node ``"B"``:

* ``ends="clamped-free"``: ``B`` is :class:`rodnet.network.FreeRigid` with the
  applied force ``(-f, 0, 0)``;
* ``ends="clamped-sliding"``: ``B`` is :class:`rodnet.network.SlidingClamp`
  (axis ``x``, frame the identity) with the axial force ``-f``.

The load parameter ``P`` is dimensionless, ``P = f l^2 / EI_weak`` with
``EI_weak = min(a, b) GJ`` (``a < b`` for ``w/t > 1``: the weak axis is ``d1``,
bending curvature ``k1``, deflection along ``y``), so the applied force over
``GJ`` is ``f = P min(a, b) / l^2``. The straight state (``N = (0, 0, -f)``,
``k = 0``, ``q = (1, 0, 0, 0)``, ``X = (l s, 0, 0)``, ``mu = 0``) solves both
problems for every ``P``. Euler's critical loads: ``P = pi^2/4`` (clamped--free)
and ``P = 4 pi^2`` (clamped--clamped with one clamp sliding axially); with
``w/t = 2`` (``b = 4 a``) the strong-axis loads are 4 times larger
(``pi^2``, ``16 pi^2``) and the clamped--sliding column's second weak mode
(antisymmetric) lies at ``P = 8.18 pi^2``.

Measures: ``tip_y``, ``tip_z`` (lateral displacement of ``B``), ``shortening``
(``l - x_B``), ``epsilon`` (elastic energy over ``GJ``), ``mu_max``.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from rodnet.errors import SceneError
from rodnet.material import Rigidities, rigidity_ratios
from rodnet.network import Attach, Clamped, FreeRigid, Network, Node, SlidingClamp, Strip
from rodnet.params import Expr
from rodnet.scenes.scene import Scene, takes_shooting_options
from rodnet.shooting import ShootingOptions

__all__ = ["column", "column_network", "ENDS"]

ENDS = ("clamped-free", "clamped-sliding")


def column_network(ends: str, a: float, b: float, length: float = 1.0, gravity: float | None = None) -> Network:
    """The column's :class:`Network` for ``ends`` in :data:`ENDS`, rigidities ``a, b`` and an
    optional constant gravity ``g`` (load ``-g z_hat`` per length)."""
    if ends not in ENDS:
        raise SceneError(f"ends must be one of {', '.join(ENDS)}, got {ends!r}")
    f = Expr(coef=-min(a, b) / length**2, param="P")  # applied axial force over GJ
    strip = Strip("1", Rigidities(a, b), length)
    if ends == "clamped-free":
        tip = FreeRigid(force=(f, 0.0, 0.0))
    else:
        tip = SlidingClamp(axis=(1.0, 0.0, 0.0), position=(length, 0.0, 0.0), force=f)
    nodes = (Node("A", Clamped(), (Attach("1", 0),)), Node("B", tip, (Attach("1", 1),)))
    return Network(nodes, (strip,), gravity)


@takes_shooting_options(ShootingOptions(segments=4))
def column(
    ends: str = "clamped-free",
    w_over_t: float = 2.0,
    *,
    shooting_options: ShootingOptions,
    length: float = 1.0,
    P: float = 0.5,
    gravity: float | None = None,
) -> Scene:
    """Build the column scene (parameter ``P = f l^2 / EI_weak``; see the module docstring).

    Args:
        ends: ``"clamped-free"`` or ``"clamped-sliding"``.
        w_over_t: aspect ratio of the cross section (sets the constant ``a, b``).
        shooting_options: shooting settings, default 4 segments (as for the bigon; its
            fields may be given as keywords).
        length: strip length ``l``.
        P: default load.
        gravity: optional constant nondimensional gravity ``g`` (then the straight
            state is only a start guess: the strip sags in ``-z``).

    Returns:
        A :class:`Scene`; ``start(P)`` is the straight state (exact without gravity).
    """
    if not (math.isfinite(float(length)) and float(length) > 0):
        raise SceneError(f"length must be positive and finite, got {length!r}")
    a, b = rigidity_ratios(w_over_t)
    network = column_network(ends, a, b, float(length), None if gravity is None else float(gravity))
    shooting = shooting_options.shooting(network)
    M = shooting.M
    weak = min(a, b)
    s_starts = jnp.arange(M, dtype=jnp.float64) / M

    def start(P_value, p=None):
        """The straight state at the load ``P_value``: ``u0`` float64 ``(n,)``."""
        f = jnp.asarray(P_value, dtype=jnp.float64) * weak / float(length) ** 2
        z = jnp.zeros(M)
        Y = jnp.stack([z, z, -f + z, z, z, z, 1.0 + z, z, z, z, float(length) * s_starts, z, z], axis=1)
        node_u = jnp.zeros(network.n_node_unknowns)
        return shooting.pack(Y[None], jnp.zeros(1), node_u)

    def tip(u, p):
        return shooting.segment_ends(u, p)[0, -1, 10:13]

    measures = {
        "tip_y": lambda u, p: tip(u, p)[1],
        "tip_z": lambda u, p: tip(u, p)[2],
        "shortening": lambda u, p: float(length) - tip(u, p)[0],
        "epsilon": lambda u, p: jnp.sum(shooting.strip_energies(u, p)),
        "mu_max": lambda u, p: jnp.max(jnp.abs(shooting.unpack(u)[1])),
    }
    description = {
        "scene": "column",
        "ends": ends,
        "w_over_t": float(w_over_t),
        **shooting_options.to_json(),
        "length": float(length),
        **({} if gravity is None else {"gravity": float(gravity)}),
    }
    problem = shooting.problem(
        {"P": float(P)},
        measures=measures,
        description=description,
        kernel_key=shooting.kernel_key(description),
    )
    return Scene("column", problem, shooting, start)
