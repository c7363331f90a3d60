"""Two-parameter continuation of folds and of symmetry-generic branch points.

Minimally augmented systems (Govaerts): with fixed vectors ``b, c`` (the left
and right null vectors of ``F_u`` at the start), the bordered matrix

    M(u, lam) = [[F_u, b], [c^T, 0]],     M [v; g] = e_{n+1},     M^T [w; h] = e_{n+1}

is nonsingular near the singular point and ``g(u, lam) = 0`` exactly when
``F_u`` is singular. Its derivative needs no second bordered solve:
``dg = -w^T (dF_u) v`` with ``v, w`` held fixed; since second derivatives are
symmetric, ``g_u = -w^T dJ_v`` with ``dJ_v = d/de F_u(u + e v)``, one forward-mode
derivative of the (structured) Jacobian -- no reverse pass through the
integrator, which keeps compilation light.

* **fold** of ``F(u, lam; eta) = 0``: unknowns ``(u, lam)``, equations
  ``F = 0, g = 0``; continued in ``eta``.
* **pitchfork** (a branch point that a symmetry makes generic): on the
  symmetric branch ``F_u`` is singular too, but ``[F; g]`` has a singular
  Jacobian there (its range misses the antisymmetric direction ``b``). The
  system

      F(u, lam) + delta b = 0,    g(u, lam) = 0,    c^T (u - u_0) = 0

  in the unknowns ``(u, delta, lam)`` is regular when ``dg/dlam != 0`` along the
  branch (transversal crossing); its solutions have ``delta = 0`` (recorded
  as the measure ``delta``, which monitors the symmetry like the strips' ``mu``).

* **double branch point** held by a symmetry (multiplicity ``m = 2``: a
  2-dimensional irreducible representation, e.g. the 3-fold rotation of a
  ring folded into three loops): bordering with the ``m`` left and right null
  vectors ``B, C`` (``n x m``) gives the ``m x m`` Schur block ``G``,
  ``[[F_u, B], [C^T, 0]] [V; G] = [0; I_m]``, and ``G = 0`` exactly when
  ``dim ker F_u = m``. The symmetry makes ``G = g I_m`` on the symmetric branch
  (the ``m`` crossing eigenvalues move together), so the single test function
  ``g = tr G / m`` (derivative ``dg = -(1/m) sum_k w_k^T (dF_u) v_k``) with the
  unfolding ``F + B delta = 0``, ``C^T (u - u_0) = 0`` (``delta`` in ``R^m``) is a
  regular system of ``n + m + 1`` equations in ``(u, delta, lam)``. The
  measure ``g_split = |G - g I|_max`` records how well the symmetry holds.

Both systems are themselves :class:`continuation.Problem` s, traced by
:func:`continuation.trace` in ``eta``; the first parameter is an unknown
(``free_params``), so the store records both parameters at every point.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .branch import Branch
from .differences import SECOND_DERIVATIVE_STEP, differenced
from .host_locus import HostLocus
from .kernels import kernels_for
from .options import ContinuationOptions
from .problem import Problem, ProblemError
from .trace import ContinuationError, trace

__all__ = ["locus", "locus_values", "augmented_problem", "locus_data"]


def _null_vectors(fu: np.ndarray, m: int = 1):
    """Right and left null vectors of ``fu`` (its ``m`` smallest singular pairs) and all singular values."""
    uu, s, vt = np.linalg.svd(fu)
    if m == 1:
        return vt[-1], uu[:, -1], s
    return vt[-m:][::-1].T.copy(), uu[:, -m:][:, ::-1].copy(), s


LOCUS_DATA = ("locus_b", "locus_c", "locus_u0")


SECOND_DERIVATIVES = ("forward", "differences")
"""How :func:`augmented_problem` differentiates ``F_u``: nested forward mode (exact; the default)
or central differences of ``F_u`` itself (:mod:`continuation.differences`)."""


def augmented_problem(problem: Problem, param: str, kind: str, multiplicity: int = 1, *,
                      second_derivatives: str = "forward") -> Problem:
    """The minimally augmented :class:`Problem` whose solutions are the folds
    (``kind="fold"``) or pitchforks (``kind="bp"``) of ``problem`` in ``param``;
    with ``multiplicity=2`` the branch points of multiplicity 2 that a symmetry
    keeps double (see the module docstring).

    The bordering vectors ``b, c`` (``(n,)``, or ``(n, m)`` for ``m > 1``) and the
    reference ``u_0`` are *data* of the problem (``locus_b``, ``locus_c``,
    ``locus_u0``), traced inputs: one compiled set of kernels serves every locus
    of the same base problem, kind and multiplicity (cached on the base problem).

    The test function ``g`` reads ``F_u``, so the Jacobian of the augmented system and any
    forward-mode derivative of its residual (``F_lam`` of the locus parameter, ``F_p dp``
    of a differentiable special point) need derivatives of ``F_u``. With
    ``second_derivatives="forward"`` (the default) they nest forward mode through ``F_u``
    (exact to rounding); with ``"differences"`` they are central differences of ``F_u``
    itself (:mod:`continuation.differences`, step ``h = 1e-5 max(1, max|x|)``, relative error
    about ``1e-10``; the residual stays exact, so Newton converges to the same points;
    forward mode only, no ``jax.grad``).
    """
    if kind not in ("fold", "bp"):
        raise ProblemError(f"a locus can follow a 'fold' or a 'bp' (pitchfork), not {kind!r}")
    m = int(multiplicity)
    if m not in (1, 2) or (kind == "fold" and m != 1):
        raise ProblemError(
            f"a locus follows a fold, a simple branch point or a symmetric double one; got {kind!r} of multiplicity {multiplicity!r}"
        )
    if second_derivatives not in SECOND_DERIVATIVES:
        raise ProblemError(f"second_derivatives is one of {SECOND_DERIVATIVES}, not {second_derivatives!r}")
    exact = second_derivatives == "forward"
    key = ("locus", param, kind) if m == 1 else ("locus", param, kind, m)
    if not exact:
        key = key + (second_derivatives,)
    cached = problem._kernels.get(key)
    if cached is not None:
        return cached
    n = problem.n_unknowns
    extra = m if kind == "bp" else 0
    rhs = jnp.zeros((n + m, m)).at[n:, :].set(jnp.eye(m))

    def split(w, p):
        u = w[:n]
        q = {k: v for k, v in p.items() if k not in LOCUS_DATA}
        q[param] = w[-1]
        delta = w[n : n + extra] if extra else None
        return u, q, delta

    def borders(p):
        return p["locus_b"].reshape(n, m), p["locus_c"].reshape(n, m)

    def bordered(fu_, p):
        """``V (n, m)``, ``G (m, m)``, ``W (n, m)`` of the bordered solves."""
        b, c = borders(p)
        mat = jnp.block([[fu_, b], [c.T, jnp.zeros((m, m))]])
        x = jnp.linalg.solve(mat, rhs)
        y = jnp.linalg.solve(mat.T, rhs)
        return x[:n], x[n:], y[:n]

    base_residual, raw_jac = problem.residual, problem.jac_u
    if exact:
        base_jac = problem.jac_u
    else:
        # F_u with its forward-mode derivatives (in u and every parameter) by central differences
        differenced_jac = differenced(lambda uq: problem.jac_u(*uq))

        def base_jac(u, q):
            return differenced_jac((u, q))

    def residual(w, p):
        u, q, delta = split(w, p)
        f = base_residual(u, q)
        _, G, _ = bordered(base_jac(u, q), p)
        g = jnp.trace(G) / m
        if extra:
            b, c = borders(p)
            return jnp.concatenate([f + b @ delta, g[None], c.T @ (u - p["locus_u0"])])
        return jnp.concatenate([f, g[None]])

    def jac_of(q, u_, lam_):
        q_ = dict(q)
        q_[param] = lam_
        return raw_jac(u_, q_)

    def derivatives_of_jac(u, lam, q, v):
        """``dJ (m+1, n, n)``: ``dJ_k = d/de F_u(u + e v_k, lam)`` for ``k < m`` (``v`` is ``(n, m)``)
        and ``dJ_m = d/de F_u(u, lam + e)``."""
        tan_u = jnp.concatenate([v.T, jnp.zeros((1, n))], axis=0)
        tan_l = jnp.concatenate([jnp.zeros(m), jnp.ones(1)])
        if exact:
            # forward mode over the (structured) Jacobian, no reverse pass
            return jax.vmap(lambda tu, tl: jax.jvp(lambda a, b: jac_of(q, a, b), (u, lam), (tu, tl))[1])(tan_u, tan_l)
        # central differences along each unit direction (tu, tl) / s (continuation.differences),
        # the 2 (m + 1) shifted points in one vmapped call
        s = jnp.maximum(jnp.max(jnp.abs(tan_u), axis=1), tan_l)
        h = SECOND_DERIVATIVE_STEP * jnp.maximum(1.0, jnp.maximum(jnp.max(jnp.abs(u)), jnp.abs(lam)))
        du, dl = h * tan_u / s[:, None], h * tan_l / s
        js = jax.vmap(lambda a, b: jac_of(q, a, b))(jnp.concatenate([u + du, u - du]), jnp.concatenate([lam + dl, lam - dl]))
        k = m + 1
        return (js[:k] - js[k:]) * (s / (2.0 * h))[:, None, None]

    def jacobian(w, p):
        u, q, delta = split(w, p)
        lam = w[-1]
        fu_ = raw_jac(u, q)
        v, _, wv = bordered(fu_, p)
        v, wv = jax.lax.stop_gradient(v), jax.lax.stop_gradient(wv)
        dJ = derivatives_of_jac(u, lam, q, v)
        _, f_lam = jax.jvp(lambda l_: base_residual(u, {**q, param: l_}), (lam,), (jnp.ones_like(lam),))

        # By the symmetry of second derivatives
        # g_u = -(1/m) sum_k w_k^T dJ_k and g_lam = -(1/m) sum_k w_k^T dJ_lam v_k.
        g_u = -jnp.einsum("ik,kij->j", wv, dJ[:m]) / m
        g_lam = -jnp.einsum("ik,ij,jk->", wv, dJ[m], v) / m
        if extra:
            b, c = borders(p)
            top = jnp.concatenate([fu_, b, f_lam[:, None]], axis=1)
            mid = jnp.concatenate([g_u, jnp.zeros(m), g_lam[None]])[None, :]
            bot = jnp.concatenate([c.T, jnp.zeros((m, m + 1))], axis=1)
            return jnp.concatenate([top, mid, bot], axis=0)
        top = jnp.concatenate([fu_, f_lam[:, None]], axis=1)
        bot = jnp.concatenate([g_u, g_lam[None]])[None, :]
        return jnp.concatenate([top, bot], axis=0)

    measures = {}
    for name, meas in problem.measures.items():
        measures[name] = (lambda m_: lambda w, p: m_(*split(w, p)[:2]))(meas)
    if extra == 1:
        measures["delta"] = lambda w, p: w[n]
    elif extra:
        measures["delta"] = lambda w, p: jnp.max(jnp.abs(w[n : n + extra]))

        def g_split(w, p):
            u, q, _ = split(w, p)
            _, G, _ = bordered(raw_jac(u, q), p)
            return jnp.max(jnp.abs(G - jnp.trace(G) / m * jnp.eye(m)))

        measures["g_split"] = g_split
    description = {"locus": kind, "param": param, "base": dict(problem.description)}
    if m > 1:
        description["multiplicity"] = m
    if not exact:
        description["second_derivatives"] = second_derivatives
    shape = (n,) if m == 1 else (n, m)
    aug = Problem(
        residual=residual,
        n_unknowns=n + extra + 1,
        params=dict(problem.params),
        measures=measures,
        units=dict(problem.units),
        jacobian=jacobian,
        description=description,
        free_params=(param,),
        data={"locus_b": np.zeros(shape), "locus_c": np.zeros(shape), "locus_u0": np.zeros(n)},
    )
    problem._kernels[key] = aug
    return aug


ALIGN_STEP = 1e-5
"""Step ``h`` of the central difference ``(F_u(z + h d) - F_u(z - h d)) / 2h`` that gives the
derivative of the Jacobian used to align the kernel bases of a double point (error ``O(h^2)``
plus rounding ``O(eps / h)``, both far below what a polar factor needs)."""


def _compiled_fu(problem: Problem, param: str | None, u, params: dict) -> np.ndarray:
    """``F_u(u, params)`` (``(n, n)`` NumPy) through the compiled continuation kernel of ``param``.

    The branch being followed has already compiled ``F_z = [F_u | F_lam]`` for its parameter
    (:func:`continuation.kernels.kernels_for`), so this costs one call. Calling
    ``problem.jac_u`` outside ``jit`` instead dispatches the integrator's operations one by one
    (hundreds of small compilations: ~20 s for the bigon, the first time in a process).
    ``param=None`` uses the problem's first parameter.
    """
    param = param if param is not None else next(iter(problem.params))
    k = kernels_for(problem, param)
    values = problem.param_values(params)
    pfixed = problem.inputs({name: v for name, v in values.items() if name != param})
    z = jnp.asarray(np.concatenate([np.asarray(u, dtype=np.float64), [float(values[param])]]))
    # the step kernel's F_z (ContinuationKernels.jacobian): the kernel the branch compiled (or a
    # persistent-cache hit in a new process), where k.jac_z would be one more compilation
    return np.asarray(k.jacobian(z, pfixed))[:, :-1]


def _align_left_kernel(problem: Problem, u_star, params: dict, param: str, direction, b_vec, c_vec):
    """The left kernel basis ``B O`` (``O`` orthogonal ``m x m``) for which ``(B O)^T dF_u C`` is
    symmetric positive definite, ``dF_u`` the derivative of ``F_u`` along ``direction``.

    Why: ``_null_vectors`` returns orthonormal bases ``B, C`` of the left and right kernels,
    each fixed only up to its own orthogonal ``m x m`` factor (the ``m`` singular values are
    equal up to noise, so the SVD may rotate or reflect either basis). Near the point the Schur
    block is ``G = -B^T (dF_u) C`` to first order. When a symmetry holds the point double,
    ``W^T dF_u V = mu I`` in bases ``V, W`` that transform alike (Schur's lemma), so
    ``B^T dF_u C = mu Q`` with ``Q`` orthogonal but arbitrary: if ``Q`` is a reflection,
    ``tr G`` vanishes identically, the test function ``g = tr G / m`` is blind to the
    singularity and the locus system is degenerate (a curve with ``G != 0`` solves it). With
    ``B <- B O``, ``O`` the orthogonal polar factor of ``K = B^T dF_u C = P S R^T`` (``O = P R^T``),
    ``O^T K = R S R^T`` is symmetric positive definite, ``= s I`` for a point the symmetry
    holds double: ``G = g I`` as the module docstring requires.

    ``direction`` is the unit tangent ``(du, dlam)`` of the branch at the point (the crossing
    that makes the point singular), or ``None`` for ``d/dlam`` at fixed ``u``.
    """
    n = len(u_star)
    d = np.zeros(n + 1) if direction is None else np.asarray(direction, dtype=np.float64)
    if direction is None:
        d[-1] = 1.0
    lam = float(params[param])

    def fu_at(e):
        return _compiled_fu(problem, param, np.asarray(u_star) + e * d[:n], {**params, param: lam + e * d[-1]})

    h = ALIGN_STEP
    k = b_vec.T @ ((fu_at(h) - fu_at(-h)) / (2.0 * h)) @ c_vec
    p, _, rt = np.linalg.svd(k)
    return b_vec @ (p @ rt)


def locus_data(problem: Problem, u_star, params: dict, multiplicity: int = 1, *, param: str | None = None,
               direction=None) -> dict:
    """Bordering vectors at a singular point: ``b`` the left and ``c`` the right null
    vector(s) of ``F_u`` (its ``multiplicity`` smallest singular pairs; ``(n,)`` for 1,
    ``(n, m)`` otherwise), and ``u_0 = u_star``.

    For ``multiplicity > 1`` with the branch parameter ``param`` given, the left basis is
    rotated so that ``b^T dF_u c`` is symmetric positive definite (``dF_u`` along
    ``direction``, the branch tangent ``(du, dlam)``, or along ``param`` at fixed ``u``):
    see :func:`_align_left_kernel`; without it the test function ``tr G`` can vanish
    identically."""
    fu = _compiled_fu(problem, param, u_star, params)
    c_vec, b_vec, _ = _null_vectors(fu, multiplicity)
    if multiplicity > 1 and param is not None:
        b_vec = _align_left_kernel(problem, u_star, params, param, direction, b_vec, c_vec)
    return {"locus_b": b_vec, "locus_c": c_vec, "locus_u0": np.asarray(u_star, dtype=np.float64)}


def _locus_setup(branch: Branch, label: str, param2: str, problem: Problem | None, second_derivatives: str):
    """``(problem, special point, its Point, multiplicity, augmented problem)`` for a locus of ``label``."""
    problem = problem or branch.problem
    if problem is None:
        raise ProblemError("locus needs the problem of the branch (pass problem=...)")
    problem.check_param(param2)
    if param2 == branch.param:
        raise ProblemError(f"the second parameter must differ from the branch parameter {branch.param!r}")
    sp = branch.find(label)
    m = sp.multiplicity if sp.kind == "bp" else 1
    if m > 2:
        raise ProblemError(f"{label} is a branch point of multiplicity {m}; loci follow simple and double ones")
    if second_derivatives not in LOCUS_METHODS:
        raise ProblemError(f"second_derivatives is one of {LOCUS_METHODS}, not {second_derivatives!r}")
    # the host path only names its columns with the augmented problem; it compiles none of its kernels
    aug = augmented_problem(problem, branch.param, sp.kind, m,
                            second_derivatives="forward" if second_derivatives == "host" else second_derivatives)
    return problem, sp, branch.point(sp.index), m, aug


LOCUS_METHODS = SECOND_DERIVATIVES + ("host",)
"""How :func:`locus` and :func:`locus_values` follow a special point: :func:`continuation.trace` of
the compiled augmented problem with exact (``"forward"``) or differenced (``"differences"``)
derivatives of ``F_u``, or ``"host"``: :class:`continuation.host_locus.HostLocus`, pseudo-arclength
on the host from the base problem's compiled continuation kernels (no new compilation)."""


def _host_trace(problem, aug, branch, sp, m, data, w0, params, param2, bounds, direction, trace_kwargs) -> Branch:
    """:meth:`HostLocus.trace` with :func:`continuation.trace`'s keywords (``options``, its fields, ``callback``)."""
    kw = dict(trace_kwargs)
    unsupported = sorted(k for k in ("path", "writer", "stability", "stability_every") if kw.get(k) is not None)
    if unsupported:
        raise ProblemError(f"the host locus does not take {', '.join(unsupported)}")
    for k in ("path", "writer", "stability", "stability_every"):
        kw.pop(k, None)
    callback, name, options = kw.pop("callback", None), kw.pop("name", None), kw.pop("options", None)
    options = (options or ContinuationOptions()).replace(**kw) if kw else (options or ContinuationOptions())
    host = HostLocus(problem, aug, branch.param, param2, sp.kind, m, data, params)
    return host.trace(w0, bounds=bounds, direction=direction, options=options, callback=callback, name=name)


def _augmented_start(u, params: dict, param: str, kind: str, m: int) -> np.ndarray:
    """The augmented unknowns ``(u, delta = 0 (m, pitchforks only), lam)`` at a singular point."""
    return np.concatenate([np.asarray(u), np.zeros(m) if kind == "bp" else [], [params[param]]])


def locus(branch: Branch, label: str, param2: str, *, problem: Problem | None = None,
          bounds=None, direction: int = 1, second_derivatives: str = "forward", **trace_kwargs) -> Branch:
    """Trace the locus of the special point ``label`` of ``branch`` in ``param2``.

    The point must be a fold (``kind="fold"``) or a branch point of a
    symmetric branch (``kind="bp"``, a pitchfork); the locus is a branch of the
    augmented problem, whose parameters record both ``branch.param`` and ``param2``.
    ``second_derivatives``: how the augmented system differentiates ``F_u``
    (:func:`augmented_problem`), or ``"host"`` for the host continuation
    (:mod:`continuation.host_locus`; folds of the locus in ``param2`` are then not detected).
    """
    problem, sp, pt, m, aug = _locus_setup(branch, label, param2, problem, second_derivatives)
    data = locus_data(problem, pt.u, dict(pt.params), m, param=branch.param, direction=pt.tangent)
    w0 = _augmented_start(pt.u, pt.params, branch.param, sp.kind, m)
    # Branch points of the augmented system are not the interest of a locus (and cost a
    # bordered eigen-analysis of the augmented Jacobian at every point): off unless asked.
    trace_kwargs.setdefault("detect_bps", False)
    if second_derivatives == "host":
        out = _host_trace(problem, aug, branch, sp, m, data, w0, dict(pt.params), param2, bounds, direction,
                          trace_kwargs)
    else:
        out = trace(aug, w0, param2, params=dict(pt.params), bounds=bounds, direction=direction, data=data,
                    **trace_kwargs)
    out.parent = branch.name
    out.parent_point = sp.index
    return out


def locus_values(branch: Branch, label: str, param2: str, values, *, problem: Problem | None = None,
                 second_derivatives: str = "forward", **trace_kwargs) -> list:
    """The special point ``label`` of ``branch`` followed in ``param2`` to each of ``values``.

    ``values`` are visited in the given order (sort them outward from the
    branch's own ``param2`` value, e.g. ``[12, 16, 20]`` and then ``[4, 2, 1]``
    from 8: each call starts from the branch's point). Each leg is a locus
    from the previous value to the next, ending exactly on it, with the
    bordering vectors renewed at the leg's start (so they never grow stale far
    from where they were computed). Returns one ``Point`` of the augmented
    problem per value (its ``params`` hold both parameters); raises
    :class:`ContinuationError` if a leg does not reach its value. ``second_derivatives`` as
    in :func:`locus` (``"host"`` included).
    """
    problem, sp, pt, m, aug = _locus_setup(branch, label, param2, problem, second_derivatives)
    n = problem.n_unknowns
    trace_kwargs.setdefault("detect_bps", False)
    u, params = np.asarray(pt.u), dict(pt.params)
    direction = pt.tangent  # the branch's crossing at the first leg; d/dlam at fixed u after
    out = []
    for value in values:
        value = float(value)
        cur = float(params[param2])
        if value == cur:
            out.append(pt if not out else out[-1])
            continue
        w = _augmented_start(u, params, branch.param, sp.kind, m)
        data = locus_data(problem, u, params, m, param=branch.param, direction=direction)
        leg_bounds, leg_direction = (min(cur, value), max(cur, value)), 1 if value > cur else -1
        if second_derivatives == "host":
            leg = _host_trace(problem, aug, branch, sp, m, data, w, params, param2, leg_bounds, leg_direction,
                              trace_kwargs)
        else:
            leg = trace(aug, w, param2, params=params, bounds=leg_bounds, direction=leg_direction, data=data,
                        **trace_kwargs)
        direction = None
        last = leg.point(len(leg) - 1)
        if abs(last.params[param2] - value) > 1e-9 * max(1.0, abs(value)):
            raise ContinuationError(
                f"the locus of {label} stopped at {param2} = {last.params[param2]:.10g} before {value:.10g} ({leg.status})"
            )
        out.append(last)
        u, params = np.asarray(last.u[:n]), dict(last.params)
    return out
