"""Branch switching at a located branch point.

Let ``z0 = (u0, lam0)`` be a branch point on a branch with unit tangent ``t0``,
``F_z = [F_u, F_lam]`` (``n x (n+1)``) its Jacobian. With ``m`` real eigenvalues
of the bordered Jacobian crossing zero there (the multiplicity found by the
detector), ``F_z`` has an ``(m+1)``-dimensional kernel ``N = span{t0, v_1..v_m}``
and an ``m``-dimensional left kernel ``L`` (from the SVD of ``F_z``). A branch
through ``z0`` leaves along ``d = c t0 + sum_j a_j v_j`` where the
Lyapunov-Schmidt reduced equations vanish to leading order:

* **simple branch point** (``m = 1``), the algebraic bifurcation equation
  ``L^T F_zz[d, d] = 0``: with ``d = alpha t0 + beta v`` a quadratic form
  ``[alpha beta] Q [alpha beta]^T = 0`` whose two real null directions are the
  old branch and the new one (transcritical and pitchfork alike);
* **double branch point** (``m = 2``), ``d = v(theta) + mu t0`` with
  ``v(theta) = cos(theta) v_1 + sin(theta) v_2``. Quadratic case:
  ``(1/2) L^T F_zz[v, v] + mu L^T F_zz[t0, v] = 0``. When the quadratic part
  vanishes on the kernel (a symmetry, as in a ring), the cubic reduced
  equations ``C(theta) + mu L^T F_zz[t0, v] = 0`` with
  ``C = L^T (F_zz[v, w2] + (1/6) F_zzz[v, v, v])`` and ``F_z w2 = -(1/2)(I - L L^T) F_zz[v, v]``,
  ``w2`` orthogonal to ``N``, hold at ``lam - lam0 = O(s^2)``. In both cases the
  direction angles solve ``P(theta) x L^T F_zz[t0, v(theta)] = 0`` (2-D cross
  product), found by sampling ``theta`` on ``[0, pi)`` and bisection. Where that
  cross product vanishes identically (isotropic reduced equations, e.g. a ring
  of many cells whose 2-D representation breaks only at high order), every
  ``theta`` solves them: the rounding's roots (at most :data:`ISOTROPIC_FAN`) are
  followed by a fixed fan of :data:`ISOTROPIC_FAN` directions (``info["isotropic"]``).

At a simple point ``F_zz`` comes from central differences of ``F_z`` (computed by the
compiled continuation kernel, so switching compiles nothing); at a double point, where
the reduced equations are delicate (a symmetry makes their quadratic part vanish),
from nested :func:`jax.jvp`.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .branch import Branch
from .kernels import kernels_for
from .newton import newton
from .nullspace import kernel_at
from .problem import ProblemError
from .trace import BranchStart

ISOTROPIC_FAN = 4
"""At a double point whose reduced equations are isotropic (every direction of the kernel plane
solves them), the fixed fan ``theta = j pi / ISOTROPIC_FAN``, ``j = 0 .. ISOTROPIC_FAN - 1``, is
returned after at most this many of the rounding's roots."""

#: relative step of the central differences that give F_zz at a simple branch point
SECOND_DERIVATIVE_STEP = 1e-5

#: relative step in the parameter of the two solutions whose secant is :func:`secant_tangent`
SECANT_STEP = 1e-5

TANGENTS = ("neighbours", "secant")
"""How :func:`switch` recovers the branch's own tangent at a branch point."""

__all__ = ["switch", "branch_directions", "branch_tangent", "secant_tangent", "interpolated_tangent", "kernel",
           "kernel_at", "TANGENTS"]


