"""A scene: a :class:`continuation.problem.Problem` plus what a user and a renderer need."""

from __future__ import annotations

import dataclasses
import functools
import inspect
from collections.abc import Callable, Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from continuation.problem import Problem, as_param_dict
from rodnet.rotations import directors
from rodnet.shooting import Shooting, ShootingOptions
from rodnet.strip import SLICE_Q, SLICE_X

__all__ = ["Scene", "DEFAULT_OPTIONS", "takes_shooting_options"]

# Continuation settings that work for the strip scenes (steps in the norm of (u, gamma)).
DEFAULT_OPTIONS = dict(ds=0.05, ds_min=1e-6, ds_max=0.5, tol=1e-12, max_points=1500, locate_tol=1e-8)


def takes_shooting_options(default: ShootingOptions | Callable[[dict[str, Any]], ShootingOptions]):
    """Let a builder with the keyword-only parameter ``shooting_options: ShootingOptions`` also
    take that value's fields (``segments``, ``steps``, ``solver``, ``method``) as keywords.

    Those keywords are how the command line and a stored scene description spell the
    settings, so ``bigon(2.0, segments=8)`` is ``bigon(2.0, shooting_options=
    ShootingOptions(segments=8))``. A field given (not ``None``) replaces that field of
    ``shooting_options``; without ``shooting_options`` the builder's own ``default`` is used,
    either a :class:`ShootingOptions` or ``default(arguments)`` where the scene's default
    depends on its other arguments (``arguments``: the builder's parameters as bound, with
    their defaults). The built function's signature lists the fields, so that
    :func:`inspect.signature` (which the scene registry checks options against) sees them.
    """

    def decorate(builder: Callable) -> Callable:
        signature = inspect.signature(builder)
        if "shooting_options" not in signature.parameters:
            raise TypeError(f"{builder.__qualname__} has no keyword parameter shooting_options")
        fields = [inspect.Parameter(f, inspect.Parameter.KEYWORD_ONLY, default=None) for f in ShootingOptions.FIELDS]
        params = [p.replace(default=None) if p.name == "shooting_options" else p
                  for p in signature.parameters.values()]
        var_keyword = [p for p in params if p.kind is inspect.Parameter.VAR_KEYWORD]
        params = [p for p in params if p.kind is not inspect.Parameter.VAR_KEYWORD] + fields + var_keyword

        @functools.wraps(builder)
        def build(*args, **kwargs):
            given = {f: kwargs.pop(f) for f in ShootingOptions.FIELDS if f in kwargs}
            options = kwargs.pop("shooting_options", None)
            if options is None:
                if isinstance(default, ShootingOptions):
                    options = default
                else:
                    bound = signature.bind_partial(*args, **kwargs)
                    bound.apply_defaults()
                    options = default(dict(bound.arguments))
            if not isinstance(options, ShootingOptions):
                raise TypeError(f"shooting_options must be a ShootingOptions, got {type(options).__name__}")
            given = {f: v for f, v in given.items() if v is not None}
            return builder(*args, shooting_options=options.replace(**given) if given else options, **kwargs)

        build.__signature__ = signature.replace(parameters=params)
        return build

    return decorate


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """A built scene.

    Attributes:
        name: scene name (``"bigon"``, ...).
        problem: the :class:`Problem` (residual, structured jacobian, measures, units,
            description).
        shooting: the :class:`rodnet.shooting.Shooting` system behind it.
        start_fn: the scene's start solution builder (see :meth:`start`).
        extras_fn: ``(u, p) -> {name: array}``, traced, extra scene-specific entries
            for :meth:`describe` (e.g. a node position).
    """

    name: str
    problem: Problem
    shooting: Shooting
    start_fn: Callable[..., jax.Array]
    extras_fn: Callable[[jax.Array, Mapping], dict] | None = None
    _jitted: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    def jitted(self, name: str, fn: Callable | None = None) -> Callable:
        """A cached ``jax.jit`` of ``fn`` (default ``self.shooting.<name>``, e.g. ``"sample"``)."""
        if name not in self._jitted:
            self._jitted[name] = jax.jit(fn if fn is not None else getattr(self.shooting, name))
        return self._jitted[name]

    def start(self, *args, **kwargs) -> jax.Array:
        """A start solution ``u0`` (float64 ``(n,)``); arguments are scene specific."""
        return self.start_fn(*args, **kwargs)

    def params(self, **overrides: float) -> dict[str, jax.Array]:
        """Parameter dict (float64 scalars) from the defaults and ``overrides`` (radians for angles)."""
        return as_param_dict(self.problem.param_values(overrides))

    def centerlines(self, u, p, n_samples: int = 65):
        """Centerline positions and width directors ``d1`` at ``n_samples`` equally spaced
        ``s in [0, 1]`` of every strip: ``(X (K, n_samples, 3), d1 (K, n_samples, 3))``,
        NumPy float64 (strip order of the network)."""
        s = jnp.linspace(0.0, 1.0, int(n_samples))
        # a picture needs no fast kernel: the tableau with its stages in a loop ("rolled") gives
        # the same numbers and compiles in about half the time of the unrolled stages
        integrator = dataclasses.replace(self.shooting.integrator, method="rolled")
        drawing = dataclasses.replace(self.shooting, integrator=integrator)
        ys = self.jitted("draw_sample", drawing.sample)(jnp.asarray(u, dtype=jnp.float64), as_param_dict(p), s)
        X = ys[..., SLICE_X]
        d1 = directors(ys[..., SLICE_Q])[..., :, 0]
        return np.asarray(X), np.asarray(d1)

    def _summary(self, u, p):
        measures = self.problem.eval_measures(u, p)
        rmax = jnp.max(jnp.abs(self.problem.residual(u, p)))
        extras = self.extras_fn(u, p) if self.extras_fn is not None else {}
        return measures, rmax, extras

    def describe(self, u, p) -> dict[str, Any]:
        """A JSON-able summary (one compiled call): parameters and measures (angles also in
        degrees, ``<name>_deg``), the residual max-norm ``residual_max`` and scene extras."""
        u = jnp.asarray(u, dtype=jnp.float64)
        p = as_param_dict(p)
        measures, rmax, extras = self.jitted("summary", self._summary)(u, p)
        out: dict[str, Any] = {"scene": self.name}
        for k, v in list(p.items()) + list(measures.items()):
            out[k] = float(v)
            if self.problem.is_angle(k):
                out[f"{k}_deg"] = float(np.degrees(float(v)))
        out["residual_max"] = float(rmax)
        for k, v in extras.items():
            v = np.asarray(v)
            out[k] = float(v) if v.ndim == 0 else v.tolist()
        return out
