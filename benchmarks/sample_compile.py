"""Compile and run cost of the bigon's centerline sampling kernel under each integration driver.

``Shooting.sample`` integrates every strip from its segment starts to 65 arc lengths; a
picture (``Scene.centerlines``) samples with the ``"rolled"`` driver. For each driver named on
the command line (``same`` = the scene's own, the unrolled tableau), this prints the lowering
and compile wall time, the compile's process CPU time, the run time per call (median of 5) and
the largest difference from the first driver's samples.

    PYTHONPATH=$PWD RODNET_JAX_CACHE=$(mktemp -d) python benchmarks/sample_compile.py same step rolled
"""

import dataclasses
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from rodnet.scenes import build_scene
from rodnet.shooting import Shooting

scene = build_scene("bigon", w_over_t=2.0)
gamma = np.radians(60.0)
u, p = scene.start(gamma), scene.params(gamma=gamma)
s = jnp.linspace(0.0, 1.0, 65)
reference = None
for method in sys.argv[1:] or ["same", "rolled"]:
    sh = scene.shooting
    if method != "same":
        sh = Shooting(sh.network, segments=sh.segments, integrator=dataclasses.replace(sh.integrator, method=method))
    t0, c0 = time.perf_counter(), time.process_time()
    lowered = jax.jit(sh.sample).lower(u, p, s)
    t1 = time.perf_counter()
    compiled = lowered.compile()
    t2, c2 = time.perf_counter(), time.process_time()
    y = np.asarray(compiled(u, p, s))
    runs = []
    for _ in range(5):
        t = time.perf_counter()
        compiled(u, p, s).block_until_ready()
        runs.append(time.perf_counter() - t)
    reference = y if reference is None else reference
    print(f"{method:7s} lower {t1 - t0:5.2f} s  compile {t2 - t1:5.2f} s (process CPU {c2 - c0:5.2f} s)  "
          f"run {statistics.median(runs) * 1e3:6.1f} ms  max|diff| {np.max(np.abs(y - reference)):.1e}", flush=True)
