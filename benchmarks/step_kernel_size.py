"""Size and compile cost of a scene's continuation step kernel, and where XLA spends the compile.

The step kernel (:class:`continuation.kernels.ContinuationKernels`, one Newton corrector and
its analysis in one compiled call) is what a first trace waits for. This prints, for one
scene, the kernel's StableHLO size (lines, ``while`` loops: one per integration and per
iterative solver), the optimized HLO's size and number of fusions (XLA:CPU compiles every
fusion to machine code separately), and the compile's wall and CPU time with the persistent
cache off. ``--profile`` also records the compile with ``jax.profiler`` and prints the XLA
phases that took longest (HLO passes, per-fusion code generation, LLVM).

Run:  python benchmarks/step_kernel_size.py [--scene bigon|ring] [--profile] [--no-compile]
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import math
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

from continuation.kernels import kernels_for
from rodnet.scenes import build_scene

SCENES = {"bigon": dict(w_over_t=2.0), "ring": dict(n=6, w_over_t=8.0)}


def step_arguments(k, scene, gamma):
    """Arguments of the step kernel at the scene's start solution (the tracer's shapes)."""
    n = k.n
    values = scene.params(gamma=gamma)
    pfixed = {name: v for name, v in values.items() if name != "gamma"}
    z = jnp.concatenate([scene.start(gamma), jnp.asarray([gamma])])
    e = jnp.zeros(n + 1).at[-1].set(1.0)
    block = jnp.asarray(np.random.default_rng(0).standard_normal((n + 1, min(8, n + 1))))
    lu, piv = k.no_chord()
    return (z, e, e, pfixed, jnp.asarray(1e-10), jnp.asarray(np.int32(8)), jnp.asarray(np.int32(0)), block, block,
            jnp.asarray(np.int32(12)), lu, piv, jnp.asarray(np.int32(8)))


def profile_compile(lowered, top: int = 25) -> None:
    """Compile ``lowered`` under ``jax.profiler`` and print the longest XLA phases (summed)."""
    with tempfile.TemporaryDirectory() as d:
        jax.profiler.start_trace(d, create_perfetto_trace=True)
        lowered.compile()
        jax.profiler.stop_trace()
        events = json.load(gzip.open(glob.glob(d + "/**/*.trace.json.gz", recursive=True)[0]))["traceEvents"]
    total, count = collections.Counter(), collections.Counter()
    for e in events:
        if e.get("ph") == "X":
            total[e["name"]] += e.get("dur", 0) / 1e6
            count[e["name"]] += 1
    print(f"{'seconds':>8}  {'events':>6}  phase")
    for name, seconds in total.most_common(top):
        print(f"{seconds:8.2f}  {count[name]:6d}  {name[:100]}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", choices=sorted(SCENES), default="bigon")
    ap.add_argument("--profile", action="store_true", help="print where XLA spends the compile")
    ap.add_argument("--no-compile", action="store_true", help="StableHLO size only")
    args = ap.parse_args()
    jax.config.update("jax_enable_compilation_cache", False)

    scene = build_scene(args.scene, **SCENES[args.scene])
    k = kernels_for(scene.problem, "gamma")
    step_args = step_arguments(k, scene, math.radians(30.0))
    t0 = time.perf_counter()
    lowered = k.step.trace(*step_args, with_eigs=True).lower()
    t1 = time.perf_counter()
    text = lowered.as_text()
    print(f"{args.scene}: n = {k.n}; StableHLO {text.count(chr(10))} lines, {text.count('stablehlo.while')} while loops; "
          f"trace + lower {t1 - t0:.2f} s")
    if args.no_compile:
        return
    if args.profile:
        profile_compile(lowered)
        return
    c0, w0 = time.process_time(), time.perf_counter()
    compiled = lowered.compile()
    c1, w1 = time.process_time(), time.perf_counter()
    optimized = compiled.as_text()
    print(f"compile {w1 - w0:.2f} s wall, {c1 - c0:.2f} s CPU; optimized HLO {optimized.count(chr(10))} lines, "
          f"{optimized.count(' fusion(')} fusions")


if __name__ == "__main__":
    main()
