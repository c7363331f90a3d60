"""The host locus (``second_derivatives="host"``) against the exact path on the w/t = 2 bigon's B1.

Usage (``FILE`` from ``rodnet trace bigon --w-over-t 2 --from 40 --to 50 --out FILE``)::

    python benchmarks/host_locus.py compare FILE host forward   # locus_values at w/t 3, 5, 10 and 1.5, 1
    python benchmarks/host_locus.py calls FILE                  # the CLI's locus (w/t 1 -> 10), host:
                                                                # seconds, points, step-kernel calls

``compare`` prints, per method, the seconds and gamma (deg) at each value, then the largest
differences in gamma (rad) and in ``u`` between the first two methods. Import order matters
for the timings: ``rodnet`` is imported before NumPy, so OpenBLAS runs one thread as on the
command line (``rodnet/__init__.py``).
"""

import importlib
import sys
import time

importlib.import_module("rodnet")  # before NumPy: one OpenBLAS thread
import numpy as np  # noqa: E402

import continuation as C  # noqa: E402
from continuation.kernels import ContinuationKernels
from rodnet.scenes import scene_from_description
from rodnet.study import DEFAULT_OPTIONS

LEGS = ([3.0, 5.0, 10.0], [1.5, 1.0])


def _branch(path):
    br = C.load(path, "main")
    br.problem = scene_from_description(br.description).problem
    return br


def compare(path, methods):
    br = _branch(path)
    got = {}
    for method in methods:
        t0 = time.perf_counter()
        pts = [p for values in LEGS
               for p in C.locus_values(br, "B1", "w_over_t", values, second_derivatives=method, **DEFAULT_OPTIONS)]
        got[method] = (np.array([p.params["gamma"] for p in pts]), np.array([np.asarray(p.u) for p in pts]))
        print(method, f"{time.perf_counter() - t0:.1f} s", [f"{np.degrees(g):.12f}" for g in got[method][0]])
    if len(methods) >= 2:
        (ga, ua), (gb, ub) = got[methods[0]], got[methods[1]]
        print("max |d gamma| (rad):", float(np.max(np.abs(ga - gb))),
              "max |d u| per point:", np.max(np.abs(ua - ub), axis=1).tolist())


def calls(path):
    br = _branch(path)
    count = [0]
    analysis = ContinuationKernels.analysis

    def counted(self, z, pfixed):
        count[0] += 1
        return analysis(self, z, pfixed)

    ContinuationKernels.analysis = counted
    t0 = time.perf_counter()
    n = 0
    for direction in (1, -1):
        b = C.locus(br, "B1", "w_over_t", bounds=(1.0, 10.0), direction=direction, second_derivatives="host",
                    **DEFAULT_OPTIONS)
        n += len(b)
    print(f"locus {time.perf_counter() - t0:.1f} s, {n} points (both halves), {count[0]} step-kernel calls")


if __name__ == "__main__":
    if sys.argv[1] == "compare":
        compare(sys.argv[2], sys.argv[3:] or ["host", "forward"])
    else:
        calls(sys.argv[2])
