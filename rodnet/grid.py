"""Equilibria of a scene over a grid of two parameters, by batched Newton solves.

:func:`solve_grid` seeds every grid point from traced branches
(:func:`continuation.batch.seeds_from_branches`: linear interpolation along
each branch and between the branches nearest in the second parameter), gives
the points no branch covers the scene's own start (``scene.start(value)``,
e.g. the exact planar bigon), and solves them all with
:func:`continuation.batch.batch_newton` -- one compiled, ``vmap``-ped Newton
iteration per chunk of points. Values are radians for angles, as on branches.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from continuation.batch import batch_newton, seeds_from_branches

__all__ = ["Grid", "solve_grid"]


@dataclasses.dataclass(frozen=True)
class Grid:
    """Solutions on the grid ``values2 x values`` (rows: ``param2``, columns: ``param``).

    Attributes:
        param, values: the first parameter and its ``(G,)`` grid values.
        param2, values2: the second parameter and its ``(W,)`` grid values.
        u: ``(W, G, n)`` float64 solutions (last iterates where not converged).
        measures: ``{name: (W, G)}`` float64 (NaN where not converged).
        converged, seeded: ``(W, G)`` bool; ``seeded``: started from a branch
            (else from the fallback start).
        residual_norm: ``(W, G)`` float64; iterations: ``(W, G)`` int64.
        seconds: wall time of the batched solve (seeding excluded).
        jacobians: Jacobian evaluations per point.
    """

    param: str
    values: np.ndarray
    param2: str
    values2: np.ndarray
    u: np.ndarray
    measures: dict
    converged: np.ndarray
    seeded: np.ndarray
    residual_norm: np.ndarray
    iterations: np.ndarray
    seconds: float
    jacobians: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.converged.shape


def solve_grid(
    scene,
    param: str,
    values,
    param2: str,
    values2,
    branches: Sequence = (),
    *,
    fallback: Callable[[float, float], np.ndarray] | None = None,
    params: Mapping[str, float] | None = None,
    tol: float = 1e-10,
    max_iter: int = 30,
    chunk: int = 64,
    refresh: str = "broyden",
    passes: int = 3,
) -> Grid:
    """Solve ``scene`` at every point of the grid ``values2 x values``.

    Args:
        scene: a built scene.
        param, values: first parameter and its grid ``(G,)`` (radians for angles).
        param2, values2: second parameter and its grid ``(W,)``.
        branches: traced branches of ``scene`` in ``param``, each at one value of
            ``param2``, to seed from (may be empty).
        fallback: ``fallback(value, value2) -> u0 (n,)`` for points no branch
            covers; default ``scene.start(value)``.
        params: values of the other parameters.
        tol, max_iter, chunk, refresh: as in :func:`continuation.batch.batch_newton`; the
            default ``"broyden"`` needs about half of Newton's Jacobians from
            seeds this close (``benchmarks/batch.py``: ~2x the points per second).
        passes: solves per point at most: a point that did not converge is
            started again from the solution of its nearest converged neighbour
            in the same column (``param`` fixed, continuation in ``param2``), or
            else in the same row, and solved again with the others.
    """
    problem = scene.problem
    values = np.asarray(values, dtype=np.float64)
    values2 = np.asarray(values2, dtype=np.float64)
    W, G, n = len(values2), len(values), problem.n_unknowns
    if branches:
        u0, seeded = seeds_from_branches(list(branches), param, values, param2, values2)
    else:
        u0, seeded = np.full((W, G, n), np.nan), np.zeros((W, G), bool)
    if fallback is None:
        starts = np.stack([np.asarray(scene.start(v)) for v in values])  # (G, n)

        def fallback(v, v2, _starts=starts, _values=values):
            return _starts[int(np.argmin(np.abs(_values - v)))]
    for wi, gi in zip(*np.nonzero(~seeded)):
        u0[wi, gi] = fallback(values[gi], values2[wi])
    flat = {**dict(params or {}), param: np.tile(values, W), param2: np.repeat(values2, G)}
    t0 = time.perf_counter()
    res = batch_newton(problem, u0.reshape(W * G, n), flat, tol=tol, max_iter=max_iter, chunk=chunk, refresh=refresh)
    u = res.u.reshape(W, G, n)
    conv = res.converged.reshape(W, G)
    r = res.residual_norm.reshape(W, G)
    its = res.iterations.reshape(W, G)
    meas = {k: v.reshape(W, G) for k, v in res.measures.items()}
    jacobians = res.jacobians * W * G
    for _ in range(passes - 1):
        retry, starts = [], []
        for wi, gi in zip(*np.nonzero(~conv)):
            col, row = np.nonzero(conv[:, gi])[0], np.nonzero(conv[wi])[0]
            if col.size:
                src = (col[np.argmin(np.abs(col - wi))], gi)
            elif row.size:
                src = (wi, row[np.argmin(np.abs(row - gi))])
            else:
                continue
            retry.append((wi, gi))
            starts.append(u[src])
        if not retry:
            break
        w_i, g_i = (np.array(x) for x in zip(*retry))
        again = batch_newton(problem, np.stack(starts), {**dict(params or {}), param: values[g_i],
                                                          param2: values2[w_i]},
                             tol=tol, max_iter=max_iter, chunk=chunk, refresh=refresh)
        jacobians += again.jacobians * len(retry)
        ok = again.converged
        if not ok.any():
            break
        u[w_i[ok], g_i[ok]] = again.u[ok]
        conv[w_i[ok], g_i[ok]] = True
        r[w_i[ok], g_i[ok]] = again.residual_norm[ok]
        its[w_i, g_i] += again.iterations
        for k in meas:
            meas[k][w_i[ok], g_i[ok]] = again.measures[k][ok]
    seconds = time.perf_counter() - t0
    return Grid(
        param=param, values=values, param2=param2, values2=values2, u=u, measures=meas, converged=conv,
        seeded=seeded, residual_norm=r, iterations=its, seconds=seconds, jacobians=jacobians / (W * G),
    )
