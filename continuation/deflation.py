"""Deflation: distinct solutions of ``F(u, p) = 0`` from the same initial guesses.

Deflated Newton
---------------
Given known solutions ``u_1, ..., u_m`` (and, for a problem with a symmetry
group, every image ``g(u_i)`` of each), Newton's method is applied to the
*deflated* residual (Farrell, Birkisson and Funke, SIAM J. Sci. Comput. 37,
A2026, 2015)

    G(u) = M(u) F(u),      M(u) = prod_i ( ||u - u_i||^{-p} + s ),

with power ``p`` (default 2) and shift ``s`` (default 1). ``M -> inf`` at every
known solution, so Newton on ``G`` is repelled from them, while ``M -> prod s``
far from them keeps ``G ~ F`` and the zeros of ``G`` are the zeros of ``F`` that
are not known.

The deflated step needs only the undeflated Jacobian. Write ``w = grad log M``
(shape ``(n,)``, so ``grad M = M w``). Then

    G_u = M F_u + F (grad M)^T = M (F_u + F w^T),

and the Newton step ``delta`` for ``G`` solves ``(F_u + F w^T) delta = -F`` (the
factor ``M`` cancels). With the undeflated step ``d = -F_u^{-1} F`` the
Sherman-Morrison formula ``(A + a b^T)^{-1} a = A^{-1} a / (1 + b^T A^{-1} a)``
with ``A = F_u``, ``a = F``, ``b = w`` gives ``A^{-1} F = -d`` and

    delta = -(F_u + F w^T)^{-1} F = d / (1 - w . d).

So one LU of ``F_u`` per iteration, as for plain Newton, and a scalar rescaling.
Near a known solution ``u_i`` at distance ``r`` (``F ~ F_u (u - u_i)``),
``d ~ -(u - u_i)`` and ``w . d ~ p``, so ``delta ~ -d / (p - 1)``: the iterate
is pushed away from ``u_i``.

The norm is ``||v|| = sqrt(sum_j omega_j v_j^2)`` with weights ``omega_j = 1/n`` by
default (a root mean square, so that a discretised function has a norm that
does not grow with the mesh), or given weights, or any JAX function
``norm(v) -> scalar`` (e.g. an ``H^1`` norm). ``log M`` is evaluated as
``sum_i [-p log r_i + log1p(s r_i^p)]`` (no overflow near a known solution) and
``w = grad log M`` by autodiff of it.

Convergence is judged on the *undeflated* residual: an iterate is a solution
when ``max|F| <= tol``. It is *new* when its distance to every known solution
and every image of one exceeds ``distinct_tol``. A step may be damped by a
constant factor, cut to the length ``max_step``, and a backtracking line search may halve it until
``||G||_2`` decreases sufficiently (Armijo, on ``log ||G||_2 = log M + log ||F||_2``).

The whole iteration runs in one :func:`jax.lax.while_loop`, compiled once per
problem, norm and line-search setting. The known solutions travel as a
``(capacity, n)`` array with a mask (capacity a power of two, at least 8 or the
option ``min_capacity``), so finding a new solution recompiles only when the capacity doubles; parameter
values, ``p``, ``s``, tolerances and weights are traced.

Deflated search and deflated continuation
-----------------------------------------
:func:`deflated_search` runs deflated Newton from each guess, and again from the
same guess after every new solution (as defcon does), until a solve from that
guess fails or returns a known solution.

:func:`deflated_continuation` (Farrell, Beentjes and Birkisson, "The computation
of disconnected bifurcation diagrams", arXiv:1603.00809, 2016) walks a grid ``lam_0, lam_1, ...`` of one parameter. At ``lam_0`` it
searches from the given guesses. From ``lam_k`` to ``lam_{k+1}`` it continues every
branch alive at ``lam_k`` by deflated Newton at ``lam_{k+1}`` (from the tangent
predictor ``u + (lam_{k+1} - lam_k) du/dlam``, ``F_u du/dlam = -F_lam``, else from
``u``), deflating the solutions that the branches before it reached there, and
a branch that does not converge ends. It then searches at ``lam_{k+1}`` from the
solutions at ``lam_k`` and their perturbations ``u +- eps max(1, ||u||) v_j / ||v_j||``
along the right singular vectors ``v_j`` of ``F_u(u, lam_k)`` with the smallest
singular values; every new solution starts a branch. :meth:`DeflatedContinuation.starts`
gives each branch as a :class:`continuation.BranchStart` for
:func:`continuation.trace` and :func:`trace_found` traces them in both
directions with the usual detection, skipping a branch that an earlier trace
already passed through.

Symmetry
--------
``symmetries`` is a tuple of callables ``g(u) -> u`` (NumPy or JAX, shape
``(n,) -> (n,)``), generators of a group acting on the unknowns that maps
solutions to solutions. The orbit of a solution is closed under the generators
(breadth first, images closer than ``distinct_tol`` identified), and the whole
orbit is deflated. A generator that is a :class:`Symmetry` declares its order
``k`` (``g^k = id``); when every generator does, they are taken to commute and the
orbit is the set of products ``g_1^{a_1} ... g_m^{a_m}`` (``0 <= a_i < k_i``) of
``u``, at most ``k_1 ... k_m`` elements, whether or not ``g^k(u)`` returns to ``u``
within ``distinct_tol``: a map that is a symmetry only up to a discretisation
error then still gives a finite orbit. A problem may carry its generators as an attribute
``symmetries`` (e.g. a :class:`SymmetricProblem`); an explicit argument overrides it.

Run the tests with ``pytest tests/test_deflation.py``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .branch import Branch
from .join import trace_both
from .problem import Problem, ProblemError
from .trace import BranchStart

__all__ = [
    "DeflationOptions",
    "SymmetricProblem",
    "Symmetry",
    "DeflatedSolve",
    "SearchResult",
    "FoundBranch",
    "DeflatedContinuation",
    "deflated_newton",
    "deflated_search",
    "deflated_continuation",
    "orbit",
    "trace_found",
]

_LINE_SEARCHES = ("none", "backtracking")
_PREDICTORS = ("tangent", "previous")


@dataclasses.dataclass(frozen=True)
class DeflationOptions:
    """Settings of deflated Newton, search and continuation.

    Deflation operator ``M(u) = prod_i (||u - u_i||^{-power} + shift)``:
        power: ``p > 0``.
        shift: ``s >= 0``.
        norm: ``None`` for the weighted 2-norm, else a JAX-traceable
            ``norm(v) -> scalar`` of ``v`` with shape ``(n,)``. It is part of the
            compiled kernel's key: pass the same function object to reuse it.
        weights: ``(n,)`` positive weights of the default norm; ``None``: ``1/n``.
    Newton:
        tol: a solution has ``max|F| <= tol`` (the undeflated residual).
        max_iterations: iterations per solve.
        search_max_iterations: iterations per solve of a search (from a guess) if
            positive, else ``max_iterations``. Most search solves end without a new
            solution, so this limit sets most of a search's cost; continuation
            solves (from a nearby solution) keep ``max_iterations``.
        damping: constant factor ``0 < damping <= 1`` of every step.
        max_step: largest length of a step in the deflation norm (``inf``: no limit);
            a longer step ``delta`` is scaled to ``max_step delta / ||delta||`` (before any
            line search). Where ``F_u`` is nearly singular the Newton step from a guess
            off a soft direction is long, and without a limit the iterate leaves the
            region where ``F`` is finite.
        line_search: ``"none"`` or ``"backtracking"`` (halve the step fraction
            ``a``, at most ``max_halvings`` times, until
            ``||G(u + a delta)||_2 <= (1 - 1e-4 a) ||G(u)||_2``; the last halving
            is taken if none passes).
        max_halvings: see ``line_search``.
        distinct_tol: a converged solution is new when its distance (in the
            deflation norm) to every known solution and image exceeds this.
    Search and continuation:
        max_solutions: stop a search after this many new solutions (0: no limit).
        n_singular: number of smallest singular vectors of ``F_u`` used for
            perturbed guesses in deflated continuation (0: none).
        perturbation: relative size ``eps`` of those perturbations.
        predictor: ``"tangent"`` (``u + dlam du/dlam``, falling back to ``u``)
            or ``"previous"`` (``u``).
        max_orbit: largest orbit closed under the symmetry generators.
        min_capacity: the smallest capacity of the padded array of known solutions
            and images (rounded up to a power of two, at least 8); a search expected to
            deflate many images compiles its kernel once with a large enough value.
    """

    power: float = 2.0
    shift: float = 1.0
    norm: Callable[[jax.Array], jax.Array] | None = None
    weights: Any = None
    tol: float = 1e-10
    max_iterations: int = 100
    search_max_iterations: int = 0
    damping: float = 1.0
    max_step: float = math.inf
    line_search: str = "none"
    max_halvings: int = 10
    distinct_tol: float = 1e-6
    max_solutions: int = 0
    n_singular: int = 2
    perturbation: float = 0.5
    predictor: str = "tangent"
    max_orbit: int = 1024
    min_capacity: int = 8

    def __post_init__(self):
        for name in ("power", "tol", "distinct_tol", "perturbation"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ProblemError(f"deflation option {name} must be a positive finite number, got {v!r}")
        if not isinstance(self.shift, (int, float)) or not math.isfinite(self.shift) or self.shift < 0:
            raise ProblemError(f"deflation option shift must be a finite number >= 0, got {self.shift!r}")
        if not isinstance(self.max_step, (int, float)) or math.isnan(self.max_step) or self.max_step <= 0:
            raise ProblemError(f"deflation option max_step must be a positive number or inf, got {self.max_step!r}")
        if not isinstance(self.damping, (int, float)) or not 0 < self.damping <= 1:
            raise ProblemError(f"deflation option damping must lie in (0, 1], got {self.damping!r}")
        for name in ("max_iterations", "max_halvings", "max_orbit", "min_capacity"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ProblemError(f"deflation option {name} must be a positive integer, got {v!r}")
        for name in ("max_solutions", "n_singular", "search_max_iterations"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 0:
                raise ProblemError(f"deflation option {name} must be a non-negative integer, got {v!r}")
        if self.line_search not in _LINE_SEARCHES:
            raise ProblemError(
                f"deflation option line_search must be one of {_LINE_SEARCHES}, got {self.line_search!r}")
        if self.predictor not in _PREDICTORS:
            raise ProblemError(f"deflation option predictor must be one of {_PREDICTORS}, got {self.predictor!r}")
        if self.norm is not None and not callable(self.norm):
            raise ProblemError(f"deflation option norm must be a callable norm(v) or None, got {self.norm!r}")
        if self.weights is not None:
            w = np.asarray(self.weights, dtype=np.float64)
            if w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w <= 0):
                raise ProblemError("deflation option weights must be a 1-D array of positive finite numbers")
            if self.norm is not None:
                raise ProblemError("give deflation option weights (weighted 2-norm) or norm, not both")
            object.__setattr__(self, "weights", tuple(float(x) for x in w))

    def replace(self, **changes) -> "DeflationOptions":
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            valid = ", ".join(f.name for f in dataclasses.fields(self))
            raise ProblemError(f"unknown deflation option(s) {sorted(unknown)}; valid options: {valid}")
        return dataclasses.replace(self, **changes)

    def weight_array(self, n: int) -> np.ndarray:
        """The ``(n,)`` weights of the default norm (``1/n`` each unless given)."""
        if self.weights is None:
            return np.full(n, 1.0 / n)
        w = np.asarray(self.weights, dtype=np.float64)
        if w.shape != (n,):
            raise ProblemError(f"deflation weights have shape {w.shape}, the problem has {n} unknowns")
        return w


@dataclasses.dataclass(frozen=True)
class Symmetry:
    """A generator of a problem's symmetry group with its order.

    Attributes:
        map: ``g(u) -> u``, shape ``(n,) -> (n,)`` (NumPy or JAX), with ``F(g(u), p) = 0``
            whenever ``F(u, p) = 0``.
        order: the least ``k >= 1`` with ``g^k = id`` on exact solutions. When every
            generator of a group is a ``Symmetry``, they must commute; :func:`orbit` then
            enumerates the ``prod k_i`` products instead of closing the orbit by distance.
    """

    map: Callable
    order: int

    def __post_init__(self):
        if not callable(self.map):
            raise ProblemError(f"a symmetry's map must be a callable u -> g(u), got {self.map!r}")
        if isinstance(self.order, bool) or not isinstance(self.order, int) or self.order < 1:
            raise ProblemError(f"a symmetry's order must be a positive integer, got {self.order!r}")

    def __call__(self, u):
        return self.map(u)


@dataclasses.dataclass(frozen=True, eq=False)
class SymmetricProblem(Problem):
    """A :class:`Problem` that declares its symmetry group.

    Attributes:
        symmetries: generators ``g(u) -> u``, shape ``(n,) -> (n,)``, of a group
            of maps with ``F(g(u), p) = 0`` whenever ``F(u, p) = 0``. Deflation
            removes every image of a known solution and counts the images as one solution.
    """

    symmetries: tuple = ()

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "symmetries", tuple(self.symmetries))
        for g in self.symmetries:
            if not callable(g):
                raise ProblemError(f"a symmetry must be a callable u -> g(u), got {g!r}")


def _options(options: DeflationOptions | None, changes: dict) -> DeflationOptions:
    options = options or DeflationOptions()
    return options.replace(**changes) if changes else options


# -- the compiled kernel -------------------------------------------------------------------
class _KernelOut(NamedTuple):
    u: jax.Array  # (n,) last iterate
    residual_norm: jax.Array  # max|F(u)|
    iterations: jax.Array  # Newton updates taken
    converged: jax.Array  # max|F| <= tol and finite
    min_scale: jax.Array  # smallest |1 / (1 - w . d)| met (how hard deflation pushed)


def _norm_fn(options: DeflationOptions):
    if options.norm is not None:
        return lambda v, weights: options.norm(v)
    return lambda v, weights: jnp.sqrt(jnp.sum(weights * v * v))


def _deflated_loop(problem: Problem, norm, line_search: bool, u0, p, known, mask, weights, power, shift, tol,
                   max_iter, damping, max_step, max_halvings):
    """Deflated Newton iteration (see the module docstring); shapes ``u0 (n,)``, ``known (c, n)``, ``mask (c,)``."""

    def log_m(u):
        # log M = sum_i log(r_i^-p + s) = sum_i [-p log r_i + log1p(s r_i^p)], masked
        # padded rows get a constant difference: no dependence on u, so no 0 * nan in the gradient
        r = jax.vmap(lambda k, on: norm(jnp.where(on, u - k, 1.0), weights))(known, mask)
        r = jnp.maximum(r, 1e-300)
        terms = -power * jnp.log(r) + jnp.log1p(shift * r**power)
        return jnp.sum(jnp.where(mask, terms, 0.0))

    grad_log_m = jax.grad(log_m)

    def log_g(u, f):
        # log ||G||_2 = log M + log ||F||_2
        return log_m(u) + jnp.log(jnp.linalg.norm(f))

    def rmax(f):
        return jnp.max(jnp.abs(f))

    def cond(state):
        u, f, k, _ = state
        r = rmax(f)
        return (r > tol) & (k < max_iter) & jnp.isfinite(r)

    def body(state):
        u, f, k, min_scale = state
        d = -jnp.linalg.solve(problem.jac_u(u, p), f)
        w = grad_log_m(u)
        scale = 1.0 / (1.0 - w @ d)  # Sherman-Morrison: delta = d / (1 - w . d)
        delta = damping * scale * d
        # ||delta|| <= max_step in the deflation norm (max_step = inf: no limit)
        length = norm(delta, weights)
        delta = delta * jnp.minimum(1.0, max_step / jnp.maximum(length, 1e-300))
        if line_search:
            g0 = log_g(u, f)

            def ls_cond(s):
                a, j, _, _, ok = s
                return (~ok) & (j < max_halvings)

            def ls_body(s):
                a, j, _, _, _ = s
                a = 0.5 * a
                u_try = u + a * delta
                f_try = problem.residual(u_try, p)
                ok = log_g(u_try, f_try) <= g0 + jnp.log1p(-1e-4 * a)
                return a, j + 1, u_try, f_try, ok | ~jnp.isfinite(g0)

            u1 = u + delta
            f1 = problem.residual(u1, p)
            ok1 = (log_g(u1, f1) <= g0 + jnp.log1p(-1e-4)) | ~jnp.isfinite(g0)
            _, _, u_new, f_new, _ = jax.lax.while_loop(
                ls_cond, ls_body, (jnp.asarray(1.0), jnp.asarray(0), u1, f1, ok1))
        else:
            u_new = u + delta
            f_new = problem.residual(u_new, p)
        return u_new, f_new, k + 1, jnp.minimum(min_scale, jnp.abs(scale))

    f0 = problem.residual(u0, p)
    u, f, k, min_scale = jax.lax.while_loop(cond, body, (u0, f0, jnp.asarray(0), jnp.asarray(jnp.inf)))
    r = rmax(f)
    return _KernelOut(u, r, k, (r <= tol) & jnp.all(jnp.isfinite(u)), min_scale)


def _kernel(problem: Problem, options: DeflationOptions):
    """The jitted deflated Newton loop of ``problem`` for this norm and line-search setting (cached)."""
    key = ("deflated_newton", options.norm, options.line_search)
    kernel = problem._kernels.get(key)
    if kernel is None:
        norm = _norm_fn(options)
        ls = options.line_search == "backtracking"
        kernel = jax.jit(lambda *args: _deflated_loop(problem, norm, ls, *args))
        problem._kernels[key] = kernel
    return kernel


def _analysis_kernel(problem: Problem, param: str):
    """Jitted ``(u, p) -> (F_u (n, n), F_lam (n,))`` for the continued parameter ``param`` (cached)."""
    key = ("deflation_analysis", param)
    kernel = problem._kernels.get(key)
    if kernel is None:
        def analysis(u, p):
            def f_of_lam(lam):
                q = dict(p)
                q[param] = lam
                return problem.residual(u, q)

            _, f_lam = jax.jvp(f_of_lam, (p[param],), (jnp.ones_like(p[param]),))
            return problem.jac_u(u, p), f_lam

        kernel = jax.jit(analysis)
        problem._kernels[key] = kernel
    return kernel


# -- known solutions and their orbits ---------------------------------------------------------
def _symmetries(problem: Problem, symmetries) -> tuple:
    gens = getattr(problem, "symmetries", ()) if symmetries is None else symmetries
    gens = tuple(gens or ())
    for g in gens:
        if not callable(g):
            raise ProblemError(f"a symmetry must be a callable u -> g(u), got {g!r}")
    return gens


_NORMS: dict = {}


class _Distance:
    """Host evaluation of the deflation norm of a difference (a user norm jitted once per function)."""

    def __init__(self, options: DeflationOptions, n: int):
        self.weights = options.weight_array(n)
        self._jit = None
        if options.norm is not None:
            self._jit = _NORMS.get(options.norm)
            if self._jit is None:
                self._jit = _NORMS[options.norm] = jax.jit(options.norm)

    def __call__(self, a: np.ndarray, b: np.ndarray) -> float:
        v = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
        if self._jit is None:
            return float(np.sqrt(np.sum(self.weights * v * v)))
        return float(self._jit(jnp.asarray(v)))


def orbit(u, symmetries: Sequence[Callable], *, distance: Callable | None = None, tol: float = 1e-6,
          max_size: int = 1024) -> list[np.ndarray]:
    """The orbit of ``u`` under the group generated by ``symmetries`` (``u`` first).

    Breadth first: images of every orbit element under every generator, an image
    within ``tol`` of an element already found (``distance(a, b)``, default the
    RMS norm) being that element. Refuses an orbit larger than ``max_size``
    (the generators then do not generate a finite group at this tolerance).

    When every generator is a :class:`Symmetry` (commuting, of declared orders
    ``k_i``), the orbit is instead the products ``g_1^{a_1} ... g_m^{a_m} u``,
    ``0 <= a_i < k_i``, in that order, an element within ``tol`` of an earlier one dropped.
    """
    u = np.asarray(u, dtype=np.float64)
    if distance is None:
        def distance(a, b):
            return float(np.sqrt(np.mean((a - b) ** 2)))
    if symmetries and all(isinstance(g, Symmetry) for g in symmetries):
        return _orbit_by_orders(u, symmetries, distance, tol, max_size)
    found = [u]
    frontier = [u]
    while frontier:
        nxt = []
        for v in frontier:
            for g in symmetries:
                w = _image(g, v)
                if all(distance(w, x) > tol for x in found):
                    found.append(w)
                    nxt.append(w)
                    if len(found) > max_size:
                        raise ProblemError(f"the orbit under the symmetries exceeds {max_size} elements")
        frontier = nxt
    return found


def _image(g, v: np.ndarray) -> np.ndarray:
    """``g(v)`` as float64, refused unless it has ``v``'s shape."""
    w = np.asarray(g(v), dtype=np.float64)
    if w.shape != v.shape:
        raise ProblemError(f"a symmetry maps shape {v.shape} to {w.shape}")
    return w


