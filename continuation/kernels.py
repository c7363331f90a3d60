"""Compiled kernels of pseudo-arclength continuation for one (problem, parameter).

Write ``z = (u, lam)`` in ``R^{n+1}``, with ``lam`` the continued parameter and
``F_z = [F_u, F_lam]`` of shape ``(n, n+1)``. Around an accepted point with unit
tangent ``t`` the corrector solves the bordered system

    F(z) = 0,    t . (z - z_pred) = 0,            z_pred = z_a + ds t,

by Newton's method on the ``(n+1) x (n+1)`` bordered Jacobian

    B(z; t) = [[F_u, F_lam], [t^T]],

preceded by chord updates with the LU of a nearby point's bordered matrix (the
previous point's, passed in): each costs one residual and two triangular solves
instead of an integration with tangents and a factorisation, and the Newton
iterations that follow usually reduce to the one whose LU the analysis needs.

The LU of the last bordered matrix of the corrector then gives the new tangent
``t_new = B^{-1} e_{n+1} / |B^{-1} e_{n+1}|`` (oriented so that ``t . t_new > 0``),
``sign(det B)`` and ``log|det B|`` (branch-point test), and, by shift-invert,
the eigenvalues of ``B`` nearest zero (eigenvalue test) — one kernel, one
Jacobian per Newton iteration and none more. A fixed parameter value is
imposed with the same kernel and ``t = e_{n+1}``.

Every kernel is jitted once per problem and continued parameter; step sizes,
tolerances and all parameter values are traced arguments.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .exported import ExportedKernel
from .linalg import det_sign_logabs, eigs_nearest_zero, lu_factor, lu_solve, smallest_singular_triplets
from .problem import Problem

__all__ = ["Analysis", "Correction", "ContinuationKernels", "kernels_for", "jacobian_kernel", "CHORD_CONTRACTION"]

#: a chord update is kept only if it reduces ``max|F|`` at least this many times; a slower
#: contraction is left to Newton (one Jacobian gains more than a few slow chord updates)
CHORD_CONTRACTION = 4.0


class Correction(NamedTuple):
    z: jax.Array  # (n+1,)
    converged: jax.Array  # bool
    iterations: jax.Array  # int: Newton iterations (each a Jacobian and its LU)
    residual_norm: jax.Array  # max|F|
    chord_iterations: jax.Array  # int: chord updates before them (residuals only)


class Analysis(NamedTuple):
    tangent: jax.Array  # (n+1,) unit
    det_sign: jax.Array  # sign det B(z; t_ref)
    log_abs_det: jax.Array
    eigenvalues: jax.Array  # (p,) complex, nearest zero first (NaN if not requested)
    ritz_basis: jax.Array  # (n+1, p)
    eigenvectors: jax.Array  # (n+1, p) complex unit Ritz vectors
    eig_residual: jax.Array  # (p,)
    singular_values: jax.Array  # (p,) smallest singular values of B, ascending
    left_singular: jax.Array  # (n+1, p)
    right_singular: jax.Array  # (n+1, p)
    measures: dict
    jacobian_z: jax.Array  # (n, n+1) F_z at the iterate of the last bordered matrix
    lu: jax.Array  # (n+1, n+1) LU factors of that bordered matrix (lu_factor), the next chord's
    pivots: jax.Array  # (n+1,) int32 its row pivots


# the step kernel returns these: named for jax.export's serialisation of its output tree
jax.export.register_namedtuple_serialization(Correction, serialized_name="continuation.kernels.Correction")
jax.export.register_namedtuple_serialization(Analysis, serialized_name="continuation.kernels.Analysis")


class ContinuationKernels:
    """Jitted functions for continuing ``problem`` in the parameter ``param``."""

    def __init__(self, problem: Problem, param: str):
        problem.check_param(param)
        self.problem = problem
        self.param = param
        self.n = problem.n_unknowns
        # traced once per process, or loaded from the problem's exported programs (kernel_key)
        self.step = ExportedKernel(self._step, name=f"step-{param}", key=problem.kernel_key,
                                   static_argnames=("with_eigs",))
        self.residual = ExportedKernel(self._residual, name=f"residual-{param}", key=problem.kernel_key)
        self.jac_z = ExportedKernel(self._jac_z, name=f"jac_z-{param}", key=problem.kernel_key)
        # (p, with_eigs) of the step kernel a tracer compiled; jacobian() calls that variant
        self.step_shape: tuple[int, bool] | None = None
        self._no_chord = None

    def jacobian(self, z, pfixed) -> jax.Array:
        """``F_z(z)``, ``(n, n+1)``, from the step kernel, so that it compiles nothing new
        (the ``jacobian_z`` of :meth:`analysis`)."""
        return self.analysis(z, pfixed).jacobian_z

    def analysis(self, z, pfixed) -> Analysis:
        """The step kernel's :class:`Analysis` of one corrector iteration at ``z``: its
        ``jacobian_z`` is ``F_z(z)``, ``(n, n+1)``, and its ``measures`` the problem's measures at
        the corrected iterate (one update from ``z``, on the hyperplane ``lam = z[-1]``).

        One iteration of the corrector builds the bordered matrix at ``z`` itself; its first
        ``n`` rows are ``F_z``.
        The variant called is the one a tracer of this kernel used (its eigen-block
        width and whether it ran the eigenvalue test), else the default tracer's
        (block width ``min(8, n + 1)``, eigenvalue test on), so that every process
        computes ``F_z`` with the same compiled program.
        """
        p, with_eigs = self.step_shape if self.step_shape is not None else (min(8, self.n + 1), True)
        e = np.zeros(self.n + 1)
        e[-1] = 1.0
        e = jnp.asarray(e)
        block = jnp.asarray(np.zeros((self.n + 1, p)))
        one = jnp.asarray(np.int32(1))
        lu, piv = self.no_chord()
        _, analysis = self.step(jnp.asarray(z, dtype=jnp.float64), e, e, pfixed, jnp.asarray(np.float64(1.0)), one,
                                jnp.asarray(np.int32(0)), block, block, one, lu, piv, jnp.asarray(np.int32(0)),
                                with_eigs=with_eigs)
        return analysis

    def no_chord(self) -> tuple[jax.Array, jax.Array]:
        """Chord factors for a step call without chord updates (``chord_max = 0``): the
        identity's LU, ``((n+1, n+1), (n+1,) int32)``, made once."""
        if self._no_chord is None:
            self._no_chord = (jnp.eye(self.n + 1), jnp.arange(self.n + 1, dtype=jnp.int32))
        return self._no_chord

    # -- pieces -----------------------------------------------------------------------
    def params_at(self, z, pfixed):
        p = dict(pfixed)
        p[self.param] = z[-1]
        return self.problem.with_free_params(z[:-1], p)

    def _residual(self, z, pfixed):
        p = dict(pfixed)
        p[self.param] = z[-1]
        return self.problem.residual(z[:-1], p)

    def _jac_z(self, z, pfixed):
        """``F_z = [F_u, F_lam]``, shape ``(n, n+1)``; ``F_lam`` by one forward JVP."""
        return self._linearize_z(z, pfixed)[1]

    def _linearize_z(self, z, pfixed):
        """``(F(z) (n,), F_z(z) (n, n+1))``: ``F`` and ``F_u`` from :meth:`Problem.linearize`
        (one pass), ``F_lam`` by one forward JVP in ``lam`` (whose primal is unused, so a
        parameter that does not enter the integrated equations costs no integration)."""
        u, lam = z[:-1], z[-1]

        def f_of_lam(lam_):
            p = dict(pfixed)
            p[self.param] = lam_
            return self.problem.residual(u, p)

        p = dict(pfixed)
        p[self.param] = lam
        f, f_u = self.problem.linearize(u, p)
        _, f_lam = jax.jvp(f_of_lam, (lam,), (jnp.ones_like(lam),))
        return f, jnp.concatenate([f_u, f_lam[:, None]], axis=1)

    # -- corrector and analysis in one kernel -----------------------------------------------
    def _step(self, z_pred, t_row, t_orient, pfixed, tol, max_iter, polish, eig_start, sing_start, eig_iters,
              chord_lu, chord_piv, chord_max, with_eigs: bool = True):
        """Correct ``z_pred`` on the hyperplane ``t_row . (z - z_pred) = 0``, then analyse the point.

        **Chord updates** first: with ``C = (chord_lu, chord_piv)`` the LU of a nearby
        bordered matrix (the previous point's), ``z <- z - C^{-1} [F(z); t_row . (z - z_pred)]``
        while ``max|F| > sqrt(tol)``, at most ``chord_max`` times, each kept only if it reduces
        ``max|F|`` at least ``CHORD_CONTRACTION``-fold (a chord converges linearly, at a rate
        that grows with the distance to the point where ``C`` was factored; a slower one is
        left to Newton). ``chord_max = 0`` skips them.

        **Newton** then iterates ``z <- z - B(z)^{-1} [F(z); t_row . (z - z_pred)]`` until
        ``max|F| <= tol`` and ``polish`` further updates (at least one update: when the chord
        has converged, that one update, from a point within ``tol``, leaves an error of
        order ``tol^2``). Each iteration takes ``F`` and ``F_z`` at its iterate from one
        integration (:meth:`_linearize_z`), updates, and evaluates the residual alone at the
        new iterate for the convergence test (an update from an iterate already within ``tol``
        that leaves it is undone: beside a branch point ``B`` is nearly singular and such
        updates would bounce until ``max_iter``); no Jacobian is evaluated at the converged point
        (for a large system the Jacobian and its LU cost many residuals). The LU of the *last*
        bordered matrix (at the iterate before the final update, within the last Newton step
        of the result) gives, without a further Jacobian:

        * the tangent ``t = s B^{-1} e_{n+1} / |B^{-1} e_{n+1}|`` with ``s = +-1``
          chosen so that ``t . t_orient > 0``;
        * ``sign det [F_z; t^T] = s sign det B`` (``det [F_z; v^T] = (v . t) det [F_z; t^T]``
          for unit kernel vectors ``t``, and ``t_row . B^{-1} e_{n+1} = 1``) and ``log|det B|``;
        * the eigenvalues of ``B`` nearest zero by shift-invert on the same LU;
        * its smallest singular triplets (followed from point to point, their
          sign flips mark crossings that eigenvalue pairs hide);
        * ``F_z`` itself (the first ``n`` rows of that matrix), so that a located
          point's kernel needs no separately compiled Jacobian;
        * the LU itself, the chord factors of the next call.

        Returns ``(Correction, Analysis)``.
        """
        n1 = self.n + 1
        # the chord stops within sqrt(tol): from there the one Newton update the analysis needs
        # anyway reaches tol (its error is of order |z - z*|^2), and further chord updates
        # would buy nothing
        chord_goal = jnp.sqrt(tol)
        EVALUATE, CHORD, NEWTON = 0, 1, 2

        def hyperplane(z):
            return (t_row @ (z - z_pred))[None]

        # One loop of three kinds of iteration, so that the program holds one copy of the
        # residual's integration (after every update) and one of the integration with
        # tangents (in the Newton branch): EVALUATE computes F at z_pred (the chord's first
        # update needs it), CHORD updates on (chord_lu, chord_piv), NEWTON on a fresh B(z).
        # State: z, F(z) (NaN while unknown), Newton iterations, chord updates, polish count,
        # whether the chord goes on, and the last bordered matrix with its LU.
        def mode_of(state):
            _, f, _, j, _, chording, *_ = state
            r = jnp.max(jnp.abs(f))
            chord_next = chording & (j < chord_max) & (r > chord_goal)
            return jnp.where(chording & ~jnp.isfinite(r), EVALUATE, jnp.where(chord_next, CHORD, NEWTON))

        def cond(state):
            _, f, k, _, extra, *_ = state
            r = jnp.max(jnp.abs(f))
            newton_left = (k < max_iter) & ((k == 0) | (((r > tol) | (extra < polish)) & jnp.isfinite(r)))
            return (mode_of(state) != NEWTON) | newton_left

        def body(state):
            z, f, k, j, extra, chording, b, lu, piv = state
            mode = mode_of(state)

            def evaluate(_):
                return jnp.zeros_like(z), f, b, lu, piv

            def chord(_):
                return lu_solve((chord_lu, chord_piv), jnp.concatenate([f, hyperplane(z)])), f, b, lu, piv

            def newton(_):
                f_z, fz = self._linearize_z(z, pfixed)
                b_z = jnp.concatenate([fz, t_row[None, :]], axis=0)
                lu_z, piv_z = lu_factor(b_z)
                dz = lu_solve((lu_z, piv_z), jnp.concatenate([f_z, hyperplane(z)]))
                # A singular B (exactly at a branch point) gives a non-finite update:
                # keep the iterate, which then already satisfies the equations.
                return jnp.where(jnp.all(jnp.isfinite(dz)), dz, 0.0), f_z, b_z, lu_z, piv_z

            dz, f_at_z, b, lu, piv = jax.lax.switch(mode, (evaluate, chord, newton), None)
            z_new = z - dz
            f_new = self._residual(z_new, pfixed)
            r, r_new = jnp.max(jnp.abs(f_at_z)), jnp.max(jnp.abs(f_new))
            # a chord update is kept only if it contracts max|F| CHORD_CONTRACTION-fold; the
            # first that does not ends the chord
            chord_ok = jnp.isfinite(r_new) & (r_new <= r / CHORD_CONTRACTION)
            # Beside a (multiple) branch point B is nearly singular and an update from a
            # converged iterate can raise max|F| above tol again (the update along B's
            # near-kernel is inaccurate); iterating on would bounce there until max_iter.
            # Such an update is undone and the converged iterate is the result.
            converged_before = r <= tol
            undo = (mode == NEWTON) & converged_before & ~(r_new <= tol)
            keep = undo | ((mode == CHORD) & ~chord_ok)
            z_out = jnp.where(keep, z, z_new)
            f_out = jnp.where(keep, f_at_z, f_new)
            is_newton = mode == NEWTON
            extra = jnp.where(is_newton & undo, jnp.maximum(polish, extra + 1),
                              jnp.where(is_newton & converged_before, extra + 1, extra))
            return (z_out, f_out, k + is_newton.astype(k.dtype), j + ((mode == CHORD) & chord_ok).astype(j.dtype),
                    extra, chording & (((mode == EVALUATE) & jnp.isfinite(r_new)) | ((mode == CHORD) & chord_ok)),
                    b, lu, piv)

        eye = jnp.eye(n1)
        # counters int32 like max_iter and polish, so that the body's carry keeps its types
        # (a promoted counter would make JAX trace the whole body, integrations included, twice)
        zero = jnp.asarray(0, dtype=jnp.int32)
        init = (z_pred, jnp.full((self.n,), jnp.nan), zero, zero, zero, chord_max > 0, eye, eye,
                jnp.arange(n1, dtype=jnp.int32))
        z, f, k, chord_its, _, _, b, lu, piv = jax.lax.while_loop(cond, body, init)
        r = jnp.max(jnp.abs(f))
        correction = Correction(z, (r <= tol) & jnp.all(jnp.isfinite(z)), k, r, chord_its)

        x = lu_solve((lu, piv), jnp.zeros(n1).at[-1].set(1.0))
        t = x / jnp.linalg.norm(x)
        s = jnp.where(t @ t_orient < 0, -1.0, 1.0)
        t = s * t
        sign, logabs = det_sign_logabs(lu, piv)
        if with_eigs:
            lam, q, y, res = eigs_nearest_zero(lu, piv, b, eig_start, eig_iters)
        else:
            p = eig_start.shape[1]
            lam = jnp.full((p,), jnp.nan + 0j)
            q, res = eig_start, jnp.full((p,), jnp.nan)
            y = q.astype(lam.dtype)
        if with_eigs:
            sv, su, svv = smallest_singular_triplets(lu, piv, sing_start, eig_iters)
        else:
            sv, su, svv = jnp.full((eig_start.shape[1],), jnp.nan), sing_start, sing_start
        measures = self.problem.eval_measures(z[:-1], self.params_at(z, pfixed))
        return correction, Analysis(t, s * sign, logabs, lam, q, y, res, sv, su, svv, measures, b[:-1], lu, piv)


def jacobian_kernel(problem: Problem) -> ExportedKernel:
    """The compiled ``F_u(u, p)``, ``(n,) x params -> (n, n)``, of ``problem`` (structured when it
    has one), cached on it and stored with its exported programs (:mod:`continuation.exported`)."""
    kernel = problem._kernels.get("jac_u")
    if kernel is None:
        kernel = problem._kernels["jac_u"] = ExportedKernel(problem.jac_u, name="jac_u", key=problem.kernel_key)
    return kernel


def kernels_for(problem: Problem, param: str) -> ContinuationKernels:
    """The cached :class:`ContinuationKernels` of ``problem`` for ``param``."""
    key = ("continuation", param)
    k = problem._kernels.get(key)
    if k is None:
        k = ContinuationKernels(problem, param)
        problem._kernels[key] = k
    return k
