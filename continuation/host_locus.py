r"""Two-parameter continuation of a fold or symmetric branch point on the host, from the
compiled continuation kernels of the base problem.

The locus is the curve ``R(w; mu) = 0`` of the minimally augmented system of
:class:`continuation.host_special.HostSpecialPoint` (unknowns ``w = (u, [delta], lam)``,
``lam`` the branch parameter) in the second parameter ``mu``. Write ``x = (w, mu)`` in
``R^N``. Around an accepted point ``x_a`` with unit tangent ``t_a`` the corrector solves

    R(x) = 0,    t_a . (x - x_pred) = 0,        x_pred = x_a + ds t_a,

by Newton's method on the bordered matrix ``[[R_w, R_mu], [t_a^T]]`` (dense, NumPy); the
tangent at the corrected point is ``K^{-1} e_N / |K^{-1} e_N|`` with ``K = [[R_w, R_mu], [t_a^T]]``
there, oriented so that ``t . t_a > 0``. ``R`` and ``R_w`` are those of
:class:`HostSpecialPoint` (``F`` and ``F_z`` from the step kernel the branch compiled,
derivatives of ``F_u`` by central differences of ``F_z``); ``R_mu`` is the central difference
of ``F`` and of ``F_z`` in ``mu`` (:meth:`HostSpecialPoint.parameter_columns`). Nothing new is
compiled. The residual is exact, so the points lie on the same curve as those of the exact
(nested forward mode) augmented problem; only the Newton matrix carries the ``~1e-10``
relative difference error.

Step control follows :func:`continuation.trace`: a corrector that fails or a tangent that
turns more than ``max_turn`` halves the step (``shrink``), down to ``ds_min``; a step of at
most ``easy_iterations`` Newton updates grows the next by ``growth`` up to ``ds_max``; a step
past a bound on ``mu`` is replaced by the point with ``mu`` exactly on the bound (Newton at
fixed ``mu``, :meth:`HostSpecialPoint.solve`), which ends the branch (an ``END`` point).
Folds of the locus in ``mu`` and branch points of the augmented system are not detected.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from .branch import Branch, Point, SpecialPoint
from .host_special import HostSpecialPoint
from .options import ContinuationOptions
from .problem import Problem
from .status import BranchStatus

__all__ = ["HostLocus"]


class HostLocus:
    """Pseudo-arclength continuation of ``w*(mu)`` for one special point (module docstring).

    ``aug``: the augmented :class:`Problem` of :func:`continuation.locus.augmented_problem`
    (its measures, description and parameters name the branch's columns; none of its kernels
    is compiled); ``data``: its bordering data (:func:`continuation.locus.locus_data`).
    """

    def __init__(self, problem: Problem, aug: Problem, param: str, param2: str, kind: str, multiplicity: int,
                 data: dict, values: dict):
        self.host = HostSpecialPoint(problem, param, kind, multiplicity)
        self.problem, self.aug, self.param, self.param2 = problem, aug, param, param2
        self.data = {k: np.asarray(v, dtype=np.float64) for k, v in data.items()}
        self.values = problem.param_values(values)
        self.nw = aug.n_unknowns

    def _at(self, mu: float) -> dict:
        return {**self.values, self.param2: float(mu)}

    def system(self, x):
        """``R(x)`` (``(N-1,)``) and ``[R_w | R_mu]`` (``(N-1, N)``) at ``x = (w, mu)``."""
        w, mu = x[:-1], float(x[-1])
        vals = self._at(mu)
        r, jac, aux = self.host._evaluate(w, vals, self.data)
        r_mu = self.host.parameter_columns(w, vals, self.data, [self.param2], aux)
        return r, np.concatenate([jac, r_mu], axis=1)

    @staticmethod
    def _tangent(jx, t_ref):
        k = np.concatenate([jx, t_ref[None, :]], axis=0)
        e = np.zeros(k.shape[0])
        e[-1] = 1.0
        t = np.linalg.solve(k, e)
        t = t / np.linalg.norm(t)
        return t if t @ t_ref >= 0 else -t

    def correct(self, x_pred, t_row, options: ContinuationOptions):
        """Newton on ``[R; t_row . (x - x_pred)]`` from ``x_pred``: ``(x, R_x at x, updates)`` or ``None``."""
        x = np.asarray(x_pred, dtype=np.float64).copy()
        r, jx = self.system(x)
        its = 0
        while True:
            rn = float(np.max(np.abs(r)))
            if not math.isfinite(rn):
                return None
            if rn <= options.tol and its > 0:
                return x, jx, its
            if its >= options.max_iterations:
                return None
            k = np.concatenate([jx, t_row[None, :]], axis=0)
            x = x - np.linalg.solve(k, np.concatenate([r, [t_row @ (x - x_pred)]]))
            its += 1
            r, jx = self.system(x)

    def land(self, xa, xb, mu: float, options: ContinuationOptions):
        """The point with ``mu`` exactly ``mu``, by Newton at fixed ``mu`` from the linear
        interpolation of ``xa`` and ``xb``: ``(x, R_x)`` or ``None``."""
        s = (mu - xa[-1]) / (xb[-1] - xa[-1])
        guess = xa[:-1] + s * (xb[:-1] - xa[:-1])
        sol = self.host.solve(guess, self._at(mu), self.data, tol=options.tol, max_iter=options.max_iterations)
        if not sol.converged:
            return None
        x = np.concatenate([sol.w, [mu]])
        return x, self.system(x)[1]

    def measures(self, x) -> dict:
        """The augmented problem's measures at ``x``: the base problem's from the step kernel
        (:meth:`ContinuationKernels.analysis`), ``delta`` and ``g_split`` from ``w`` and the bordered solve."""
        n, w = self.host.n, x[:-1]
        z = np.concatenate([w[:n], [w[-1]]])
        an = self.host.kernels.analysis(jnp.asarray(z), self.host._pfixed(self._at(x[-1])))
        out = {k: float(v) for k, v in an.measures.items()}
        extra = self.host.extra
        if extra == 1:
            out["delta"] = float(w[n])
        elif extra:
            out["delta"] = float(np.max(np.abs(w[n:n + extra])))
        if "g_split" in self.aug.measures:
            _, _, _, b, c, _ = self.host._unpack(w, self.data)
            _, G, _ = self.host._bordered(np.asarray(an.jacobian_z)[:, :n], b, c)
            out["g_split"] = float(np.max(np.abs(G - np.trace(G) / self.host.m * np.eye(self.host.m))))
        return {k: out[k] for k in self.aug.measures}

    def _point(self, x, t, step) -> Point:
        params = {**self.values, self.param: float(x[-2]), self.param2: float(x[-1])}
        return Point(u=x[:-1].copy(), params=params, measures=self.measures(x), tangent=t.copy(), step=float(step))

    def trace(self, w0, *, bounds=None, direction: int = 1, options: ContinuationOptions | None = None,
              callback=None, name: str | None = None) -> Branch:
        """The locus from the augmented point ``w0`` (at ``mu = values[param2]``) in the direction
        ``direction`` of ``mu``, within ``bounds`` on ``mu``: a :class:`Branch` of the augmented problem
        (``u`` holds ``w``, ``tangent`` the unit tangent in ``x = (w, mu)``), ``status`` ``"complete"``
        or ``"failed: <why>"``. ``callback(branch, index)`` after every point; a truthy return ends it."""
        options = options or ContinuationOptions()
        lo, hi = bounds if bounds is not None else (-math.inf, math.inf)
        mu0 = float(self.values[self.param2])
        branch = Branch(self.param2, tuple(self.aug.params), tuple(self.aug.measures), self.nw, name=name,
                        description={**self.aug.description, "second_derivatives": "host"}, units=self.aug.units,
                        options={**options.to_dict(), "bounds": [lo, hi],
                                 "data": {k: v.tolist() for k, v in self.data.items()}},
                        problem=self.aug)

        def end(x, t, step, reason):
            index = branch.append(self._point(x, t, step))
            pt = branch.point(index)
            branch.add_special(SpecialPoint(kind="end", label="END", index=index, params=pt.params,
                                            measures=pt.measures, info={"reason": reason}))
            branch.status = BranchStatus.COMPLETE
            return branch

        first = self.host.solve(np.asarray(w0, dtype=np.float64), self._at(mu0), self.data, tol=options.tol,
                                max_iter=max(50, options.max_iterations))
        if not first.converged:
            branch.status = BranchStatus.failure(f"the start did not converge (max|R| = {first.residual_norm:.3e})")
            return branch
        if not (lo <= mu0 <= hi):
            branch.status = BranchStatus.failure(f"the start {self.param2}={mu0:.6g} lies outside the bounds [{lo:.6g}, {hi:.6g}]")
            return branch
        xa = np.concatenate([first.w, [mu0]])
        e_mu = np.zeros(self.nw + 1)
        e_mu[-1] = float(direction)
        ta = self._tangent(self.system(xa)[1], e_mu)
        cos_max = math.cos(options.max_turn)
        ds, step_a = float(options.ds), 0.0
        while True:
            index = branch.append(self._point(xa, ta, step_a))
            if callback is not None and callback(branch, index):
                return end_at_last(branch, "callback")
            if len(branch) >= options.max_points:
                return end_at_last(branch, "max_points")
            while True:
                got = self.correct(xa + ds * ta, ta, options)
                tb = None if got is None else self._tangent(got[1], ta)
                if got is None or float(ta @ tb) < cos_max:
                    if ds <= options.ds_min * (1 + 1e-12):
                        why = "corrector did not converge" if got is None else "tangent turned too sharply"
                        branch.status = BranchStatus.failure(f"{why} at the minimum step ds={options.ds_min:g} "
                                                             f"from {self.param2}={xa[-1]:.10g}")
                        return branch
                    ds = max(ds * options.shrink, options.ds_min)
                    continue
                xb, _, its = got
                bound = hi if xb[-1] > hi >= xa[-1] else lo if xb[-1] < lo <= xa[-1] else None
                if bound is not None:
                    landed = self.land(xa, xb, bound, options)
                    if landed is None:
                        ds = max(ds * options.shrink, options.ds_min)
                        if ds <= options.ds_min * (1 + 1e-12):
                            branch.status = BranchStatus.failure(f"could not land on the bound {self.param2}={bound:g}")
                            return branch
                        continue
                    xe, je = landed
                    return end(xe, self._tangent(je, ta), float(np.linalg.norm(xe - xa)), "bound")
                break
            step_a = ds
            ds = min(ds * options.growth, options.ds_max) if its <= options.easy_iterations else ds
            xa, ta = xb, tb


def end_at_last(branch: Branch, reason: str) -> Branch:
    """End ``branch`` at its last point (an ``END`` point with ``reason``), complete."""
    index = len(branch) - 1
    pt = branch.point(index)
    branch.add_special(SpecialPoint(kind="end", label="END", index=index, params=pt.params, measures=pt.measures,
                                    info={"reason": reason}))
    branch.status = BranchStatus.COMPLETE
    return branch
