r"""Gradient-based design: choose parameters (intersection angles, ``w/t``) so that an
equilibrium or a special point does what a user wants.

The pieces (problem / algorithm / options kept apart, as in BifurcationKit):

* :class:`Bounded` -- a box constraint by reparametrisation: the optimiser moves
  ``z in R`` and the parameter is ``lo + (hi - lo) sigmoid(z)``, so every iterate is
  inside ``(lo, hi)`` (angles stay on the branch being designed).
* :class:`Design` -- what is designed: the :class:`continuation.Problem`, the names
  of the design parameters and their bounds, the fixed parameter values, the
  objective ``J(u, p)`` (a JAX function of the equilibrium and the parameters), and
  which solve gives ``u``: an equilibrium (:func:`continuation.implicit.equilibrium`)
  or a special point (:func:`continuation.implicit.special_point`, ``u`` the
  augmented unknowns, ``u[-1]`` the point's parameter). Gradients
  ``dJ/dz = J_u du*/dz + J_p dp/dz`` come from forward mode over the implicit
  solve (one tangent per design parameter, no unrolled Newton).
* :func:`minimize` -- an optax loop: the optimiser (default L-BFGS,
  :func:`optax.lbfgs` without its in-graph line search) proposes a step, a
  backtracking (Armijo) search in Python accepts it only where the solve converges
  and ``J`` decreases, the accepted equilibrium becomes the next warm start. A
  progress callback sees every iteration; the :class:`History` (loss, parameters,
  gradient norm, step, Newton iterations, time) can be saved to HDF5.

Objective helpers: :func:`squared_distance` (node positions to targets), and the
loss of a special point at a wanted value is ``(u[-1] - target)^2``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import uuid
from collections.abc import Callable, Mapping
from typing import Any

import h5py
import jax
import jax.numpy as jnp
import numpy as np
import optax

from continuation.implicit import equilibrium
from continuation.problem import Problem, ProblemError
from rodnet.errors import RodnetError

__all__ = ["Bounded", "Design", "DesignError", "History", "minimize", "load_history", "squared_distance",
           "HISTORY_FORMAT"]

HISTORY_FORMAT = "rodnet-design-history"
HISTORY_VERSION = 1


class DesignError(RodnetError, ValueError):
    """A design that cannot be run (bad bounds, unknown parameter, failed solve), with the reason."""


@dataclasses.dataclass(frozen=True)
class Bounded:
    """The open interval ``(lo, hi)`` as the image of ``lo + (hi - lo) sigmoid(z)``."""

    lo: float
    hi: float

    def __post_init__(self):
        lo, hi = float(self.lo), float(self.hi)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise DesignError(f"bounds need finite lo < hi, got ({self.lo!r}, {self.hi!r})")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def value(self, z):
        """``lo + (hi - lo) sigmoid(z)`` (traced)."""
        return self.lo + (self.hi - self.lo) * jax.nn.sigmoid(z)

    def latent(self, value: float) -> float:
        """The ``z`` of ``value`` (inside the bounds, else :class:`DesignError`)."""
        v = float(value)
        if not self.lo < v < self.hi:
            raise DesignError(f"start value {v!r} is not inside the bounds ({self.lo!r}, {self.hi!r})")
        t = (v - self.lo) / (self.hi - self.lo)
        return math.log(t / (1.0 - t))


def squared_distance(points, targets):
    """``sum |points - targets|^2`` over all rows (``(k, 3)`` each): a shape-fit loss."""
    return jnp.sum((jnp.asarray(points) - jnp.asarray(targets)) ** 2)


@dataclasses.dataclass(frozen=True, eq=False)
class Design:
    """A design problem.

    Attributes:
        problem: the :class:`Problem` whose solution is designed (for a special
            point: the augmented problem of :func:`continuation.implicit.special_point_inputs`).
        names: the design parameters, a subset of ``problem.params``.
        bounds: one :class:`Bounded` per name.
        objective: ``J(u, p) -> scalar`` (JAX), ``u`` the solution, ``p`` the full
            parameter dict (design parameters and fixed ones, plus data).
        fixed: values of the other parameters (``{name: float}``; default: the problem's).
        data: data arrays for the problem (e.g. bordering vectors of a special point).
        tol, max_iter: Newton settings of the implicit solve.
        host: optional host solver of a special point
            (:class:`continuation.host_special.HostSpecialPoint` of the base problem): then
            ``u`` and ``du/dp`` come from its Newton solve and implicit derivative on the
            base problem's compiled continuation kernels, and ``problem`` (the augmented
            problem) only names the parameters; see :meth:`evaluate`.
    """

    problem: Problem
    names: tuple[str, ...]
    bounds: tuple[Bounded, ...]
    objective: Callable[[jax.Array, dict], jax.Array]
    fixed: Mapping[str, float] = dataclasses.field(default_factory=dict)
    data: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    tol: float = 1e-11
    max_iter: int = 30
    host: Any = None
    _cache: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "bounds", tuple(self.bounds))
        if not self.names:
            raise DesignError("a design needs at least one design parameter")
        if len(self.bounds) != len(self.names):
            raise DesignError(f"{len(self.names)} design parameters but {len(self.bounds)} bounds")
        for name in self.names:
            if name not in self.problem.params:
                raise DesignError(f"unknown design parameter {name!r}; the problem has "
                                  f"{', '.join(sorted(self.problem.params))}")
            if name in self.problem.free_params:
                raise DesignError(f"{name!r} is an unknown of this problem (its solution), not a design parameter")
        try:
            self.problem.param_values(self.fixed)
        except ProblemError as error:
            raise DesignError(str(error)) from None

    # -- maps ---------------------------------------------------------------------------
    def latent(self, values: Mapping[str, float]) -> np.ndarray:
        """The optimiser's ``z`` of design-parameter ``values`` (``{name: float}``)."""
        missing = [n for n in self.names if n not in values]
        if missing:
            raise DesignError(f"start values missing for {missing}")
        return np.array([b.latent(values[n]) for n, b in zip(self.names, self.bounds)])

    def values(self, z) -> dict[str, float]:
        """Design-parameter values ``{name: float}`` of ``z``."""
        return {n: float(b.value(zi)) for n, b, zi in zip(self.names, self.bounds, np.asarray(z))}

    def inputs(self, z) -> dict:
        """The residual's input dict at ``z`` (traced in ``z``)."""
        base = self.problem.inputs(self.problem.param_values(self.fixed), self.data or None)
        for i, (n, b) in enumerate(zip(self.names, self.bounds)):
            base[n] = b.value(z[i])
        return base

    # -- evaluation ---------------------------------------------------------------------
    def _objective(self):
        if "objective" not in self._cache:
            self._cache["objective"] = jax.jit(self.objective)
        return self._cache["objective"]

    def evaluate(self, z, u_guess):
        """``(J, dJ/dz, u, converged, newton iterations)`` at ``z`` from the warm start ``u_guess``.

        ``dJ/dz`` by forward mode over the implicit solve (``len(z)`` tangents); with a
        ``host`` solver, ``dJ/dz_i = (J_u du*/dp_i) dp_i/dz_i + dJ/dz_i|_u`` with ``du*/dp``
        from the host solver's implicit derivative (``-R_w^{-1} R_p``).
        """
        if self.host is not None:
            return self._evaluate_host(z, u_guess)
        objective = self._objective()

        def f(zz):
            sol = equilibrium(self.problem, u_guess, self.inputs(zz), tol=self.tol, max_iter=self.max_iter)
            value = objective(sol.u, self.inputs(zz))
            return value, (value, sol.u, sol.converged, sol.iterations)

        grad, (value, u, conv, its) = jax.jacfwd(f, has_aux=True)(jnp.asarray(z, dtype=jnp.float64))
        return float(value), np.asarray(grad), np.asarray(u), bool(conv > 0.5), int(its)

    def _evaluate_host(self, z, u_guess):
        z = np.asarray(z, dtype=np.float64)
        if "objective_grads" not in self._cache:
            def value_and_grads(u, zz):
                return jax.value_and_grad(lambda u_, z_: self.objective(u_, self.inputs(z_)), argnums=(0, 1))(u, zz)

            self._cache["objective_grads"] = jax.jit(value_and_grads)
        values = {**self.problem.param_values(self.fixed), **self.values(z)}
        sol = self.host.solve(u_guess, values, self.data, tol=self.tol, max_iter=self.max_iter)
        value, (j_u, j_z) = self._cache["objective_grads"](jnp.asarray(sol.w), jnp.asarray(z))
        grad = np.asarray(j_z, dtype=np.float64).copy()
        if sol.converged:
            dw_dp = self.host.derivative(sol.w, values, self.data, self.names)
            # dp_i/dz_i of lo + (hi - lo) sigmoid(z_i)
            sig = 1.0 / (1.0 + np.exp(-z))
            dp_dz = np.array([(b.hi - b.lo) for b in self.bounds]) * sig * (1.0 - sig)
            grad += (np.asarray(j_u) @ dw_dp) * dp_dz
        return float(value), grad, np.asarray(sol.w), sol.converged, int(sol.iterations)