def _orbit_by_orders(u, symmetries, distance, tol: float, max_size: int) -> list[np.ndarray]:
    size = math.prod(g.order for g in symmetries)
    if size > max_size:
        raise ProblemError(f"the symmetry group has {size} elements (the product of the generators' orders), "
                           f"more than the orbit limit {max_size}")
    words = [u]
    for g in symmetries:
        powers = []
        for w in words:
            for _ in range(g.order - 1):
                w = _image(g, w)
                powers.append(w)
        words = words + powers
    found: list[np.ndarray] = []
    for w in words:
        if all(distance(w, x) > tol for x in found):
            found.append(w)
    return found


class _Known:
    """Known solutions at one parameter value, each with its orbit, as the kernel's padded arrays."""

    def __init__(self, n: int, distance: _Distance, symmetries: tuple, options: DeflationOptions):
        self.n = n
        self.distance = distance
        self.symmetries = symmetries
        self.options = options
        self.solutions: list[np.ndarray] = []  # one representative per orbit
        self.images: list[np.ndarray] = []  # every orbit element
        self.image_owner: list[int] = []

    def add(self, u) -> int:
        u = np.asarray(u, dtype=np.float64)
        self.solutions.append(u)
        elems = orbit(u, self.symmetries, distance=self.distance, tol=self.options.distinct_tol,
                      max_size=self.options.max_orbit) if self.symmetries else [u]
        self.images.extend(elems)
        self.image_owner.extend([len(self.solutions) - 1] * len(elems))
        return len(self.solutions) - 1

    def nearest(self, u) -> tuple[int, float]:
        """``(index of the known solution whose orbit is nearest, distance)``; ``(-1, inf)`` if none."""
        if not self.images:
            return -1, math.inf
        d = [self.distance(u, v) for v in self.images]
        i = int(np.argmin(d))
        return self.image_owner[i], float(d[i])

    def arrays(self) -> tuple[jax.Array, jax.Array]:
        m = len(self.images)
        cap = 8
        while cap < max(m, self.options.min_capacity):
            cap *= 2
        known = np.zeros((cap, self.n))
        if m:
            known[:m] = np.stack(self.images)
        mask = np.zeros(cap, dtype=bool)
        mask[:m] = True
        return jnp.asarray(known), jnp.asarray(mask)