def _derivatives(kernels, pfixed):
    """Jitted ``F_zz[v, w]`` and ``F_zzz[v, v, v]`` at ``z`` by nested forward JVPs."""
    cache = kernels.problem._kernels.setdefault(("switch", kernels.param), {})
    if not cache:
        def d2(z, p, v, w):
            f = lambda y: kernels._residual(y, p)
            return jax.jvp(lambda y: jax.jvp(f, (y,), (v,))[1], (z,), (w,))[1]

        def d3(z, p, v):
            f = lambda y: kernels._residual(y, p)
            first = lambda y: jax.jvp(f, (y,), (v,))[1]
            second = lambda y: jax.jvp(first, (y,), (v,))[1]
            return jax.jvp(second, (z,), (v,))[1]

        cache["d2"] = jax.jit(d2)
        cache["d3"] = jax.jit(d3)
    return cache["d2"], cache["d3"]


def _roots_on_half_circle(h, period_sign: float, samples: int = 720) -> list[float]:
    """Zeros of a continuous ``h(theta)`` on ``[0, pi)`` with ``h(theta + pi) = period_sign * h(theta)``."""
    thetas = (np.arange(samples) + 0.37) * math.pi / samples
    values = np.array([h(t) for t in thetas])
    ext_t = np.append(thetas, thetas[0] + math.pi)
    ext_v = np.append(values, period_sign * values[0])
    roots = []
    for i in range(samples):
        va, vb = ext_v[i], ext_v[i + 1]
        if va == 0.0:
            roots.append(ext_t[i])
            continue
        if va * vb < 0:
            lo, hi, flo = ext_t[i], ext_t[i + 1], va
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                hm = h(mid) if mid < math.pi else period_sign * h(mid - math.pi)
                if (hm > 0) == (flo > 0):
                    lo, flo = mid, hm
                else:
                    hi = mid
            roots.append(0.5 * (lo + hi) % math.pi)
    return roots


