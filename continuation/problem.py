"""The problem: a smooth residual ``F(u, p) = 0`` written in JAX.

A :class:`Problem` holds

* ``residual(u, p) -> (n,)`` float64, with ``u`` of shape ``(n,)`` and ``p`` a
  dict ``{name: float64 scalar}`` of named parameters;
* ``params``: the default value of every parameter (a mapping name -> float);
* ``measures``: named scalar functions ``m(u, p)`` recorded at every point;
* ``units``: ``"rad"`` for angle-valued parameters/measures (files store
  radians, people read degrees), ``""`` otherwise;
* optionally ``jacobian(u, p) -> (n, n)``, a *structured* ``F_u`` (e.g. the
  shooting Jacobian assembled from per-segment flow maps). It must be derived
  by autodiff inside the problem; it is never a hand-derived formula. Without
  it, ``F_u = jax.jacfwd(residual)``. Optionally also
  ``residual_and_jacobian(u, p) -> (F, F_u)`` computing both from one pass (the
  shooting flow maps integrated once with their tangents); the corrector takes
  ``F`` from the same pass as ``F_u`` at each iterate (:meth:`Problem.linearize`),
  so that it needs no separate residual before its first update.
* ``data``: named arrays the residual reads from ``p`` like parameters but
  that are never continued or recorded per point (e.g. the bordering vectors
  of a minimally augmented system). They are traced inputs, so new values
  reuse the compiled kernels;
* ``description``: a JSON-able dict naming the problem and its settings. It is
  stored with each branch so that a branch can be rebuilt and resumed, and is
  compared on resume.

The continued parameter is chosen per trace; every other parameter is passed
to the compiled kernels as a traced float64 array, so changing any parameter
value never recompiles.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .errors import ProblemError

jax.config.update("jax_enable_x64", True)

__all__ = ["Problem", "ProblemError", "as_param_dict"]


def as_param_dict(values: Mapping[str, Any]) -> dict[str, jax.Array]:
    """Parameters as strongly typed float64 scalars.

    A Python float becomes a *weakly* typed array in JAX, and weak and strong
    types compile separately; converting through ``np.float64`` keeps one
    signature for every call.
    """
    return {k: jnp.asarray(np.float64(v)) for k, v in values.items()}


@dataclasses.dataclass(frozen=True, eq=False)
class Problem:
    """A residual ``F(u, p)`` with named parameters and measures.

    Attributes:
        residual: ``F(u, p) -> (n,)``, JAX-traceable, float64.
        n_unknowns: ``n``, the size of ``u``.
        params: default parameter values, ``{name: float}``.
        measures: ``{name: m(u, p) -> scalar}`` recorded along branches.
        units: ``{name: unit}`` for parameters and measures (``"rad"`` marks
            an angle). Missing names are unitless.
        jacobian: optional structured ``F_u(u, p) -> (n, n)``.
        description: JSON-able description (scene and settings).
        free_params: names of parameters that are carried as the *last*
            entries of ``u`` instead of being fixed (used by two-parameter
            continuation, where the first parameter becomes an unknown).
            Their values in ``p`` are ignored by the residual.
        data: named arrays passed in ``p`` (see the module docstring).
        describe_kernel: optional ``describe_kernel(u, params, kernel) -> dict``
            called at every located branch point with the kernel directions
            ``(n+1, m)`` (from the SVD of ``F_z``); its JSON-able result is stored
            in the special point's ``info`` (e.g. the symmetry of the mode).
        domains: ``{name: (lo, hi)}``, the closed interval where a parameter has
            a meaning (e.g. an intersection angle in ``[0, pi]``); front ends
            refuse values outside it. Parameters not named are unrestricted.
        residual_and_jacobian: optional ``(u, p) -> (F (n,), F_u (n, n))`` from one pass,
            equal to ``(residual, jacobian)`` to rounding (see :meth:`linearize`).
        kernel_key: optional string that identifies the traced computation of ``residual``,
            ``jacobian``, ``residual_and_jacobian`` and ``measures`` completely: two problems with
            equal keys must trace to the same programs. With it, the continuation kernels'
            lowered programs are kept on disk and a later process loads them instead of
            tracing (:mod:`continuation.exported`); ``None`` (the default) stores nothing. A
            problem derived from another (a phase condition, a locus) has its own residual and
            so no key unless it is given one.
    """

    residual: Callable[[jax.Array, dict], jax.Array]
    n_unknowns: int
    params: Mapping[str, float]
    measures: Mapping[str, Callable[[jax.Array, dict], jax.Array]] = dataclasses.field(
        default_factory=dict
    )
    units: Mapping[str, str] = dataclasses.field(default_factory=dict)
    jacobian: Callable[[jax.Array, dict], jax.Array] | None = None
    description: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    free_params: tuple[str, ...] = ()
    data: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    describe_kernel: Callable[[Any, dict, Any], Mapping[str, Any]] | None = None
    domains: Mapping[str, tuple[float, float]] = dataclasses.field(default_factory=dict)
    residual_and_jacobian: Callable[[jax.Array, dict], tuple[jax.Array, jax.Array]] | None = None
    kernel_key: str | None = None
    # Compiled kernels, one set per continued parameter (never part of equality).
    _kernels: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.n_unknowns, int) or self.n_unknowns < 1:
            raise ProblemError(f"n_unknowns must be a positive integer, got {self.n_unknowns!r}")
        for name, value in self.params.items():
            if not isinstance(name, str) or not name.isidentifier():
                raise ProblemError(f"parameter name {name!r} is not an identifier")
            if not math.isfinite(float(value)):
                raise ProblemError(f"parameter {name!r} has non-finite default {value!r}")
        if self.kernel_key is not None and not isinstance(self.kernel_key, str):
            raise ProblemError(f"kernel_key must be a string or None, got {type(self.kernel_key).__name__}")
        clash = set(self.params) & set(self.measures)
        if clash:
            raise ProblemError(f"names used both as parameter and measure: {sorted(clash)}")
        for name in self.data:
            if name in self.params or name in self.measures:
                raise ProblemError(f"data name {name!r} is also a parameter or measure name")
        for name in self.free_params:
            if name not in self.params:
                raise ProblemError(f"free parameter {name!r} is not among the parameters {sorted(self.params)}")
        for name, (lo, hi) in self.domains.items():
            if name not in self.params or not lo <= hi:
                raise ProblemError(f"domain of {name!r}: needs a parameter of that name and lo <= hi, got ({lo}, {hi})")
        try:
            json.dumps(dict(self.description))
        except TypeError as error:
            raise ProblemError(f"problem description is not JSON-serialisable: {error}") from None

    # -- parameters -------------------------------------------------------------------
    def check_param(self, name: str) -> None:
        """Raise a clear error unless ``name`` can be continued."""
        if name not in self.params:
            raise ProblemError(
                f"unknown parameter {name!r}; this problem has {', '.join(sorted(self.params))}"
            )
        if name in self.free_params:
            raise ProblemError(f"parameter {name!r} is an unknown of this problem and cannot be continued")

    def param_values(self, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """Default parameters updated by ``overrides`` (unknown names refused)."""
        values = {k: float(v) for k, v in self.params.items()}
        for k, v in (overrides or {}).items():
            if k not in values:
                raise ProblemError(f"unknown parameter {k!r}; this problem has {', '.join(sorted(values))}")
            v = float(v)
            if not math.isfinite(v):
                raise ProblemError(f"parameter {k!r} must be finite, got {v!r}")
            values[k] = v
        return values

    def inputs(self, values: Mapping[str, float], data: Mapping[str, Any] | None = None) -> dict:
        """The ``p`` the residual receives: float64 scalars for ``values`` plus the data arrays.

        ``data`` overrides entries of ``self.data`` (same names and shapes).
        """
        arrays = dict(self.data)
        for k, v in (data or {}).items():
            if k not in arrays:
                raise ProblemError(f"unknown data {k!r}; this problem has data {sorted(arrays) or 'none'}")
            arrays[k] = v
        out = as_param_dict(values)
        for k, v in arrays.items():
            out[k] = jnp.asarray(np.asarray(v, dtype=np.float64))
        return out

    def with_free_params(self, u: jax.Array, p: Mapping[str, jax.Array]) -> dict:
        """``p`` with each free parameter replaced by its entry at the end of ``u``."""
        if not self.free_params:
            return dict(p)
        k = len(self.free_params)
        q = dict(p)
        for i, name in enumerate(self.free_params):
            q[name] = u[self.n_unknowns - k + i]
        return q

    # -- derivatives ------------------------------------------------------------------
    def jac_u(self, u: jax.Array, p: dict) -> jax.Array:
        """``F_u(u, p)``, shape ``(n, n)``: the structured Jacobian or ``jacfwd``."""
        if self.jacobian is not None:
            return self.jacobian(u, p)
        return jax.jacfwd(self.residual, argnums=0)(u, p)

    def linearize(self, u: jax.Array, p: dict) -> tuple[jax.Array, jax.Array]:
        """``(F(u, p), F_u(u, p))``, shapes ``(n,)`` and ``(n, n)``, from one pass where the
        problem allows it: its ``residual_and_jacobian``; else ``jacfwd`` of the residual with
        the residual as auxiliary output (one primal for all tangents); a structured
        ``jacobian`` without ``residual_and_jacobian`` is evaluated beside the residual."""
        if self.residual_and_jacobian is not None:
            return self.residual_and_jacobian(u, p)
        if self.jacobian is not None:
            return self.residual(u, p), self.jacobian(u, p)

        def both(v):
            f = self.residual(v, p)
            return f, f

        jac, f = jax.jacfwd(both, has_aux=True)(u)
        return f, jac

    def eval_measures(self, u: jax.Array, p: dict) -> dict[str, jax.Array]:
        return {name: jnp.asarray(m(u, p), dtype=jnp.float64) for name, m in self.measures.items()}

    def is_angle(self, name: str) -> bool:
        return self.units.get(name, "") == "rad"
