"""Which states of the 6-bigon ring at 60 deg share a branch tree with a given state (w/t = 8).

    PYTHONPATH=$PWD python benchmarks/ring_connections.py [--depth D] [--down DEG] [--up DEG]
        [--max-branches K] [--max-points P] [--census FILE.h5] [--save FILE.npz]
        [--branches FILE.h5] STATE [STATE ...]

``STATE`` is a name for :func:`rodnet.scenes.ring_states.build_state` (``IIOIIO``, ``T2``, ...),
``FILE.h5:state-k`` (a state of a census file of ``rodnet discover``) or ``FILE.npz:k`` (the
``k``-th state, from 0, that an earlier run wrote with ``--save``). Each is traced in ``gamma``
over ``[--down, --up]`` (default 5 to 60 deg: down from 60 and back; with ``--up`` above 60
both ways), folds followed, branch points detected, and the branches crossing it at its branch
points ``--depth`` levels deep (default 1) are traced the same way, by
:func:`continuation.connected.connected_solutions` (``--max-points`` points per trace, default
300; at most ``--max-branches`` traces per state, default 12). Printed: the specials of each
trace, and every state met at 60 deg (cells, energy ``epsilon``, ``z_max``) with the branch
points switched at (label, deg) and, with ``--census``, which state of that file it is (up to
the deflated symmetries, RMS distance below 1e-6). ``--save`` writes the states met at 60 deg
(``u``, Newton-corrected there) to an ``.npz`` file, ``--branches`` every traced branch to an
HDF5 file. A ``build_state`` state is a *reference* here, not a census guess: this tells where
in ``gamma`` a census would have to switch to reach it.
"""

import argparse
import math
import time

import numpy as np

from continuation.connected import connected_solutions
from continuation.deflation import orbit
from continuation.problem import as_param_dict
from continuation.store import list_branches, load, save_branch
from rodnet.scenes.ring import cell_pattern, ring
from rodnet.scenes.ring_states import build_state
from rodnet.scenes.ring_symmetry import ring_symmetries
from rodnet.scenes.scene import DEFAULT_OPTIONS

GAMMA = math.radians(60.0)


def state(spec: str) -> np.ndarray:
    if spec.endswith(".h5") or ".h5:" in spec:
        path, name = spec.split(":", 1)
        return np.asarray(load(path, name).point(0).u)
    if ".npz:" in spec:
        path, k = spec.split(":", 1)
        return np.asarray(np.load(path)["u"][int(k)])
    return np.asarray(build_state(6, spec, GAMMA))


def census_states(path) -> list[tuple[str, np.ndarray, float]]:
    out = []
    for name in list_branches(path):
        if name.startswith("state-"):
            pt = load(path, name).point(0)
            out.append((name, np.asarray(pt.u), float(pt.measures["epsilon"])))
    return sorted(out, key=lambda s: int(s[0].split("-")[1]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("states", nargs="+")
    ap.add_argument("--depth", type=int, default=1)
    ap.add_argument("--down", type=float, default=5.0, help="lowest gamma, deg")
    ap.add_argument("--up", type=float, default=60.0, help="highest gamma, deg")
    ap.add_argument("--max-branches", type=int, default=12)
    ap.add_argument("--max-points", type=int, default=300)
    ap.add_argument("--census", default=None, help="a census file whose states are named when met")
    ap.add_argument("--save", default=None, help=".npz for the states met at 60 deg")
    ap.add_argument("--branches", default=None, help="HDF5 file for every traced branch")
    args = ap.parse_args()

    scene = ring(6, segments=2, steps=8, w_over_t=8.0)
    problem = scene.problem
    values = problem.param_values({"w_over_t": 8.0, "gamma": GAMMA})
    symmetries = ring_symmetries(scene)
    known = [(name, orbit(u, symmetries, tol=1e-6), e) for name, u, e in census_states(args.census)] \
        if args.census else []
    met_u, met_text = [], []

    def describe(u) -> str:
        m = problem.eval_measures(u, problem.inputs(values))
        text = (f"{cell_pattern(scene, u, as_param_dict(values))} epsilon {float(m['epsilon']):.6f} "
                f"z_max {float(m['z_max']):.4f}")
        for name, images, _ in known:
            d = min(float(np.sqrt(np.mean((np.asarray(u) - w) ** 2))) for w in images)
            if d < 1e-6:
                return f"{text} = census {name}"
        return text

    for spec in args.states:
        t0 = time.perf_counter()
        u = state(spec)
        print(f"{spec}: {describe(u)} ({time.perf_counter() - t0:.0f} s to build or read)", flush=True)

        def on_new(s):
            where = " ".join(f"{label}@{math.degrees(lam):.4f}" for label, lam in s.switches) or "its own branch"
            text = describe(s.u)
            print(f"  at 60 deg on {s.branch} ({where}): {text}", flush=True)
            met_u.append(np.asarray(s.u))
            met_text.append(f"{spec} {s.branch} ({where}): {text}")

        def log(message):
            print(f"  {time.perf_counter() - t0:.0f} s {message}", flush=True)

        r = connected_solutions(problem, "gamma", GAMMA, [u], bounds=(math.radians(args.down), math.radians(args.up)),
                                params={"w_over_t": 8.0}, symmetries=symmetries, depth=args.depth,
                                max_branches=args.max_branches, log=log, on_new=on_new,
                                **{**DEFAULT_OPTIONS, "max_points": args.max_points, "ds_min": 1e-4})
        for b in r.branches:
            sp = ", ".join(f"{s.kind} {s.label} {math.degrees(s.params['gamma']):.4f}"
                           + (f" (m={s.multiplicity})" if getattr(s, "multiplicity", 1) not in (None, 1) else "")
                           for s in b.special if s.kind not in ("user",))
            print(f"  {b.name}: {len(b)} points, {b.status}; {sp}")
            if args.branches:
                save_branch(b, args.branches, f"{spec.replace(':', '_').replace('/', '_')}-{b.name}", force=True)
        print(f"  {r.summary()}", flush=True)
        if args.save:
            np.savez(args.save, u=np.array(met_u), text=np.array(met_text))


if __name__ == "__main__":
    main()
