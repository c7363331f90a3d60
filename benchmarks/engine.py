"""Engine benchmark: pseudo-arclength continuation of the 1-D Bratu problem.

    u'' + lam exp(u) = 0 on (0, 1),  u(0) = u(1) = 0,

second-order finite differences on n interior points, traced from lam = 0
around the fold (lam* = 3.513830719125161) to lam = 1 on the upper branch.
Prints, for n = 100 and n = 400: compile time (first run minus a warm run),
median wall time of repeated warm runs, points per second, Newton iterations
per point, the located fold and its error against lam* (the O(h^2)
discretisation error dominates), and the cost of the eigenvalue test per point
(the same trace with eigen_test off).

Run:  python benchmarks/engine.py [--repeat 5]
"""

import argparse
import statistics
import time

import jax.numpy as jnp
import numpy as np

import continuation as C

LAM_STAR = 3.513830719125161


def bratu_fd(n):
    h = 1.0 / (n + 1)

    def residual(u, p):
        up = jnp.concatenate([u[1:], jnp.zeros(1)])
        um = jnp.concatenate([jnp.zeros(1), u[:-1]])
        return (up - 2 * u + um) / h**2 + p["lam"] * jnp.exp(u)

    mid = n // 2
    return C.Problem(residual, n, {"lam": 0.0}, measures={"u_mid": lambda u, p: u[mid]})


def run(prob, n, eigen_test):
    b = C.trace(prob, np.zeros(n), "lam", params={"lam": 0.5}, bounds=(0.5, 4.0), ds=0.1, ds_max=0.5,
                max_points=400, eigen_test=eigen_test, tol=1e-10)
    # stop criterion: the branch returns to lam = 0 (lower bound) after the fold
    return b


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"{'n':>5} {'compile s':>10} {'run s':>8} {'points':>7} {'pts/s':>8} {'newton/pt':>10} "
          f"{'fold lam':>14} {'|err|':>9} {'eig cost/pt ms':>15}")
    for n in (100, 400):
        prob = bratu_fd(n)
        t0 = time.perf_counter()
        b = run(prob, n, True)
        first = time.perf_counter() - t0
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            b = run(prob, n, True)
            times.append(time.perf_counter() - t0)
        warm = statistics.median(times)
        run(prob, n, False)
        times_no = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            run(prob, n, False)
            times_no.append(time.perf_counter() - t0)
        no_eig = statistics.median(times_no)
        fold = b.specials("fold")[0].params["lam"]
        pts = len(b)
        newton_pt = _newton_per_point(prob, n)
        print(f"{n:>5} {first - warm:>10.2f} {warm:>8.3f} {pts:>7d} {pts / warm:>8.1f} {newton_pt:>10.2f} "
              f"{fold:>14.10f} {abs(fold - LAM_STAR):>9.2e} {1e3 * (warm - no_eig) / pts:>15.3f}")


def _newton_per_point(prob, n):
    """Mean Newton iterations per accepted point, counted on the step kernel's results."""
    from continuation.kernels import kernels_for

    k = kernels_for(prob, "lam")
    original = k.step
    counts = []

    def counting(*a, **kw):
        c, an = original(*a, **kw)
        counts.append(int(c.iterations))
        return c, an

    k.step = counting
    try:
        b = run(prob, n, True)
    finally:
        k.step = original
    return sum(counts) / len(b)


def eigen_cost(sizes=(400, 1600, 3200), repeat=5):
    """Cost of one continuation point (corrector + analysis) with and without the
    eigenvalue/singular-triplet tests, at the sizes where the dense LU dominates."""
    import jax

    from continuation.kernels import kernels_for

    print()
    print(f"{'n':>5} {'point ms (tests on)':>20} {'point ms (det only)':>20} {'test share':>11}")
    for n in sizes:
        prob = bratu_fd(n)
        k = kernels_for(prob, "lam")
        z = jnp.zeros(n + 1).at[-1].set(1.0)
        t = jnp.zeros(n + 1).at[-1].set(1.0)
        x0 = jnp.asarray(np.random.default_rng(0).standard_normal((n + 1, 8)))
        args = (z, t, t, {}, jnp.asarray(1e-10), jnp.asarray(np.int32(10)), jnp.asarray(np.int32(0)), x0, x0,
                jnp.asarray(np.int32(8)))
        times = {}
        for flag in (True, False):
            jax.block_until_ready(k.step(*args, with_eigs=flag))
            ts = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                jax.block_until_ready(k.step(*args, with_eigs=flag))
                ts.append(time.perf_counter() - t0)
            times[flag] = statistics.median(ts)
        share = (times[True] - times[False]) / times[True]
        print(f"{n:>5} {1e3 * times[True]:>20.2f} {1e3 * times[False]:>20.2f} {100 * share:>10.1f}%")


if __name__ == "__main__":
    main()
    eigen_cost()
