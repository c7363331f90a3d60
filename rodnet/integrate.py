r"""Fixed-step explicit Runge--Kutta flow maps of one segment, and their Jacobians.

A segment ``[s0, s1]`` of a strip is integrated with ``steps`` equal steps of a
diffrax explicit Runge--Kutta method (default ``diffrax.Dopri8``, order 8;
``"tsit5"`` and ``"dopri5"`` selectable). With a fixed step count the flow map

.. math::  \Phi(y_0, \mu) = y(s_1; y_0, \mu)

is a smooth function of ``(y0, mu)`` (the same arithmetic for every input), so
Newton and continuation see a smooth residual. Its Jacobian
``[dPhi/dy0 | dPhi/dmu]`` (shape ``(n, n+1)``) is forward-mode autodiff of the
discrete map, organised as the variational system (:func:`variational`,
:meth:`Integrator.flow_and_jacobian`; equal to ``jax.jacfwd`` of the flow to
rounding, ~4x faster). Everything is ``vmap``-ped over all segments of all strips.

Three drivers of the *same* diffrax method (``Integrator.method``), each a
``lax.scan`` over the steps, all equal to ``diffrax.diffeqsolve`` on the same
steps to rounding (:meth:`Integrator.flow_diffeqsolve`, the reference):

* ``"tableau"`` (default): the solver's Butcher tableau (``solver.tableau``:
  ``a_lower``, ``b_sol``; all three methods are FSAL, so ``s-1`` vector-field
  calls per step) with the stages unrolled in the scan body. Fastest to run,
  slowest to compile.
* ``"rolled"``: the same tableau with the stages in a ``lax.fori_loop``.
* ``"step"``: ``solver.step`` called in the scan body (diffrax runs its stages
  in an inner ``while_loop``; ``scan_kind="lax"`` so that forward mode works).
  Fastest to compile.

Their cost per segment (flow, and flow with Jacobian) is compared in
docs/findings/integrate.md.

A vector field here has the signature ``vf(y, mu, args) -> dy/ds``
(autonomous; ``y`` any PyTree of arrays, ``args`` any PyTree, e.g.
:class:`rodnet.strip.StripParams`).
"""

from __future__ import annotations

import dataclasses

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

__all__ = ["SOLVERS", "METHODS", "make_solver", "variational", "Integrator"]

SOLVERS = {"dopri8": diffrax.Dopri8, "tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5}
METHODS = ("tableau", "rolled", "step")


def make_solver(name: str):
    """The diffrax solver instance for ``name`` in :data:`SOLVERS` (``scan_kind="lax"``,
    forward-mode differentiable through ``solver.step``)."""
    try:
        cls = SOLVERS[name.lower()]
    except (KeyError, AttributeError):
        raise ValueError(f"unknown solver {name!r}; choose one of {', '.join(SOLVERS)}") from None
    return cls(scan_kind="lax")


def _term(vf):
    return diffrax.ODETerm(lambda t, y, args: vf(y, args[0], args[1]))


def _combine(y, h, coeffs, ks):
    """``y + h * sum_j coeffs[j] ks[j]`` for PyTree states (one ``tensordot`` per leaf)."""
    c = jnp.asarray(coeffs)
    return jax.tree_util.tree_map(lambda v, *k: v + h * jnp.tensordot(c, jnp.stack(k), 1), y, *ks)


def _prepend(y0, ys):
    return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b], axis=0), y0, ys)


def variational(vf):
    """The vector field of the pair ``(y, Z)``: ``(f(y, mu), [f_y | f_mu] [Z; e_mu])``.

    ``Z`` has shape ``(n, n+1)``; its columns are tangents of ``y`` with respect to
    ``(y0, mu)`` (the last one also moves ``mu``). Each is pushed through ``f`` by
    ``jax.jvp``, batched over the columns with ``vmap``; the primal is evaluated once.
    """

    def vf_aug(state, mu, args):
        y, Z = state
        n1 = Z.shape[1]
        dmu = jnp.zeros((n1,), Z.dtype).at[n1 - 1].set(1.0)
        f = lambda yy, mm: vf(yy, mm, args)  # noqa: E731
        fy, dZ = jax.vmap(lambda dy, dm: jax.jvp(f, (y, mu), (dy, dm)), in_axes=(1, 0), out_axes=(None, 1))(
            Z, dmu
        )
        return fy, dZ

    return vf_aug