@dataclasses.dataclass
class History:
    """Iterations of :func:`minimize`: one entry per accepted iterate (the start is entry 0).

    Attributes:
        names: design parameter names; ``units``: their units (``"rad"`` for angles).
        loss, grad_norm, step, newton_iterations, time: lists of floats (``time`` in s since the start).
        params: ``{name: [values]}`` (radians for angles).
        status: ``"running"``, ``"converged: <why>"`` or ``"stopped: <why>"``.
        u: the final solution; ``info``: JSON-able description of the study.
    """

    names: tuple[str, ...]
    units: dict[str, str]
    loss: list = dataclasses.field(default_factory=list)
    grad_norm: list = dataclasses.field(default_factory=list)
    step: list = dataclasses.field(default_factory=list)
    newton_iterations: list = dataclasses.field(default_factory=list)
    time: list = dataclasses.field(default_factory=list)
    params: dict = dataclasses.field(default_factory=dict)
    status: str = "running"
    u: np.ndarray | None = None
    info: dict = dataclasses.field(default_factory=dict)

    @property
    def iterations(self) -> int:
        return max(len(self.loss) - 1, 0)

    def final(self) -> dict[str, float]:
        return {n: self.params[n][-1] for n in self.names}

    def append(self, loss, grad_norm, step, its, t, values):
        self.loss.append(float(loss))
        self.grad_norm.append(float(grad_norm))
        self.step.append(float(step))
        self.newton_iterations.append(int(its))
        self.time.append(float(t))
        for n in self.names:
            self.params.setdefault(n, []).append(float(values[n]))

    def save(self, path: str) -> None:
        """Write the history to ``path`` (HDF5), atomically: a new file is written beside the
        target and renamed over it, so ``path`` is always either the old or the new, complete, file."""
        directory = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(directory):
            raise DesignError(f"cannot save the design history: directory {directory} does not exist")
        tmp = os.path.join(directory, f".{os.path.basename(path)}.{uuid.uuid4().hex[:12]}.tmp")
        try:
            with h5py.File(tmp, "w") as f:
                f.attrs["format"] = HISTORY_FORMAT
                f.attrs["format_version"] = np.int64(HISTORY_VERSION)
                f.attrs["status"] = self.status
                f.attrs["names"] = json.dumps(list(self.names))
                f.attrs["info"] = json.dumps(self.info)
                for key in ("loss", "grad_norm", "step", "time"):
                    f.create_dataset(key, data=np.asarray(getattr(self, key), dtype=np.float64))
                f.create_dataset("newton_iterations", data=np.asarray(self.newton_iterations, dtype=np.int64))
                g = f.create_group("params")
                for n in self.names:
                    d = g.create_dataset(n, data=np.asarray(self.params.get(n, []), dtype=np.float64))
                    d.attrs["units"] = self.units.get(n, "")
                if self.u is not None:
                    f.create_dataset("u", data=np.asarray(self.u, dtype=np.float64))
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