def branch_directions(problem, param: str, z0, t0, params: dict, multiplicity: int = 1):
    """Directions ``d`` (unit, ``(n+1,)``) of the branches through ``z0`` other than ``t0``.

    Returns a list of ``(direction, info)``; each direction stands for a line
    (both ``d`` and ``-d`` leave along the same new branch).
    """
    k = kernels_for(problem, param)
    pfixed = problem.inputs({kk: v for kk, v in params.items() if kk != param})
    zj = jnp.asarray(z0)
    # a simple point: F_z from the compiled step kernel; a double point keeps its own kernel
    # (its isotropic reduced equations are read from rounding, see below, which must not move)
    fz = np.asarray(k.jacobian(zj, pfixed) if int(multiplicity) == 1 else k.jac_z(zj, pfixed))
    n = problem.n_unknowns
    uu, s, vt = np.linalg.svd(fz, full_matrices=True)
    m = int(multiplicity)
    if m < 1 or m > 2:
        raise ProblemError(f"branch switching supports kernels of dimension 1 or 2, got multiplicity {m}")
    null = vt[n - m:].T  # (n+1, m+1): m small singular values plus the extra dimension
    left = uu[:, n - m:]  # (n, m)
    d2, d3 = _derivatives(k, pfixed)
    t0 = np.asarray(t0, dtype=np.float64)
    t0 = null @ (null.T @ t0)
    t0 /= np.linalg.norm(t0)
    # orthonormal complement of t0 inside the kernel
    q, _ = np.linalg.qr(np.column_stack([t0, null]))
    basis = q[:, 1 : m + 1]
    D2 = lambda v, w: np.asarray(d2(zj, pfixed, jnp.asarray(v), jnp.asarray(w)))
    info_common = {"singular_values": [float(x) for x in s[-(m + 1):]], "multiplicity": m}

    if m == 1:
        v = basis[:, 0]
        # F_zz[., w] by central differences of F_z along w (the step kernel's F_z: nothing to
        # compile; error ~ eps^2 |F_zzzz| + 1e-16 |F_z| / eps ~ 1e-11 of the form's scale)
        z0f = np.asarray(z0, dtype=np.float64)
        eps = SECOND_DERIVATIVE_STEP * max(1.0, float(np.max(np.abs(z0f))))

        def along(w):
            return (np.asarray(k.jacobian(z0f + eps * w, pfixed)) - np.asarray(k.jacobian(z0f - eps * w, pfixed))) / (2 * eps)

        d_t0, d_v = along(t0), along(v)
        c11 = float(left[:, 0] @ (d_t0 @ t0))
        c12 = float(left[:, 0] @ (0.5 * (d_t0 @ v + d_v @ t0)))
        c22 = float(left[:, 0] @ (d_v @ v))
        qf = np.array([[c11, c12], [c12, c22]])
        scale = max(abs(c11), abs(c12), abs(c22))
        if scale == 0.0:
            raise ProblemError("the bifurcation equation is degenerate (all second derivatives vanish)")
        evals, evecs = np.linalg.eigh(qf)
        if evals[0] * evals[1] > 0 and min(abs(evals)) > 1e-8 * scale:
            raise ProblemError("the bifurcation equation has no real root: the point is isolated, no branch crosses here")
        if min(abs(evals)) <= 1e-8 * scale:
            # one null direction of the form is degenerate: it is the eigenvector of the zero eigenvalue
            cands = [evecs[:, int(np.argmin(abs(evals)))]]
        else:
            r = math.sqrt(-evals[0] / evals[1])
            cands = [evecs @ np.array([1.0, r]), evecs @ np.array([1.0, -r])]
        # the new branch is the root farthest from the old tangent (alpha, beta) = (1, 0)
        best = max(cands, key=lambda ab: abs(ab[1]) / np.linalg.norm(ab))
        d = best[0] * t0 + best[1] * v
        # d and -d leave along the same branch; which half is traced first is fixed by the
        # kernel vector, not by rounding in the form (at a pitchfork c11 = c22 = 0 up to it)
        d = d / np.linalg.norm(d) * (1.0 if best[1] >= 0 else -1.0)
        return [(d, {**info_common, "abe": [c11, c12, c22]})]

    # m == 2: directions in the plane of v1, v2 (plus a parameter drift along t0)
    v1, v2 = basis[:, 0], basis[:, 1]
    vth = lambda th: math.cos(th) * v1 + math.sin(th) * v2
    coupling = lambda v: left.T @ D2(t0, v)
    quad = lambda v: 0.5 * (left.T @ D2(v, v))
    probe = np.linspace(0.1, math.pi - 0.1, 7)
    half_d2 = [0.5 * D2(vth(t), vth(t)) for t in probe]  # (1/2) F_zz[v, v] at the probes
    qmax = max(np.linalg.norm(left.T @ f2) for f2 in half_d2)
    bmax = max(np.linalg.norm(coupling(vth(t))) for t in probe)
    if bmax == 0.0:
        raise ProblemError("the parameter does not unfold this branch point (L^T F_zz[t0, v] vanishes)")
    # The quadratic part "vanishes on the kernel" when its projection L^T F_zz[v, v] is tiny
    # against F_zz[v, v] itself: a symmetry zeroes it exactly, and what is left is the error of
    # L and v (~1e-7 relative); without a symmetry the two are of one size. Measured against the
    # unfolding L^T F_zz[t0, v] instead (as before) the test depends on how much of the unit
    # tangent t0 lies along the parameter: at the 15-ring's 1+ the unfolding is 4e-5, the
    # projection 1.2e-9 and F_zz[v, v] 1.8e-3, and the point was taken for an asymmetric one.
    qfull = max(np.linalg.norm(f2) for f2 in half_d2)
    symmetric = qmax <= 1e-4 * qfull
    if symmetric:
        # w2 = -pinv(F_z) (I - L L^T) (1/2) F_zz[v, v], orthogonal to the kernel
        r = n - m
        pinv = vt[:r].T @ np.diag(1.0 / s[:r]) @ uu[:, :r].T

        def cubic(v):
            f2 = D2(v, v)
            f2 = f2 - left @ (left.T @ f2)
            w2 = -0.5 * (pinv @ f2)
            f3 = np.asarray(d3(zj, pfixed, jnp.asarray(v)))
            return left.T @ (D2(v, w2) + f3 / 6.0)

        # C is a cubic form in (cos, sin): fit its 4 coefficients per component once
        fit_t = np.linspace(0.05, math.pi - 0.05, 8)
        basis_fn = lambda th: np.array([math.cos(th) ** 3, math.cos(th) ** 2 * math.sin(th),
                                        math.cos(th) * math.sin(th) ** 2, math.sin(th) ** 3])
        a_mat = np.array([basis_fn(t) for t in fit_t])
        vals = np.array([cubic(vth(t)) for t in fit_t])
        coef, *_ = np.linalg.lstsq(a_mat, vals, rcond=None)
        part = lambda th: basis_fn(th) @ coef
        sign = 1.0  # cubic x linear: h(theta + pi) = h(theta)
    else:
        # quadratic form: fit its 3 coefficients per component
        basis_fn = lambda th: np.array([math.cos(th) ** 2, math.cos(th) * math.sin(th), math.sin(th) ** 2])
        fit_t = np.linspace(0.05, math.pi - 0.05, 6)
        coef, *_ = np.linalg.lstsq(np.array([basis_fn(t) for t in fit_t]),
                                   np.array([quad(vth(t)) for t in fit_t]), rcond=None)
        part = lambda th: basis_fn(th) @ coef
        sign = -1.0  # quadratic x linear: h(theta + pi) = -h(theta)
    bmat = np.column_stack([coupling(v1), coupling(v2)])  # linear in (cos, sin)
    def cross(th):  # 2-D cross product P(theta) x B v(theta)
        a, b = part(th), bmat @ np.array([math.cos(th), math.sin(th)])
        return float(a[0] * b[1] - a[1] * b[0])
    # Isotropic reduced equations: P(theta) parallel to B v(theta) for every theta, so the cross
    # product is rounding everywhere (3e-10 of its scale at the 15-ring's 1+ and 3+, where D15's
    # 2-D representation breaks only at order 14) and every direction of the kernel plane solves
    # them (a circle of branches: the continuous family the folded states form). Its sign changes
    # are then noise -- 4 at 1+, none at 3+, where the cascade stopped. Any direction will do, but
    # not every one is as easy for the plain corrector next to a continuous family (at 1+ the first
    # two of the fan fail to start, and the third's folded trace was far slower than before), so
    # the noise's roots, at most ISOTROPIC_FAN of them, are kept first and a fixed fan follows.
    grid = np.linspace(0.0, math.pi, 91)[:-1]
    scale = max(float(np.linalg.norm(part(t)) * np.linalg.norm(bmat @ np.array([math.cos(t), math.sin(t)])))
                for t in grid)
    isotropic = scale > 0.0 and max(abs(cross(t)) for t in grid) <= 1e-6 * scale
    thetas = _roots_on_half_circle(cross, sign)
    if isotropic:
        thetas = thetas[:ISOTROPIC_FAN] + [j * math.pi / ISOTROPIC_FAN for j in range(ISOTROPIC_FAN)]
    info_common["isotropic"] = isotropic
    out = []
    for th in thetas:
        bv = bmat @ np.array([math.cos(th), math.sin(th)])
        mu = -float(part(th) @ bv) / float(bv @ bv)
        d = vth(th) + (0.0 if symmetric else mu) * t0
        d /= np.linalg.norm(d)
        out.append((d, {**info_common, "theta": th, "mu": mu, "reduced": "cubic" if symmetric else "quadratic"}))
    return out


