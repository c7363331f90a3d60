"""XLA compile seconds of the bigon's F, F_u and their derivatives, and of the B1 locus step kernel.

    python benchmarks/derivative_compile.py programs            # F, F_u, batched F_u, nested JVPs
    python benchmarks/derivative_compile.py locus forward differences

``programs``: each program jitted and compiled alone (``jax.jit(f).lower(u, p).compile()``)
at a planar bigon state (w/t = 2, gamma = 45 deg). ``locus MODE...``: the first call of the
continuation step kernel of the B1 locus in w/t (:func:`continuation.locus.augmented_problem`
with ``second_derivatives=MODE``), which is its compilation. Run with ``RODNET_JAX_CACHE=off``
so that nothing is read from the persistent cache; each line prints the 1-minute load.
"""

from __future__ import annotations

import math
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np


def _bigon():
    from rodnet.scenes import build_scene

    scene = build_scene("bigon")
    gamma = 45 * math.pi / 180
    u = np.asarray(scene.start(gamma))
    return scene.problem, u, {"gamma": gamma, "w_over_t": 2.0}


def programs() -> None:
    P, u0, values = _bigon()
    u, p = jnp.asarray(u0), P.inputs(P.param_values(values))
    tangents = jnp.asarray(np.random.default_rng(0).standard_normal((2, u.shape[0])))
    jac = P.jac_u
    progs = {
        "F": lambda u, p: P.residual(u, p),
        "F_u": lambda u, p: jac(u, p),
        "F_u vmapped over 2 points": lambda u, p: jax.vmap(lambda x: jac(x, p))(jnp.stack([u, u + 1e-5])),
        "F_u vmapped over 4 points": lambda u, p: jax.vmap(lambda x: jac(x, p))(jnp.stack([u, u + 1e-5, u - 1e-5, 2 * u])),
        "F_u at two points (two copies)": lambda u, p: jac(u, p) + jac(u + 1e-5, p),
        "JVP of F_u, one tangent": lambda u, p: jax.jvp(lambda x: jac(x, p), (u,), (tangents[0],))[1],
        "JVP of F_u vmapped over 2 tangents": lambda u, p: jax.vmap(
            lambda t: jax.jvp(lambda x: jac(x, p), (u,), (t,))[1])(tangents),
    }
    for name, f in progs.items():
        t0 = time.perf_counter()
        lowered = jax.jit(f).lower(u, p)
        t1 = time.perf_counter()
        lowered.compile()
        t2 = time.perf_counter()
        print(f"{name:36s} trace+lower {t1 - t0:6.2f} s  compile {t2 - t1:7.2f} s  load {os.getloadavg()[0]:.2f}",
              flush=True)


def locus(modes) -> None:
    from continuation.kernels import kernels_for
    from continuation.locus import _augmented_start, augmented_problem

    P, u, values = _bigon()
    n = P.n_unknowns
    for mode in modes:
        aug = augmented_problem(P, "gamma", "bp", 1, second_derivatives=mode)
        k = kernels_for(aug, "w_over_t")
        data = {"locus_b": np.eye(n)[0], "locus_c": np.eye(n)[1], "locus_u0": u}
        pfixed = aug.inputs({a: v for a, v in aug.param_values(values).items() if a != "w_over_t"}, data)
        z = np.concatenate([_augmented_start(u, values, "gamma", "bp", 1), [values["w_over_t"]]])
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        k.jacobian(z, pfixed).block_until_ready()
        print(f"{mode:12s} locus step kernel, first call {time.perf_counter() - t0:7.1f} s  "
              f"load {load0:.2f} -> {os.getloadavg()[0]:.2f}", flush=True)


def main(argv=None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] not in ("programs", "locus"):
        print(__doc__)
        return 2
    if args[0] == "programs":
        programs()
    else:
        locus(args[1:] or ["forward", "differences"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