# -- one deflated solve -----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class DeflatedSolve:
    """The report of one deflated Newton solve.

    Attributes:
        u: ``(n,)`` the last iterate.
        converged: ``max|F(u)| <= tol`` (the undeflated residual).
        new: converged and farther than ``distinct_tol`` from every known solution and image.
        iterations: Newton updates taken.
        residual_norm: ``max|F(u)|`` at the last iterate.
        distance: distance to the nearest known solution or image (``inf`` if none known).
        nearest: index of that known solution (``-1`` if none).
        min_scale: the smallest ``|1 / (1 - w . d)|`` met (small: deflation pushed hard).
        wall_time: seconds, compilation included on a first call.
        guess: index of the guess it started from (``-1`` when not from a search).
        reason: ``"new solution"``, ``"known solution"``, ``"max iterations"`` or ``"non-finite iterate"``.
        stage: ``"search"`` or ``"continue"`` (a branch continued to the next grid value;
            deflated continuation only), ``""`` for a single solve.
        grid_index: the grid value it solved at (deflated continuation only, else ``-1``).
    """

    u: np.ndarray
    converged: bool
    new: bool
    iterations: int
    residual_norm: float
    distance: float
    nearest: int
    min_scale: float
    wall_time: float
    guess: int = -1
    reason: str = ""
    stage: str = ""
    grid_index: int = -1