def switch(branch: Branch, label: str, *, problem=None, tangent: str = "neighbours",
           offset: float = 0.0) -> list[BranchStart]:
    """Start points of the branches that cross ``branch`` at its branch point ``label``.

    At a located branch point the kernel of ``F_z`` has dimension ``m + 1`` and the
    tangent stored with the point is *some* vector of it, not necessarily the branch's; the
    switch first recovers the branch's own tangent ``t0`` (``tangent``), then
    :func:`branch_directions` solves the reduced equations on the kernel around it.

    Args:
        branch: a traced branch (with ``branch.problem`` set, or pass ``problem``).
        label: label of a ``bp`` special point, e.g. ``"B1"``.
        tangent: how ``t0`` is recovered (:data:`TANGENTS`): ``"neighbours"``,
            :func:`branch_tangent` (the stored tangent where it agrees with the nearest
            regular rows, else their mean; nothing is solved), or ``"secant"``,
            :func:`secant_tangent` (the central secant of two solutions a relative
            ``1e-5`` either side in the parameter, ``O(delta^2)``; where a solve fails
            or the branch folds there, :func:`interpolated_tangent`).
        offset: with ``offset > 0`` each start lies that far along its direction,
            ``z = z0 + offset d`` (``on_branch=False``: :func:`continuation.trace` corrects
            it onto the new branch on the hyperplane normal to ``d``). On a pitchfork the new
            branch has ``lam - lam0 = O(s^2)``: its first steps from ``z0`` itself can see the
            parameter component of the tangent change sign at noise level and locate
            spurious folds at the junction.

    Returns:
        One :class:`BranchStart` per new branch direction (``info``: the reduced-equation
        solution, ``"tangent"``: the way ``t0`` was found, ``"offset"``);
        ``start.reversed()`` leaves along the other half. Trace each with
        :func:`continuation.trace` (or both halves at once with :func:`continuation.trace_both`).
    """
    problem = problem or branch.problem
    if problem is None:
        raise ProblemError("switch needs the problem of the branch (pass problem=...)")
    if tangent not in TANGENTS:
        raise ProblemError(f"unknown tangent {tangent!r}; choose one of {', '.join(TANGENTS)}")
    sp = branch.find(label)
    if sp.kind != "bp":
        raise ProblemError(f"{label} is a {sp.kind} point, not a branch point; switching needs kind 'bp'")
    pt = branch.point(sp.index)
    z0 = np.concatenate([pt.u, [pt.params[branch.param]]])
    how = tangent
    if tangent == "secant":
        t0 = secant_tangent(problem, branch, sp.index)
        if t0 is None:
            t0, how = interpolated_tangent(branch, sp.index), "interpolated"
    else:
        t0 = branch_tangent(branch, sp.index)
    dirs = branch_directions(problem, branch.param, z0, t0, dict(pt.params), sp.multiplicity)
    return [
        BranchStart(z=z0 if offset == 0.0 else z0 + offset * d, direction=d, param=branch.param,
                    params=dict(pt.params), parent=branch.name, parent_point=sp.index, label=label,
                    on_branch=offset == 0.0, info={**info, "tangent": how, "offset": offset})
        for d, info in dirs
    ]


