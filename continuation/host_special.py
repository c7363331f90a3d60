r"""A fold or symmetric branch point and its parameter derivative, computed on the host from
the compiled continuation kernels of the base problem.

The point is the regular solution ``w* = (u, [delta], lam)`` of the minimally augmented
system of :func:`continuation.locus.augmented_problem` (bordering data ``b, c, u_0``):

    R(w; p) = [F(u, lam; p) + B delta;  g;  C^T (u - u_0)]     (a branch point, ``m`` = multiplicity)
    R(w; p) = [F(u, lam; p);  g]                               (a fold)

with ``g = tr G / m`` from the bordered solves ``[[F_u, B], [C^T, 0]] [V; G] = [0; I_m]``,
``[[F_u, B], [C^T, 0]]^T [W; H] = [0; I_m]``. Every evaluation uses two kernels that the
branch being followed has already compiled (:func:`continuation.kernels.kernels_for` of
``param``): ``F`` (``residual``) and ``F_z = [F_u | F_lam]`` (:meth:`ContinuationKernels.jacobian`,
one iteration of the step kernel), so nothing new is compiled. The derivatives of ``F_u``
that the Jacobian of ``R`` needs (``g_u = -(1/m) sum_k w_k^T d/de F_u(u + e v_k)``,
``g_lam = -(1/m) sum_k w_k^T (d/dlam F_u) v_k``) and ``g_p`` are central differences of
``F_z`` (step ``h = SECOND_DERIVATIVE_STEP * max(1, max|z|)``, error ``O(h^2)`` plus rounding
``O(eps / h)``, about ``1e-10`` relative), as are ``F_p`` (differences of ``F``).

:meth:`HostSpecialPoint.solve` is Newton's method on ``R`` (NumPy linear algebra);
:meth:`HostSpecialPoint.derivative` is the implicit function theorem,
``dw*/dp = -R_w^{-1} R_p``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .differences import SECOND_DERIVATIVE_STEP
from .kernels import kernels_for
from .problem import Problem, ProblemError

__all__ = ["HostSpecialPoint", "HostSolve"]


class HostSolve(NamedTuple):
    """Result of :meth:`HostSpecialPoint.solve`: ``w`` (``(n + extra + 1,)``), ``residual_norm``
    (``max|R|``), ``iterations`` (Newton updates) and ``converged`` (``residual_norm <= tol``)."""

    w: np.ndarray
    residual_norm: float
    iterations: int
    converged: bool


class HostSpecialPoint:
    """The special point ``kind`` (``"fold"`` or ``"bp"``, ``multiplicity`` 1 or 2) of ``problem`` in
    ``param`` by host Newton on the augmented system (module docstring)."""

    def __init__(self, problem: Problem, param: str, kind: str, multiplicity: int = 1, *,
                 step: float = SECOND_DERIVATIVE_STEP):
        if kind not in ("fold", "bp"):
            raise ProblemError(f"a special point is a 'fold' or a 'bp', not {kind!r}")
        m = int(multiplicity)
        if m not in (1, 2) or (kind == "fold" and m != 1):
            raise ProblemError(f"a fold, a simple branch point or a symmetric double one; got {kind!r} of multiplicity {m}")
        self.problem, self.param, self.kind, self.m, self.step = problem, param, kind, m, float(step)
        self.n = problem.n_unknowns
        self.extra = m if kind == "bp" else 0
        self.kernels = kernels_for(problem, param)
        self._last = None  # (key, jacobian, aux) of the last evaluation: solve's final one serves derivative

    @staticmethod
    def _key(w, values: dict, data: dict):
        return (np.asarray(w, dtype=np.float64).tobytes(), tuple(sorted((k, float(v)) for k, v in values.items())),
                tuple(np.asarray(data[k], dtype=np.float64).tobytes() for k in sorted(data)))

    # -- the base kernels ---------------------------------------------------------------
    def _pfixed(self, values: dict) -> dict:
        return self.problem.inputs({k: v for k, v in self.problem.param_values(values).items() if k != self.param})

    def _f(self, z, pfixed) -> np.ndarray:
        return np.asarray(self.kernels.residual(jnp.asarray(z), pfixed))

    def _fz(self, z, pfixed) -> np.ndarray:
        return np.asarray(self.kernels.jacobian(z, pfixed))

    def _h(self, z) -> float:
        return self.step * max(1.0, float(np.max(np.abs(z))))

    def _unpack(self, w, data):
        n, m = self.n, self.m
        u, lam = np.asarray(w[:n]), float(w[-1])
        delta = np.asarray(w[n:n + self.extra])
        b = np.asarray(data["locus_b"], dtype=np.float64).reshape(n, m)
        c = np.asarray(data["locus_c"], dtype=np.float64).reshape(n, m)
        return u, delta, lam, b, c, np.asarray(data["locus_u0"], dtype=np.float64)

    def _bordered(self, fu, b, c):
        """``V (n, m)``, ``G (m, m)``, ``W (n, m)``."""
        n, m = self.n, self.m
        mat = np.block([[fu, b], [c.T, np.zeros((m, m))]])
        rhs = np.zeros((n + m, m))
        rhs[n:] = np.eye(m)
        x = np.linalg.solve(mat, rhs)
        y = np.linalg.solve(mat.T, rhs)
        return x[:n], x[n:], y[:n]

    # -- the augmented system -------------------------------------------------------------
    def _residual_and_jacobian(self, w, values: dict, data: dict):
        out = self._evaluate(w, values, data)
        self._last = (self._key(w, values, data), out[1], out[2])
        return out

    def _evaluate(self, w, values: dict, data: dict):
        n, m = self.n, self.m
        u, delta, lam, b, c, u0 = self._unpack(w, data)
        pfixed = self._pfixed(values)
        z = np.concatenate([u, [lam]])
        f = self._f(z, pfixed)
        fz = self._fz(z, pfixed)
        fu, f_lam = fz[:, :n], fz[:, n]
        v, G, wv = self._bordered(fu, b, c)
        g = np.trace(G) / m
        # d/de F_u along (v_k, 0) / s_k and along e_lam: central differences of the step kernel's F_z
        h = self._h(z)
        dirs = [np.concatenate([v[:, k], [0.0]]) for k in range(m)] + [np.eye(n + 1)[n]]
        dJ = []
        for d in dirs:
            s = float(np.max(np.abs(d)))
            dJ.append((self._fz(z + h * d / s, pfixed) - self._fz(z - h * d / s, pfixed))[:, :n] * (s / (2.0 * h)))
        g_u = -sum(wv[:, k] @ dJ[k] for k in range(m)) / m
        g_lam = -sum(wv[:, k] @ dJ[m] @ v[:, k] for k in range(m)) / m
        if self.extra:
            r = np.concatenate([f + b @ delta, [g], c.T @ (u - u0)])
            top = np.concatenate([fu, b, f_lam[:, None]], axis=1)
            mid = np.concatenate([g_u, np.zeros(m), [g_lam]])[None, :]
            bot = np.concatenate([c.T, np.zeros((m, m + 1))], axis=1)
            return r, np.concatenate([top, mid, bot], axis=0), (v, wv, b, c, h)
        r = np.concatenate([f, [g]])
        jac = np.concatenate([np.concatenate([fu, f_lam[:, None]], axis=1), np.concatenate([g_u, [g_lam]])[None, :]])
        return r, jac, (v, wv, b, c, h)

    def solve(self, w_guess, values: dict, data: dict, *, tol: float = 1e-11, max_iter: int = 30) -> HostSolve:
        """Newton's method ``w <- w - R_w^{-1} R`` from ``w_guess`` until ``max|R| <= tol``.

        ``values``: parameter values (``{name: float}``; ``param``'s value is ignored, it is
        the last unknown); ``data``: ``locus_b``, ``locus_c``, ``locus_u0``
        (:func:`continuation.locus.locus_data`).
        """
        w = np.asarray(w_guess, dtype=np.float64).copy()
        r, jac, _ = self._residual_and_jacobian(w, values, data)
        its = 0
        while its < max_iter and np.isfinite(np.max(np.abs(r))) and np.max(np.abs(r)) > tol:
            w = w - np.linalg.solve(jac, r)
            its += 1
            r, jac, _ = self._residual_and_jacobian(w, values, data)
        rn = float(np.max(np.abs(r)))
        return HostSolve(w, rn, its, bool(rn <= tol))

    def parameter_columns(self, w, values: dict, data: dict, names, aux) -> np.ndarray:
        """``R_p`` (``(len(w), len(names))``) at ``w`` for each parameter in ``names``: central differences
        of ``F`` and of ``F_z`` (for ``g_p = -(1/m) sum_k w_k^T (dF_u/dp) v_k``, ``v, w`` from ``aux``,
        the bordered solves of the evaluation at ``w``)."""
        n, m = self.n, self.m
        v, wv = aux[0], aux[1]
        u, lam = np.asarray(w[:n]), float(w[-1])
        z = np.concatenate([u, [lam]])
        cols = []
        for name in names:
            if name == self.param or name not in self.problem.params:
                raise ProblemError(f"{name!r} is not a parameter the special point depends on")
            p0 = float(self.problem.param_values(values)[name])
            h = self.step * max(1.0, abs(p0))
            plus, minus = self._pfixed({**values, name: p0 + h}), self._pfixed({**values, name: p0 - h})
            f_p = (self._f(z, plus) - self._f(z, minus)) / (2.0 * h)
            dfu = (self._fz(z, plus) - self._fz(z, minus))[:, :n] / (2.0 * h)
            g_p = -sum(wv[:, k] @ dfu @ v[:, k] for k in range(m)) / m
            cols.append(np.concatenate([f_p, [g_p], np.zeros(self.extra)]) if self.extra
                        else np.concatenate([f_p, [g_p]]))
        return np.stack(cols, axis=1)

    def derivative(self, w, values: dict, data: dict, names) -> np.ndarray:
        """``dw*/dp`` (``(len(w), len(names))``) by ``-R_w^{-1} R_p`` at the solution ``w``, ``R_p`` of
        each parameter in ``names`` by central differences of ``F`` and of ``F_z``."""
        if self._last is not None and self._last[0] == self._key(w, values, data):
            jac, aux = self._last[1], self._last[2]  # solve ended here: its last Jacobian
        else:
            _, jac, aux = self._residual_and_jacobian(w, values, data)
        return -np.linalg.solve(jac, self.parameter_columns(w, values, data, names, aux))
