"""Which states of the 6-bigon ring at 60 deg share a branch tree with a given state (w/t = 8).

    PYTHONPATH=$PWD python benchmarks/ring_connections.py DEPTH STATE [STATE ...]

``STATE`` is a name for :func:`rodnet.scenes.ring_states.build_state` (``IIOIIO``, ``T2``, ...)
or ``FILE.h5:state-k`` (a state of a census file of ``rodnet discover``). Each is traced in
``gamma`` down to 5 deg and back (folds followed, branch points detected), and the branches
crossing it at its branch points ``DEPTH`` levels deep, by
:func:`continuation.connected.connected_solutions` (300 points per trace, at most 12 traces per
state). Printed: the specials of each trace, and every state met at 60 deg (cells, energy
``epsilon``, ``z_max``) with the branch points switched at (label, deg). A ``build_state``
state is a *reference* here, not a census guess: this tells where in ``gamma`` a census
would have to switch to reach it.
"""

import math
import sys
import time

import numpy as np

from continuation.connected import connected_solutions
from continuation.problem import as_param_dict
from continuation.store import load
from rodnet.scenes.ring import cell_pattern, ring
from rodnet.scenes.ring_states import build_state
from rodnet.scenes.ring_symmetry import ring_symmetries
from rodnet.scenes.scene import DEFAULT_OPTIONS

GAMMA = math.radians(60.0)


def state(spec: str) -> np.ndarray:
    if ":" in spec:
        path, name = spec.split(":", 1)
        return np.asarray(load(path, name).point(0).u)
    return np.asarray(build_state(6, spec, GAMMA))


def main(depth: int, specs):
    scene = ring(6, segments=2, steps=8, w_over_t=8.0)
    problem = scene.problem
    values = problem.param_values({"w_over_t": 8.0, "gamma": GAMMA})

    def describe(u) -> str:
        m = problem.eval_measures(u, problem.inputs(values))
        return (f"{cell_pattern(scene, u, as_param_dict(values))} epsilon {float(m['epsilon']):.6f} "
                f"z_max {float(m['z_max']):.4f}")

    for spec in specs:
        t0 = time.perf_counter()
        u = state(spec)
        print(f"{spec}: {describe(u)} ({time.perf_counter() - t0:.0f} s to build or read)", flush=True)

        def on_new(s):
            where = " ".join(f"{label}@{math.degrees(lam):.4f}" for label, lam in s.switches) or "its own branch"
            print(f"  at 60 deg on {s.branch} ({where}): {describe(s.u)}", flush=True)

        def log(message):
            print(f"  {time.perf_counter() - t0:.0f} s {message}", flush=True)

        r = connected_solutions(problem, "gamma", GAMMA, [u], bounds=(math.radians(5.0), GAMMA),
                                params={"w_over_t": 8.0}, symmetries=ring_symmetries(scene), depth=depth,
                                max_branches=12, log=log, on_new=on_new, **{**DEFAULT_OPTIONS, "max_points": 300})
        for b in r.branches:
            sp = ", ".join(f"{s.kind} {math.degrees(s.params['gamma']):.4f}" for s in b.special if s.kind != "user")
            print(f"  {b.name}: {len(b)} points; {sp}")
        print(f"  {r.summary()}", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2:])
