"""Many Newton solves at once: one compiled, batched iteration for ``B`` problems of one structure.

:func:`batch_newton` solves ``F(u_b, p_b) = 0`` for ``b = 0..B-1`` (every
parameter may differ per solve) in ``chunk`` lanes of a jitted loop over
``vmap``-ped residuals, Jacobians and LU factorisations. The loop runs a few
iterations while any lane is active (``max|F| > tol``, finite, iterations
left); then the finished lanes are refilled with solves not yet started, so a
slow or failing solve holds one lane and never a whole batch. New parameter
values, starts or a new ``tol`` reuse the compiled code (one compilation per
problem and chunk size).

The Jacobians of the lanes are refreshed together:

* ``refresh="always"`` -- Newton's method: a new Jacobian every iteration (the
  iterates of :func:`continuation.newton`, solve by solve);
* ``refresh="lazy"`` -- the chord method with restarts: the LU of the last
  Jacobian is reused while every active solve's ``max|F|`` falls at least by the
  factor ``contraction`` per iteration, and refactored for every lane when
  one does not. A Jacobian costs many residuals for a shooting problem
  (one integration with ``n_state + 1`` tangents per segment), so good starts
  converge in fewer Jacobians;
* ``refresh="broyden"`` -- one Jacobian per lane at the start of each compiled
  call, then Broyden's ("good") rank-one updates of its inverse,
  ``H <- H + (s - H y) s^T H / (s^T H y)`` with ``s`` the step and ``y`` the change
  of ``F``: superlinear convergence for one Jacobian. The first step of a
  call is Newton's; after it, a lane whose ``max|F|`` does not fall by
  ``contraction`` waits (a rise is undone) for a fresh Jacobian at the next call.

:func:`seeds_from_branches` makes starts for a grid of two parameters from
branches traced in the first at fixed values of the second (linear
interpolation along and between branches).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import lu_factor, lu_solve

from .branch import Branch
from .problem import Problem, ProblemError

__all__ = ["BatchResult", "batch_newton", "seeds_from_branches"]

REFRESH = ("always", "lazy", "broyden")


@dataclasses.dataclass(frozen=True)
class BatchResult:
    """Result of :func:`batch_newton` (host arrays, one row per solve).

    Attributes:
        u: ``(B, n)`` float64, the last iterates.
        residual_norm: ``(B,)`` float64, ``max|F(u_b, p_b)|``.
        iterations: ``(B,)`` int64, Newton updates taken by each solve.
        converged: ``(B,)`` bool, ``residual_norm <= tol``.
        measures: ``{name: (B,)}`` float64, the problem's measures at ``u`` (NaN
            where a solve did not converge).
        jacobians: Jacobian evaluations per solve: every lane's, empty and
            finished lanes included (a refresh evaluates all of a call's lanes),
            divided by ``B``.
    """

    u: np.ndarray
    residual_norm: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    measures: dict
    jacobians: float

    def __len__(self) -> int:
        return int(self.u.shape[0])


def _batched_loop(problem: Problem, u0, pb, data, budget, tol, inner, contraction):
    """The jitted body: at most ``inner`` iterations of ``C`` lanes.

    ``u0 (C, n)``, ``pb {name: (C,)}``, ``data`` unbatched, ``budget (C,)`` int32:
    iterations a lane may still take (0: an empty lane). Returns
    ``(u, max|F|, iterations taken, Jacobian refreshes)``.
    """

    def params(p_one):
        return {**data, **p_one}

    res = jax.vmap(lambda u, q: problem.residual(u, params(q)))
    jac = jax.vmap(lambda u, q: problem.jac_u(u, params(q)))
    factor = jax.vmap(lu_factor)
    solve = jax.vmap(lambda lu, piv, f: lu_solve((lu, piv), f))

    def norm(f):
        return jnp.max(jnp.abs(f), axis=1)

    def active_of(r, its):
        return (r > tol) & jnp.isfinite(r) & (its < budget)

    def cond(state):
        u, f, r, r_prev, k, its, lu, piv, stale, n_jac = state
        return jnp.any(active_of(r, its)) & (k < inner)

    def body(state):
        u, f, r, r_prev, k, its, lu, piv, stale, n_jac = state
        active = active_of(r, its)
        refresh = stale | jnp.any(active & (r > contraction * r_prev))
        lu, piv = jax.lax.cond(refresh, lambda _: factor(jac(u, pb)), lambda _: (lu, piv), None)
        du = solve(lu, piv, f)
        step_ok = active & jnp.all(jnp.isfinite(du), axis=1)
        u = jnp.where(step_ok[:, None], u - du, u)
        f_new = res(u, pb)
        # a singular Jacobian (non-finite update) ends the lane: max|F| becomes inf
        r_new = jnp.where(step_ok, norm(f_new), jnp.where(active, jnp.inf, r))
        f = jnp.where(step_ok[:, None], f_new, f)
        r_prev = jnp.where(active, r, r_prev)
        return (u, f, r_new, r_prev, k + 1, its + active.astype(its.dtype), lu, piv, jnp.asarray(False),
                n_jac + refresh.astype(n_jac.dtype))

    c, n = u0.shape
    f0 = res(u0, pb)
    eye = jnp.broadcast_to(jnp.eye(n), (c, n, n))
    piv0 = jnp.broadcast_to(jnp.arange(n, dtype=jnp.int32), (c, n))
    init = (u0, f0, norm(f0), jnp.full((c,), jnp.inf), jnp.asarray(0), jnp.zeros((c,), jnp.int32), eye, piv0,
            jnp.asarray(True), jnp.asarray(0))
    u, _, r, _, _, its, _, _, _, n_jac = jax.lax.while_loop(cond, body, init)
    return u, r, its, n_jac


BROYDEN_MEMORY = 8
"""Broyden updates kept per lane and call (the most iterations of a ``"broyden"`` call)."""


def _broyden_loop(problem: Problem, u0, pb, data, budget, tol, inner, contraction):
    """Like :func:`_batched_loop`, with one Jacobian at the start and Broyden updates of its inverse.

    The inverse is never formed (an explicit inverse of a batch costs tens of LUs
    on CPU): ``H_k = H_0 + sum_j a_j b_j^T`` with ``H_0`` applied through the LU
    of the Jacobian, and the pairs ``(a_j, b_j)`` kept in ``(C, BROYDEN_MEMORY, n)`` arrays.
    """

    def params(p_one):
        return {**data, **p_one}

    res = jax.vmap(lambda u, q: problem.residual(u, params(q)))
    jac = jax.vmap(lambda u, q: problem.jac_u(u, params(q)))
    solve = jax.vmap(lambda lu, piv, x: lu_solve((lu, piv), x))
    solve_t = jax.vmap(lambda lu, piv, x: lu_solve((lu, piv), x, trans=1))
    c, n = u0.shape
    m = BROYDEN_MEMORY

    def apply(lu, piv, A, Bm, x):  # H x = H0 x + sum_j a_j (b_j . x)
        return solve(lu, piv, x) + jnp.einsum("bjn,bj->bn", A, jnp.einsum("bjn,bn->bj", Bm, x))

    def apply_t(lu, piv, A, Bm, x):  # H^T x = H0^T x + sum_j b_j (a_j . x)
        return solve_t(lu, piv, x) + jnp.einsum("bjn,bj->bn", Bm, jnp.einsum("bjn,bn->bj", A, x))

    def norm(f):
        return jnp.max(jnp.abs(f), axis=1)

    def active_of(r, its, waiting):
        return (r > tol) & jnp.isfinite(r) & (its < budget) & ~waiting

    def cond(state):
        k, its, waiting, r = state[4], state[5], state[6], state[2]
        return jnp.any(active_of(r, its, waiting)) & (k < jnp.minimum(inner, m))

    def body(state):
        u, f, r, (lu, piv, A, Bm), k, its, waiting = state
        active = active_of(r, its, waiting)
        s_ = -apply(lu, piv, A, Bm, f)
        ok = active & jnp.all(jnp.isfinite(s_), axis=1)
        u_try = jnp.where(ok[:, None], u + s_, u)
        f_try = res(u_try, pb)
        r_try = norm(f_try)
        # a Broyden step that does not decrease max|F| is undone, and the lane waits for a new
        # Jacobian; the first step of a call is Newton's own (H = F_u^-1), taken as Newton would
        rose = ok & ~(r_try < r) & (k > 0)
        take = ok & ~rose
        hy = apply(lu, piv, A, Bm, f_try - f)
        bk = apply_t(lu, piv, A, Bm, s_)
        denom = jnp.sum(bk * (f_try - f), axis=1)
        upd = take & (jnp.abs(denom) > 1e-300) & jnp.isfinite(denom)
        slot = (jnp.arange(m)[None, :] == k).astype(u.dtype) * upd[:, None]  # (c, m): update k of this call
        ak = (s_ - hy) / jnp.where(upd, denom, 1.0)[:, None]
        A = A + slot[:, :, None] * ak[:, None, :]
        Bm = Bm + slot[:, :, None] * bk[:, None, :]
        u = jnp.where(take[:, None], u_try, u)
        f = jnp.where(take[:, None], f_try, f)
        slow = take & (r_try > contraction * r) & (k > 0)
        r = jnp.where(take, r_try, jnp.where(active & ~ok, jnp.inf, r))
        waiting = waiting | rose | slow
        # attempts count towards the budget, so a lane cannot stall forever
        return u, f, r, (lu, piv, A, Bm), k + 1, its + ok.astype(its.dtype), waiting

    f0 = res(u0, pb)
    lu, piv = jax.vmap(lu_factor)(jac(u0, pb))
    zeros = jnp.zeros((c, m, n))
    init = (u0, f0, norm(f0), (lu, piv, zeros, zeros), jnp.asarray(0), jnp.zeros((c,), jnp.int32),
            jnp.zeros((c,), bool))
    u, _, r, _, _, its, _ = jax.lax.while_loop(cond, body, init)
    return u, r, its, jnp.asarray(1)


def _kernels(problem: Problem, param_names: tuple[str, ...]):
    key = ("batch_newton", param_names)
    kernels = problem._kernels.get(key)
    if kernels is None:
        loop = jax.jit(lambda *a: _batched_loop(problem, *a))
        broyden = jax.jit(lambda *a: _broyden_loop(problem, *a))
        measures = jax.jit(lambda u, pb, data: jax.vmap(
            lambda v, q: problem.eval_measures(v, {**data, **q}))(u, pb))
        kernels = problem._kernels[key] = (loop, broyden, measures)
    return kernels


def batch_newton(
    problem: Problem,
    u0,
    params: Mapping[str, float | Sequence[float] | np.ndarray] | None = None,
    *,
    tol: float = 1e-10,
    max_iter: int = 30,
    chunk: int = 16,
    refresh: str = "always",
    contraction: float = 0.25,
    inner: int | None = None,
) -> BatchResult:
    """Solve ``F(u_b, p_b) = 0`` for every row ``b`` of ``u0``.

    The solves run in ``chunk`` lanes of one compiled, ``vmap``-ped iteration.
    Every ``inner`` iterations control returns to Python, which takes out the
    lanes that are done (converged, failed or out of iterations) and fills them
    with solves not yet started, so a slow or failing solve holds one lane,
    not a whole chunk.

    Args:
        problem: the :class:`Problem`.
        u0: starts, ``(B, n)`` float64.
        params: parameter values overriding ``problem.params``; each a scalar
            (the same for every solve) or a ``(B,)`` array (one per solve).
        tol: convergence threshold on ``max|F|`` of each solve.
        max_iter: iteration limit of each solve (Newton updates).
        chunk: lanes (solves per compiled call); one compilation per chunk size.
            Small chunks keep the per-lane work in cache (for the shooting
            Jacobians of rodnet 4-16 lanes run fastest per point).
        refresh: ``"always"`` (Newton), ``"lazy"`` (reuse the LU while each
            active solve's ``max|F|`` shrinks by ``contraction`` per iteration) or
            ``"broyden"`` (one Jacobian per call, Broyden updates); see the module
            docstring. A call always starts with a new Jacobian.
        contraction: in ``(0, 1)``, the least reduction of ``max|F|`` per
            iteration without a new Jacobian (``"lazy"``, ``"broyden"``).
        inner: iterations per compiled call before finished lanes are refilled
            (default 1 for ``"always"``: no lane waits for another; 4 for ``"lazy"``
            and 8 for ``"broyden"``, whose reused LUs and inverses live within one call).

    Returns:
        A :class:`BatchResult` with one row per solve.
    """
    u0 = np.asarray(u0, dtype=np.float64)
    if u0.ndim != 2 or u0.shape[1] != problem.n_unknowns:
        raise ProblemError(f"u0 must have shape (B, {problem.n_unknowns}), got {u0.shape}")
    if refresh not in REFRESH:
        raise ProblemError(f"refresh must be one of {', '.join(REFRESH)}, got {refresh!r}")
    if not 0 < float(contraction) < 1:
        raise ProblemError(f"contraction must lie in (0, 1), got {contraction!r}")
    for name, v in (("chunk", chunk), ("max_iter", max_iter), ("inner", 1 if inner is None else inner)):
        if not (isinstance(v, int) and v >= 1):
            raise ProblemError(f"{name} must be a positive integer, got {v!r}")
    B = u0.shape[0]
    names = tuple(problem.params)
    unknown = set(params or {}) - set(names)
    if unknown:
        raise ProblemError(f"unknown parameter(s) {sorted(unknown)}; this problem has {', '.join(names)}")
    columns = {}
    for name in names:
        v = np.asarray((params or {}).get(name, problem.params[name]), dtype=np.float64)
        if v.ndim == 0:
            v = np.full(B, float(v))
        if v.shape != (B,):
            raise ProblemError(f"parameter {name!r} must be a scalar or have shape ({B},), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ProblemError(f"parameter {name!r} has non-finite values")
        columns[name] = v
    data = {k: v for k, v in problem.inputs({}).items() if k not in names}
    newton_loop, broyden_loop, measure = _kernels(problem, names)
    loop = broyden_loop if refresh == "broyden" else newton_loop
    inner = inner if inner is not None else {"always": 1, "lazy": 4, "broyden": 8}[refresh]
    c = int(chunk)  # never fewer lanes than asked: one compiled shape serves every B
    args = (jnp.asarray(np.float64(tol)), jnp.asarray(np.int32(inner)),
            jnp.asarray(np.float64(0.0 if refresh == "always" else contraction)))

    u = u0.copy()
    r = np.full(B, np.inf)
    its = np.zeros(B, np.int64)
    done = np.zeros(B, bool)
    if B == 0:
        return BatchResult(u=u0.copy(), residual_norm=np.zeros(0), iterations=np.zeros(0, np.int64),
                           converged=np.zeros(0, bool), measures={k: np.zeros(0) for k in problem.measures},
                           jacobians=0.0)
    lanes = np.full(c, -1)  # the solve in each lane, -1 for an empty lane
    pending = list(range(B))[::-1]
    n_jac = 0
    while True:
        for j in range(c):
            if lanes[j] < 0 and pending:
                lanes[j] = pending.pop()
        if np.all(lanes < 0):
            break
        idx = np.where(lanes < 0, lanes[lanes >= 0][0], lanes)  # empty lanes copy a live one, with no budget
        budget = np.where(lanes < 0, 0, max_iter - its[idx]).astype(np.int32)
        pb = {k: jnp.asarray(v[idx]) for k, v in columns.items()}
        u_new, r_new, its_new, nj = loop(jnp.asarray(u[idx]), pb, data, jnp.asarray(budget), *args)
        u_new, r_new, its_new = np.asarray(u_new), np.asarray(r_new), np.asarray(its_new)
        n_jac += int(nj) * c
        for j in np.nonzero(lanes >= 0)[0]:
            i = lanes[j]
            u[i], r[i] = u_new[j], r_new[j]
            its[i] += int(its_new[j])
            if not (r[i] > tol and np.isfinite(r[i]) and its[i] < max_iter):
                done[i] = True
                lanes[j] = -1
    converged = r <= tol
    measures = {k: np.full(B, np.nan) for k in problem.measures}
    for start in range(0, B, c):
        idx = np.arange(start, start + c).clip(max=max(B - 1, 0))
        m = measure(jnp.asarray(u[idx]), {k: jnp.asarray(v[idx]) for k, v in columns.items()}, data)
        for k, v in m.items():
            measures[k][start:start + c] = np.asarray(v)[: min(c, B - start)]
    for k in measures:
        measures[k][~converged] = np.nan
    return BatchResult(u=u, residual_norm=r, iterations=its, converged=converged, measures=measures,
                       jacobians=n_jac / max(B, 1))


def _interp_along(branch: Branch, param: str, values: np.ndarray):
    """``u`` of ``branch`` linearly interpolated at ``values`` of ``param``; NaN outside its range.

    Uses the longest run of the branch over which ``param`` is monotone (a
    branch with a fold is read on one side of it).
    """
    lam = branch.params[param]
    u = branch.u
    out = np.full((len(values), branch.n_unknowns), np.nan)
    if len(lam) < 2:
        return out
    d = np.sign(np.diff(lam))
    best, run_start = (0, 1), 0
    for i in range(1, len(d) + 1):
        if i == len(d) or d[i] != d[run_start] or d[i] == 0:
            if i + 1 - run_start > best[1] - best[0]:
                best = (run_start, i + 1)
            run_start = i
    lo, hi = best
    lam, u = lam[lo:hi], u[lo:hi]
    if lam[0] > lam[-1]:
        lam, u = lam[::-1], u[::-1]
    inside = (values >= lam[0]) & (values <= lam[-1])
    j = np.clip(np.searchsorted(lam, values[inside]), 1, len(lam) - 1)
    w = (values[inside] - lam[j - 1]) / (lam[j] - lam[j - 1])
    out[inside] = u[j - 1] + w[:, None] * (u[j] - u[j - 1])
    return out


def seeds_from_branches(branches: Sequence[Branch], param: str, values, by: str, by_values):
    """Starts for a grid ``by_values x values`` from branches traced in ``param`` at fixed ``by``.

    Each branch is interpolated linearly in ``param`` (on its longest monotone
    run); between the two branches nearest in ``by`` below and above a grid
    row that both cover a grid value, linearly in ``by``; with one side only,
    that branch's values.

    Args:
        branches: branches continued in ``param``, each at one value of ``by``.
        values: ``(G,)`` grid values of ``param``.
        by: the second parameter.
        by_values: ``(W,)`` grid values of ``by``.

    Returns:
        ``(u0 (W, G, n), seeded (W, G) bool)``; rows without a covering branch
        are NaN (``seeded`` false) -- give them a start of their own.
    """
    values = np.asarray(values, dtype=np.float64)
    by_values = np.asarray(by_values, dtype=np.float64)
    if not branches:
        raise ProblemError("seeds_from_branches needs at least one branch")
    n = branches[0].n_unknowns
    at = []
    for br in branches:
        if br.param != param:
            raise ProblemError(f"branch {br.name!r} is continued in {br.param!r}, not {param!r}")
        if br.n_unknowns != n:
            raise ProblemError(f"branch {br.name!r} has {br.n_unknowns} unknowns, the first has {n}")
        b = br.params[by]
        if len(b) == 0 or np.ptp(b) > 1e-12 * max(1.0, abs(b[0])):
            raise ProblemError(f"branch {br.name!r} does not lie at one value of {by!r}")
        at.append(float(b[0]))
    order = np.argsort(at)
    at = np.asarray(at)[order]
    table = np.stack([_interp_along(branches[i], param, values) for i in order])  # (K, G, n)
    covered = np.all(np.isfinite(table), axis=2)  # (K, G)
    u0 = np.full((len(by_values), len(values), n), np.nan)
    for wi, w in enumerate(by_values):
        for gi in range(len(values)):
            ks = np.nonzero(covered[:, gi])[0]
            if ks.size == 0:
                continue
            below, above = ks[at[ks] <= w], ks[at[ks] >= w]
            if below.size and above.size:
                k0, k1 = below[-1], above[0]
                t = 0.0 if at[k1] == at[k0] else (w - at[k0]) / (at[k1] - at[k0])
                u0[wi, gi] = (1 - t) * table[k0, gi] + t * table[k1, gi]
            else:
                u0[wi, gi] = table[(below[-1] if below.size else above[0]), gi]
    return u0, np.all(np.isfinite(u0), axis=2)