def load_history(path: str) -> History:
    """Read a :class:`History` saved by :meth:`History.save` (:class:`DesignError` for another file)."""
    try:
        f = h5py.File(path, "r")
    except (OSError, FileNotFoundError) as error:
        raise DesignError(f"cannot read the design history {path}: {error}") from None
    with f:
        fmt = f.attrs.get("format")
        fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
        if fmt != HISTORY_FORMAT:
            raise DesignError(f"{path} is not a rodnet design history (format {fmt!r}, expected {HISTORY_FORMAT!r})")
        names = tuple(json.loads(f.attrs["names"]))
        h = History(names=names, units={n: str(f["params"][n].attrs["units"]) for n in names})
        for key in ("loss", "grad_norm", "step", "time"):
            setattr(h, key, [float(v) for v in f[key][()]])
        h.newton_iterations = [int(v) for v in f["newton_iterations"][()]]
        h.params = {n: [float(v) for v in f["params"][n][()]] for n in names}
        h.status = str(f.attrs["status"])
        h.info = json.loads(f.attrs["info"])
        h.u = np.asarray(f["u"][()]) if "u" in f else None
    return h


def minimize(design: Design, start: Mapping[str, float], u_guess, *, optimizer=None, max_iter: int = 100,
             gtol: float = 1e-10, ftol: float = 0.0, max_backtracks: int = 20, armijo: float = 1e-4,
             callback: Callable[[int, History], None] | None = None, save_to: str | None = None,
             info: Mapping[str, Any] | None = None) -> History:
    """Minimise ``design.objective`` over the design parameters from ``start`` with optax.

    Args:
        design: the :class:`Design`.
        start: start values of the design parameters (``{name: float}``, inside the bounds).
        u_guess: a solution (or a close guess) at ``start``: Newton's first warm start.
        optimizer: an optax ``GradientTransformation`` acting on ``z``; default
            ``optax.lbfgs(learning_rate=1.0, linesearch=None)`` (its step is scaled by the
            backtracking search here, where a failed solve can be refused).
        max_iter: iteration limit.
        gtol: stop when ``|dJ/dz|_inf <= gtol``; ``ftol``: stop when ``J <= ftol``.
        max_backtracks: halvings of a step before giving up (status ``"stopped: ..."``).
        armijo: sufficient-decrease constant of the search.
        callback: ``callback(iteration, history)`` after every accepted iterate (progress).
        save_to: an HDF5 path; the history is saved (atomically) after every iterate.
        info: JSON-able description stored with the history.

    Returns:
        The :class:`History`; ``history.u`` is the final solution.

    Raises:
        DesignError: if the solve does not converge at ``start``.
    """
    opt = optimizer if optimizer is not None else optax.lbfgs(learning_rate=1.0, linesearch=None)
    z = jnp.asarray(design.latent(start))
    units = {n: design.problem.units.get(n, "") for n in design.names}
    hist = History(names=design.names, units=units, info=dict(info or {}))
    t0 = time.perf_counter()
    value, grad, u, ok, its = design.evaluate(z, u_guess)
    if not ok:
        raise DesignError(f"the solve did not converge at the start {dict(start)}; give a solution there as u_guess")
    hist.u = u
    hist.append(value, np.max(np.abs(grad)), 0.0, its, time.perf_counter() - t0, design.values(z))
    state = opt.init(z)
    # one compiled update: run eagerly, L-BFGS's few dozen small operations were each compiled
    # (or read back from the persistent cache) in every process
    update = jax.jit(opt.update)
    if save_to:
        hist.save(save_to)
    if callback:
        callback(0, hist)
    for it in range(1, int(max_iter) + 1):
        if np.max(np.abs(grad)) <= gtol:
            hist.status = f"converged: |grad| <= {gtol:g}"
            break
        if value <= ftol:
            hist.status = f"converged: loss <= {ftol:g}"
            break
        updates, state = update(jnp.asarray(grad), state, z)
        d = np.asarray(updates)
        slope = float(np.dot(grad, d))
        if not slope < 0:  # not a descent direction: steepest descent instead
            d = -grad
            slope = -float(np.dot(grad, grad))
        step, accepted = 1.0, False
        for _ in range(int(max_backtracks) + 1):
            z_try = z + step * d
            v_try, g_try, u_try, ok_try, its_try = design.evaluate(z_try, u)
            if ok_try and math.isfinite(v_try) and v_try <= value + armijo * step * slope:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            hist.status = f"stopped: no decrease after {max_backtracks} step halvings (loss {value:.3g})"
            break
        z, value, grad, u = jnp.asarray(z_try), v_try, g_try, u_try
        hist.u = u
        hist.append(value, np.max(np.abs(grad)), step, its_try, time.perf_counter() - t0, design.values(z))
        if save_to:
            hist.save(save_to)
        if callback:
            callback(it, hist)
    else:
        hist.status = f"stopped: {max_iter} iterations (loss {value:.3g})"
    if hist.status == "running":
        hist.status = "converged"
    if save_to:
        hist.save(save_to)
    return hist