def branch_tangent(branch: Branch, index: int, agree: float = 0.99) -> np.ndarray:
    """The branch's own unit tangent ``(n+1,)`` at row ``index`` (a located special point).

    At a branch point the kernel of ``F_z`` has dimension ``m + 1`` and the tangent the
    corrector computed there is *some* vector of it, not necessarily the branch's
    (on the 15-ring's double point 1+ it was 69 deg off); switching away from it can
    send the "new" branch back along the old one. The stored tangent is kept when it
    agrees (``|cos| >= agree``) with the mean of the tangents at the nearest regular
    rows before and after (oriented alike) -- it is then exact where a symmetry holds
    it on the old branch, while the mean is ``O(ds^2)`` off, enough to spoil a
    symmetric pitchfork's first steps -- and replaced by that mean otherwise.
    """
    special_rows = {s.index for s in branch.special if s.kind != "end"}
    own = np.asarray(branch.point(index).tangent, dtype=np.float64)
    picked = []
    for rows in (range(index - 1, -1, -1), range(index + 1, len(branch))):
        j = next((r for r in rows if r not in special_rows), None)
        if j is not None:
            picked.append(np.asarray(branch.point(j).tangent, dtype=np.float64))
    if not picked:
        return own
    ref = picked[0]
    t = sum(v if float(v @ ref) >= 0 else -v for v in picked)
    norm = float(np.linalg.norm(t))
    if norm == 0.0:
        return own
    t = t / norm
    own_norm = float(np.linalg.norm(own))
    if own_norm > 0 and abs(float(own @ t)) / own_norm >= agree:
        return own
    return t