class _Solver:
    """Deflated Newton of one problem at fixed parameter values, with its known solutions."""

    def __init__(self, problem: Problem, values: dict, known, symmetries, options: DeflationOptions):
        self.problem = problem
        self.options = options
        self.n = problem.n_unknowns
        self.values = values
        self.p = problem.inputs(values)
        self.kernel = _kernel(problem, options)
        self.distance = _Distance(options, self.n)
        self.known = _Known(self.n, self.distance, _symmetries(problem, symmetries), options)
        for u in known:
            self.known.add(_vector(u, self.n, "a known solution"))
        o = options
        self.weights = jnp.asarray(o.weight_array(self.n))
        self.scalars = tuple(jnp.asarray(np.float64(x)) for x in (o.power, o.shift, o.tol))
        self.max_iter = jnp.asarray(np.int32(o.max_iterations))
        self.search_max_iter = jnp.asarray(np.int32(o.search_max_iterations or o.max_iterations))
        self.damping = jnp.asarray(np.float64(o.damping))
        self.max_step = jnp.asarray(np.float64(o.max_step))
        self.max_halvings = jnp.asarray(np.int32(o.max_halvings))

    def solve(self, u0, guess: int = -1, add: bool = True, search: bool = False) -> DeflatedSolve:
        t0 = time.perf_counter()
        known, mask = self.known.arrays()
        power, shift, tol = self.scalars
        max_iter = self.search_max_iter if search else self.max_iter
        out = self.kernel(jnp.asarray(_vector(u0, self.n, "a guess")), self.p, known, mask, self.weights, power,
                          shift, tol, max_iter, self.damping, self.max_step, self.max_halvings)
        u = np.asarray(out.u)
        converged = bool(out.converged)
        wall = time.perf_counter() - t0
        nearest, dist = self.known.nearest(u) if converged else (-1, math.inf)
        new = converged and dist > self.options.distinct_tol
        if new:
            reason = "new solution"
        elif converged:
            reason = "known solution"
        elif np.all(np.isfinite(u)) and math.isfinite(float(out.residual_norm)):
            reason = "max iterations"
        else:
            reason = "non-finite iterate"
        if new and add:
            self.known.add(u)
        return DeflatedSolve(u, converged, new, int(out.iterations), float(out.residual_norm), dist, nearest,
                             float(out.min_scale), wall, guess, reason)


