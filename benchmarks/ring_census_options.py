"""Deflated search on the 6-bigon ring at w/t = 8, gamma = 60 deg under several deflation settings.

Bases: the all-I state (``build_state(6, "IIIIII", 60 deg)``) and the exact three-loop, both
given as known; guesses: each base moved by ``+- eps max(1, ||u||) v_j / ||v_j||`` along the
``n_singular`` softest right singular vectors of ``F_u`` (RMS norm). Mirror and cell rotation
deflated. One line per setting: the search summary and (cells, z_max, energy) of each new state.

    PYTHONPATH=$PWD python benchmarks/ring_census_options.py N_SINGULAR,SEARCH_ITERS EPS:LINE_SEARCH:SHIFT:MAX_STEP ...

e.g. ``6,80 0.5:none:1:inf 0.5:backtracking:1:inf 0.5:none:1:0.3``.
"""

import json
import math
import sys
import time

import jax.numpy as jnp
import numpy as np

from continuation.deflation import DeflationOptions, _analysis_kernel, deflated_search
from continuation.problem import as_param_dict
from rodnet.scenes.ring import cell_pattern, ring
from rodnet.scenes.ring_states import build_state
from rodnet.scenes.ring_symmetry import ring_symmetries


def main(argv):
    n_singular, iters = (int(x) for x in argv[0].split(","))
    gamma = math.radians(60.0)
    scene = ring(6, 8.0)
    problem = scene.problem
    params = {"w_over_t": 8.0, "gamma": gamma}
    values = problem.param_values(params)
    bases = [np.asarray(build_state(6, "IIIIII", gamma)), np.asarray(scene.start(gamma, "three-loop"))]
    analysis = _analysis_kernel(problem, "gamma")
    soft = []
    for u in bases:
        fu, _ = analysis(jnp.asarray(u), problem.inputs(values))
        _, sv, vt = np.linalg.svd(np.asarray(fu))
        print("smallest singular values", np.array2string(sv[::-1][:n_singular], precision=4), flush=True)
        soft.append(vt[::-1][:n_singular])
    p = as_param_dict(values)
    for spec in argv[1:]:
        eps, line_search, shift, max_step = spec.split(":")
        eps, shift, max_step = float(eps), float(shift), float(max_step)
        guesses = []
        for u, vs in zip(bases, soft):
            scale = eps * max(1.0, float(np.sqrt(np.mean(u * u))))
            for v in vs:
                v = v / np.sqrt(np.mean(v * v))
                guesses += [u + scale * v, u - scale * v]
        options = DeflationOptions(tol=1e-10, max_iterations=100, search_max_iterations=iters, min_capacity=256,
                                   line_search=line_search, shift=shift, max_step=max_step)
        t0 = time.perf_counter()
        r = deflated_search(problem, params, guesses, known=bases, symmetries=ring_symmetries(scene), options=options)
        new = []
        for u in r.solutions:
            m = problem.eval_measures(jnp.asarray(u), problem.inputs(values))
            new.append((cell_pattern(scene, u, p), round(float(m["z_max"]), 4), round(float(m["epsilon"]), 6)))
        print(spec, json.dumps(r.summary()), new, f"{time.perf_counter() - t0:.1f} s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