def interpolated_tangent(branch: Branch, index: int) -> np.ndarray:
    """The branch's unit tangent ``(n+1,)`` at row ``index`` interpolated from the rows beside it.

    ``t_i ~ (d_+ t_- + d_- t_+) / (d_- + d_+)`` with ``d_-+`` the distances in
    ``(u, lam)`` from row ``index`` to its neighbours: second order in the step also
    when row ``index`` (a located special point) is not half-way between them. The
    stored tangent when row ``index`` has no neighbour on one side.
    """
    def z(j):
        pt = branch.point(j)
        return np.concatenate([pt.u, [pt.params[branch.param]]])

    i = index
    if i - 1 < 0 or i + 1 >= len(branch):
        t = np.asarray(branch.point(i).tangent)
    else:
        dm, dp = np.linalg.norm(z(i) - z(i - 1)), np.linalg.norm(z(i + 1) - z(i))
        t = (dp * np.asarray(branch.point(i - 1).tangent) + dm * np.asarray(branch.point(i + 1).tangent)) / (dm + dp)
    return t / np.linalg.norm(t)


def secant_tangent(problem, branch: Branch, index: int, delta: float = SECANT_STEP) -> np.ndarray | None:
    """The branch's unit tangent ``(n+1,)`` at row ``index`` from two solutions at
    ``lam -+ delta * max(1, |lam|)``.

    Newton at fixed ``lam`` from row ``index`` lands on the same branch (``F_u`` is regular a
    distance ``delta`` from the branch point); the central secant is the tangent to
    ``O(delta^2)``, oriented like :func:`interpolated_tangent`. ``None`` if a solve fails or
    the branch turns in ``lam`` there (a fold).
    """
    pt = branch.point(index)
    lam = float(pt.params[branch.param])
    h = delta * max(1.0, abs(lam))
    zs = []
    for v in (lam - h, lam + h):
        r = newton(problem, np.asarray(pt.u), problem.param_values({**pt.params, branch.param: v}), tol=1e-13,
                   max_iter=20)
        if not bool(r.converged):
            return None
        zs.append(np.concatenate([np.asarray(r.u), [v]]))
    t = zs[1] - zs[0]
    if not np.all(np.isfinite(t)) or np.linalg.norm(t[:-1]) > 1e3 * abs(t[-1]):
        return None
    t /= np.linalg.norm(t)
    return t if t @ interpolated_tangent(branch, index) >= 0 else -t


def kernel(branch: Branch, label: str, *, problem=None) -> np.ndarray:
    """Kernel directions of ``F_z`` at the branch point ``label`` other than the branch tangent.

    Returns ``(n+1, m)`` orthonormal columns, ``m`` the multiplicity; they span
    the bifurcating directions (a problem uses them to classify a branch point
    by the symmetry of its mode).
    """
    problem = problem or branch.problem
    if problem is None:
        raise ProblemError("kernel needs the problem of the branch (pass problem=...)")
    sp = branch.find(label)
    pt = branch.point(sp.index)
    pfixed = problem.inputs({kk: v for kk, v in pt.params.items() if kk != branch.param})
    z0 = np.concatenate([pt.u, [pt.params[branch.param]]])
    return kernel_at(problem, branch.param, z0, branch_tangent(branch, sp.index), pfixed, sp.multiplicity)