def _vector(u, n: int, what: str) -> np.ndarray:
    u = np.asarray(u, dtype=np.float64)
    if u.shape != (n,):
        raise ProblemError(f"{what} has shape {u.shape}, the problem has {n} unknowns")
    return u


def deflated_newton(problem: Problem, u0, params: dict | None = None, known: Sequence = (), *, symmetries=None,
                    options: DeflationOptions | None = None, **option_changes) -> DeflatedSolve:
    """One deflated Newton solve of ``F(u, p) = 0`` from ``u0``, deflating ``known`` and their images.

    Args:
        problem: the :class:`Problem`.
        u0: initial guess ``(n,)``.
        params: parameter values overriding ``problem.params``.
        known: known solutions, each ``(n,)``.
        symmetries: generators ``g(u) -> u`` of the symmetry group (default: ``problem.symmetries`` if any).
        options: :class:`DeflationOptions`; keyword arguments override fields.
    """
    options = _options(options, option_changes)
    return _Solver(problem, problem.param_values(params), known, symmetries, options).solve(u0)


# -- deflated search --------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class SearchResult:
    """Distinct solutions from a deflated search and what it cost.

    Attributes:
        solutions: the *new* solutions, in the order found (one per symmetry orbit).
        known: the solutions given as known.
        solves: every :class:`DeflatedSolve`, in order.
        wall_time: seconds for the whole search.
    """

    solutions: tuple[np.ndarray, ...]
    known: tuple[np.ndarray, ...]
    solves: tuple[DeflatedSolve, ...]
    wall_time: float

    @property
    def n_solves(self) -> int:
        return len(self.solves)

    @property
    def iterations(self) -> int:
        return sum(s.iterations for s in self.solves)

    def summary(self) -> dict:
        """Counts and costs as a JSON-able dict."""
        reasons: dict[str, int] = {}
        for s in self.solves:
            reasons[s.reason] = reasons.get(s.reason, 0) + 1
        return {"new_solutions": len(self.solutions), "newton_solves": self.n_solves,
                "newton_iterations": self.iterations, "wall_time_s": self.wall_time, "outcomes": reasons}


