"""A small dense SVD with the host BLAS at its default thread count and at one thread.

The engine's host-side linear algebra works on matrices of tens to hundreds of rows; this prints
the median time of ``np.linalg.svd`` of an ``n x (n+1)`` random matrix (``n`` = 300, or the first
argument) with OpenBLAS's own thread count and with one thread (``threadpoolctl``), in a process
that loaded NumPy before anything capped its threads.

    python benchmarks/blas_threads.py [n]
"""

import statistics
import sys
import time

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

n = int(sys.argv[1]) if len(sys.argv) > 1 else 300
a = np.random.default_rng(0).random((n, n + 1))


def median_ms(repeat: int = 20) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        np.linalg.svd(a)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


threads = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
print(f"svd of {n} x {n + 1}: default BLAS threads {threads}: {median_ms():.1f} ms")
with threadpool_limits(1, user_api="blas"):
    print(f"svd of {n} x {n + 1}: one BLAS thread: {median_ms():.1f} ms")