@dataclasses.dataclass(frozen=True)
class Integrator:
    """Fixed-step integration settings (hashable; safe as a static argument).

    Attributes:
        solver: ``"dopri8"`` (default), ``"tsit5"`` or ``"dopri5"``.
        steps: equal steps per segment (default 8).
        method: ``"tableau"`` (default, unrolled stages), ``"rolled"`` (stages in a
            ``fori_loop``) or ``"step"`` (``solver.step`` in the scan); same numbers
            to rounding.
    """

    solver: str = "dopri8"
    steps: int = 8
    method: str = "tableau"

    def __post_init__(self):
        make_solver(self.solver)
        object.__setattr__(self, "solver", self.solver.lower())
        if not isinstance(self.steps, (int, np.integer)) or isinstance(self.steps, bool) or self.steps < 1:
            raise ValueError(f"steps per segment must be a positive integer, got {self.steps!r}")
        object.__setattr__(self, "steps", int(self.steps))
        if self.method not in METHODS:
            raise ValueError(f"unknown integration method {self.method!r}; choose one of {', '.join(METHODS)}")

    def to_json(self) -> dict:
        return {"solver": self.solver, "steps": self.steps, "method": self.method}

    # -- one segment --------------------------------------------------------------
    def flow(self, vf, y0, mu, s0, s1, args):
        """``y(s1)`` from ``y(s0) = y0``: float64 ``(n,)``. ``s0, s1`` scalars (traced ok)."""
        return self.path(vf, y0, mu, s0, s1, args, keep=False)

    def path(self, vf, y0, mu, s0, s1, args, keep: bool = True):
        """All step states ``(steps+1, n)`` including ``y0`` (``keep=True``) or the end state ``(n,)``."""
        if self.method == "tableau":
            return self._path_tableau(vf, y0, mu, s0, s1, args, keep)
        if self.method == "rolled":
            return self._path_rolled(vf, y0, mu, s0, s1, args, keep)
        return self._path_step(vf, y0, mu, s0, s1, args, keep)

    def _tableau(self):
        tab = SOLVERS[self.solver].tableau
        rows = [np.asarray(r, dtype=np.float64) for r in tab.a_lower]
        b = np.asarray(tab.b_sol, dtype=np.float64)
        if not (tab.fsal and b[-1] == 0.0 and np.array_equal(rows[-1], b[:-1])):
            raise NotImplementedError(f"{self.solver}: only FSAL explicit tableaus are driven here")
        return rows, b

    def _path_tableau(self, vf, y0, mu, s0, s1, args, keep):
        rows, b = self._tableau()
        h = (s1 - s0) / self.steps
        vf = jax.jit(vf)  # traced once per body, not once per stage: ~5x less tracing under jvp/vmap

        def body(carry, _):
            y, f0 = carry
            ks = [f0]
            for row in rows[:-1]:  # stages 2 .. s-1 (the last stage is f(y1), reused)
                ks.append(vf(_combine(y, h, row, ks), mu, args))
            y1 = _combine(y, h, b[:-1], ks)
            return (y1, vf(y1, mu, args)), (y1 if keep else None)

        (y, _), ys = lax.scan(body, (y0, vf(y0, mu, args)), None, length=self.steps)
        return _prepend(y0, ys) if keep else y

    def _path_rolled(self, vf, y0, mu, s0, s1, args, keep):
        rows, b = self._tableau()
        ns = len(rows)  # stages computed per step: f0 (carried) + ns - 1 new ones
        A = np.zeros((ns, ns))
        for i, row in enumerate(rows[:-1]):
            A[i + 1, : i + 1] = row
        A, bb = jnp.asarray(A), jnp.asarray(b[:-1])
        h = (s1 - s0) / self.steps
        tmap = jax.tree_util.tree_map

        def body(carry, _):
            y, f0 = carry
            K = tmap(lambda v: jnp.zeros((ns,) + v.shape, v.dtype).at[0].set(v), f0)

            def stage(i, K):
                yi = tmap(lambda v, k: v + h * jnp.tensordot(A[i], k, 1), y, K)
                return tmap(lambda k, f: k.at[i].set(f), K, vf(yi, mu, args))

            K = lax.fori_loop(1, ns, stage, K)
            y1 = tmap(lambda v, k: v + h * jnp.tensordot(bb, k, 1), y, K)
            return (y1, vf(y1, mu, args)), (y1 if keep else None)

        (y, _), ys = lax.scan(body, (y0, vf(y0, mu, args)), None, length=self.steps)
        return _prepend(y0, ys) if keep else y

    def _path_step(self, vf, y0, mu, s0, s1, args, keep):
        solver = make_solver(self.solver)
        term = _term(vf)
        h = (s1 - s0) / self.steps
        a = (mu, args)
        state = solver.init(term, s0, s0 + h, y0, a)

        def body(carry, i):
            y, st = carry
            t0 = s0 + i * h
            y1, _, _, st, _ = solver.step(term, t0, t0 + h, y, a, st, made_jump=False)
            return (y1, st), (y1 if keep else None)

        (y, _), ys = lax.scan(body, (y0, state), jnp.arange(self.steps))
        return _prepend(y0, ys) if keep else y

    def flow_and_jacobian(self, vf, y0, mu, s0, s1, args):
        """``(y1, J)`` with ``J = [dy1/dy0 | dy1/dmu]`` of shape ``(n, n+1)``.

        Forward-mode autodiff of the discrete flow map, organised as the variational
        system: the same Runge--Kutta steps applied to the pair ``(y, Z)``, ``Z (n, n+1)``,
        ``Z(s0) = [I | 0]``, with ``(y, Z)' = (f, jvp(f, (y, mu), (Z, e_mu)))`` (the ``n+1``
        tangents batched by ``vmap`` over the columns of ``Z``). For an explicit RK method
        this *is* ``jax.jacfwd`` of :meth:`flow` (equal to rounding; tested), computed with
        the primal shared by all tangents -- about 4x faster than ``jacfwd`` here.
        """
        n = y0.shape[0]
        Z0 = jnp.concatenate([jnp.eye(n, dtype=y0.dtype), jnp.zeros((n, 1), y0.dtype)], axis=1)
        y1, Z1 = self.flow(variational(vf), (y0, Z0), mu, s0, s1, args)
        return y1, Z1

    def flow_and_jacobian_jacfwd(self, vf, y0, mu, s0, s1, args):
        """Reference for :meth:`flow_and_jacobian`: ``jax.jacfwd`` of :meth:`flow` w.r.t. ``(y0, mu)``."""
        n = y0.shape[0]

        def f(z):
            y1 = self.flow(vf, z[:n], z[n], s0, s1, args)
            return y1, y1

        z = jnp.concatenate([y0, jnp.asarray(mu, dtype=y0.dtype)[None]])
        J, y1 = jax.jacfwd(f, has_aux=True)(z)
        return y1, J

    def flow_diffeqsolve(self, vf, y0, mu, s0, s1, args):
        """Reference: the same fixed steps through ``diffrax.diffeqsolve``
        (``adjoint=diffrax.ForwardMode()`` so that ``jacfwd`` works)."""
        sol = diffrax.diffeqsolve(
            _term(vf),
            SOLVERS[self.solver](),
            t0=s0,
            t1=s1,
            dt0=(s1 - s0) / self.steps,
            y0=y0,
            args=(mu, args),
            stepsize_controller=diffrax.ConstantStepSize(),
            adjoint=diffrax.ForwardMode(),
            max_steps=self.steps,
            saveat=diffrax.SaveAt(t1=True),
        )
        return sol.ys[-1]

    # -- all segments at once -------------------------------------------------------
    def flows(self, vf, Y0, mu, s0, s1, args):
        """``vmap`` of :meth:`flow`: ``Y0 (S, n)``, ``mu, s0, s1 (S,)``, ``args`` leaves with
        leading axis ``S`` -> ``(S, n)``."""
        return jax.vmap(lambda y, m, a, b, r: self.flow(vf, y, m, a, b, r))(Y0, mu, s0, s1, args)

    def flows_and_jacobians(self, vf, Y0, mu, s0, s1, args):
        """``vmap`` of :meth:`flow_and_jacobian` -> ``(Y1 (S, n), J (S, n, n+1))``."""
        return jax.vmap(lambda y, m, a, b, r: self.flow_and_jacobian(vf, y, m, a, b, r))(
            Y0, mu, s0, s1, args
        )