def _search(solver: _Solver, guesses, max_solutions: int, grid_index: int = -1
            ) -> tuple[list[np.ndarray], list[DeflatedSolve]]:
    found: list[np.ndarray] = []
    solves: list[DeflatedSolve] = []
    for gi, g in enumerate(guesses):
        while True:
            if max_solutions and len(found) >= max_solutions:
                return found, solves
            s = dataclasses.replace(solver.solve(g, guess=gi, search=True), stage="search", grid_index=grid_index)
            solves.append(s)
            if not s.new:
                break
            found.append(s.u)  # and again from the same guess, now deflating it too
    return found, solves


def deflated_search(problem: Problem, params: dict | None, guesses: Sequence, known: Sequence = (), *,
                    symmetries=None, options: DeflationOptions | None = None, **option_changes) -> SearchResult:
    """All distinct solutions that deflated Newton reaches from ``guesses``.

    From each guess in turn, deflated Newton is run deflating the known
    solutions and every one found so far (with their symmetry images); after a
    new solution it is run again from the same guess, until a solve from that
    guess does not give a new solution (it fails or returns a known one).

    Args:
        problem: the :class:`Problem`.
        params: parameter values (``None``: the defaults).
        guesses: initial guesses, each ``(n,)``.
        known: solutions known beforehand (deflated from the start, not returned).
        symmetries: generators of the symmetry group (default: ``problem.symmetries`` if any).
        options: :class:`DeflationOptions` (``max_solutions`` ends the search early).
    """
    options = _options(options, option_changes)
    t0 = time.perf_counter()
    solver = _Solver(problem, problem.param_values(params), known, symmetries, options)
    found, solves = _search(solver, guesses, options.max_solutions)
    return SearchResult(tuple(found), tuple(np.asarray(k, dtype=np.float64) for k in known), tuple(solves),
                        time.perf_counter() - t0)


# -- deflated continuation --------------------------------------------------------------------
@dataclasses.dataclass
class FoundBranch:
    """Solutions of one branch on consecutive grid values.

    Attributes:
        first: index into the grid of its first value.
        u: the solutions, ``u[j]`` at grid value ``first + j``.
        origin: ``"guess"`` (found at the first value from a given guess) or
            ``"search"`` (found by deflation at a later value).
    """

    first: int
    u: list[np.ndarray]
    origin: str

    @property
    def last(self) -> int:
        return self.first + len(self.u) - 1


@dataclasses.dataclass
class DeflatedContinuation:
    """The result of :func:`deflated_continuation`.

    Attributes:
        problem: the problem.
        param: the continued parameter.
        values: ``(K,)`` the grid.
        params: the other parameter values.
        branches: every :class:`FoundBranch`.
        solves: every deflated Newton solve (continuation and search), in order.
        wall_time: seconds.
    """

    problem: Problem
    param: str
    values: np.ndarray
    params: dict
    branches: list[FoundBranch]
    solves: list[DeflatedSolve]
    wall_time: float
    options: DeflationOptions

    def solutions_at(self, k: int) -> list[np.ndarray]:
        """The solutions of every branch alive at grid value ``k``."""
        return [b.u[k - b.first] for b in self.branches if b.first <= k <= b.last]

    def counts(self) -> list[int]:
        """Number of solutions at each grid value."""
        return [len(self.solutions_at(k)) for k in range(len(self.values))]

    def summary(self) -> dict:
        """Counts and costs as a JSON-able dict (solves split into continuation and search)."""
        by_stage = {stage: [s for s in self.solves if s.stage == stage] for stage in ("continue", "search")}
        return {"branches": len(self.branches), "counts": self.counts(), "newton_solves": len(self.solves),
                "newton_iterations": sum(s.iterations for s in self.solves), "wall_time_s": self.wall_time,
                **{f"{stage}_solves": len(v) for stage, v in by_stage.items()},
                **{f"{stage}_new": sum(s.new for s in v) for stage, v in by_stage.items()}}

    def tangent(self, u, lam) -> np.ndarray:
        """Unit tangent at ``(u, lam)``, ``(n+1,)``: the kernel of ``F_z = [F_u, F_lam]``.

        The right singular vector of the smallest singular value of ``F_z``
        (``(n, n+1)``, so one exists even at a fold), oriented to increasing ``lam``
        (where its ``lam`` component is not zero).
        """
        values = dict(self.params)
        values[self.param] = float(lam)
        fu, flam = _analysis_kernel(self.problem, self.param)(jnp.asarray(u), self.problem.inputs(values))
        fz = np.concatenate([np.asarray(fu), np.asarray(flam)[:, None]], axis=1)
        t = np.linalg.svd(fz)[2][-1]
        return -t if t[-1] < 0 else t

    def starts(self):
        """One :class:`continuation.BranchStart` per branch, at its first point, pointing to increasing ``param``."""
        out = []
        for i, b in enumerate(self.branches):
            lam = float(self.values[b.first])
            values = dict(self.params)
            values[self.param] = lam
            z = np.concatenate([b.u[0], [lam]])
            out.append(BranchStart(z, self.tangent(b.u[0], lam), self.param, values, on_branch=False,
                                   label=f"D{i + 1}", info={"deflation_branch": i, "origin": b.origin}))
        return out


def deflated_continuation(problem: Problem, param: str, values: Sequence[float], guesses: Sequence, *,
                          params: dict | None = None, symmetries=None, options: DeflationOptions | None = None,
                          **option_changes) -> DeflatedContinuation:
    """Deflated continuation of ``F(u, p) = 0`` over the grid ``values`` of ``param``.

    See the module docstring for the method. ``guesses`` are the initial guesses
    for the search at ``values[0]``; ``params`` the other parameter values.
    """
    options = _options(options, option_changes)
    problem.check_param(param)
    grid = np.asarray(values, dtype=np.float64)
    if grid.ndim != 1 or grid.size < 1 or not np.all(np.isfinite(grid)):
        raise ProblemError("deflated continuation needs a 1-D grid of finite parameter values")
    base = problem.param_values(params)
    t0 = time.perf_counter()
    n = problem.n_unknowns

    def solver_at(k: int) -> _Solver:
        v = dict(base)
        v[param] = float(grid[k])
        return _Solver(problem, v, (), symmetries, options)

    solves: list[DeflatedSolve] = []
    s0 = solver_at(0)
    found, sv = _search(s0, guesses, options.max_solutions, 0)
    solves += sv
    branches = [FoundBranch(0, [u], "guess") for u in found]
    analysis = _analysis_kernel(problem, param)
    for k in range(len(grid) - 1):
        lam0, lam1 = float(grid[k]), float(grid[k + 1])
        prev_values = dict(base)
        prev_values[param] = lam0
        p0 = problem.inputs(prev_values)
        solver = solver_at(k + 1)
        alive = [b for b in branches if b.last == k]
        guesses_next: list[np.ndarray] = []
        for b in alive:
            u = b.u[-1]
            fu, flam = (np.asarray(a) for a in analysis(jnp.asarray(u), p0))
            starts = [u]
            if options.predictor == "tangent":
                try:
                    du = np.linalg.solve(fu, -flam)
                    if np.all(np.isfinite(du)):
                        starts.insert(0, u + (lam1 - lam0) * du)
                except np.linalg.LinAlgError:
                    pass
            for x in starts:
                s = dataclasses.replace(solver.solve(x), stage="continue", grid_index=k + 1)
                solves.append(s)
                if s.new:
                    b.u.append(s.u)
                    break
            # guesses for the search: the solution and its perturbations along the softest directions
            guesses_next.append(u)
            if options.n_singular:
                _, _, vt = np.linalg.svd(fu)
                scale = options.perturbation * max(1.0, solver.distance(u, np.zeros(n)))
                for v in vt[::-1][: options.n_singular]:
                    v = v / max(solver.distance(v, np.zeros(n)), 1e-300)
                    guesses_next += [u + scale * v, u - scale * v]
        more = options.max_solutions - len(solver.known.solutions) if options.max_solutions else 0
        if options.max_solutions and more <= 0:
            continue
        new, sv = _search(solver, guesses_next, more, k + 1)
        solves += sv
        branches += [FoundBranch(k + 1, [u], "search") for u in new]
    return DeflatedContinuation(problem, param, grid, {k: v for k, v in base.items() if k != param}, branches,
                                solves, time.perf_counter() - t0, options)


def trace_found(result: DeflatedContinuation, *, bounds: tuple[float, float] | None = None, match_tol: float = 1e-6,
                name_prefix: str = "D", **trace_kwargs) -> list[tuple[Branch, list[int]]]:
    """Trace every branch of ``result`` in both directions with :func:`continuation.trace_both`.

    Each trace also locates a ``user`` point at the first grid value of every
    found branch; a found branch whose first solution is within ``match_tol``
    (deflation norm) of a user point of an earlier trace is that trace's and is
    not traced again. Returns ``[(branch, indices of the found branches it passes through)]``;
    the branch of found branch ``i`` is named ``f"{name_prefix}{i + 1}"``.
    ``trace_kwargs`` go to :func:`continuation.trace` (options such as ``ds``).
    """
    problem = result.problem
    distance = _Distance(result.options, problem.n_unknowns)
    starts = result.starts()
    lams = sorted({float(s.z[-1]) for s in starts})
    user = tuple(trace_kwargs.pop("user_values", ())) + tuple(lams)
    covered = [False] * len(starts)
    out = []
    for i, start in enumerate(starts):
        if covered[i]:
            continue
        branch = trace_both(problem, start, bounds=bounds, user_values=user, name=f"{name_prefix}{i + 1}",
                            **trace_kwargs)
        through = []
        for j, other in enumerate(starts):
            lam = float(other.z[-1])
            for sp in branch.specials("user"):
                if abs(sp.params[result.param] - lam) <= 1e-9 * max(1.0, abs(lam)) and \
                        distance(branch.point(sp.index).u, other.z[:-1]) <= match_tol:
                    through.append(j)
                    break
        if i not in through:
            through.insert(0, i)
        for j in through:
            covered[j] = True
        out.append((branch, sorted(through)))
    return out
