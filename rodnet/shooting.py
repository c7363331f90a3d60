r"""Multiple shooting for a strip network, with a structured Jacobian.

Each of the ``K`` strips is cut into ``M`` equal segments
``[m/M, (m+1)/M]``, ``m = 0..M-1``. Unknown vector ``u`` (float64, length
``n = 13 K M + K + n_node``), in this order:

1. ``Y[k, m, :]`` -- the 13 states at the start of segment ``m`` of strip ``k``,
   flattened C-order from shape ``(K, M, 13)`` (index ``(k M + m) 13 + i``);
2. ``mu[k]`` -- the dummy parameter of strip ``k`` (index ``13 K M + k``);
3. the nodes' own unknowns (e.g. Euler angles) in node order
   (index ``13 K M + K + j``, names ``Network.node_unknown_names()``).

Residual ``F(u, p)`` (same length ``n``), in this order:

1. continuity ``Phi_{k,m-1}(Y[k, m-1], mu_k) - Y[k, m]`` for ``m = 1..M-1``,
   flattened from ``(K, M-1, 13)``;
2. the node conditions ``G(Y[:, 0, :], Phi_{:, M-1}, node_u, p)``
   (:meth:`rodnet.network.Network.node_conditions`), ``14 K + n_node`` rows.

``Phi_{k,m}`` is the fixed-step flow map of segment ``m`` of strip ``k``
(:class:`rodnet.integrate.Integrator`); all ``K M`` segments are integrated in
one ``vmap``-ped call. The structured Jacobian ``F_u`` is assembled from the
per-segment flow Jacobians ``[dPhi/dY | dPhi/dmu]`` (``13 x 14`` each: 14
forward-mode tangents per segment through the same Runge--Kutta steps,
:meth:`rodnet.integrate.Integrator.flow_and_jacobian`) and ``jax.jacfwd`` of
the node conditions ``G`` alone (no integration):

* continuity rows of ``(k, m)``: ``dPhi/dY`` at columns of ``Y[k, m-1]``,
  ``dPhi/dmu`` at column ``mu_k``, ``-I`` at columns of ``Y[k, m]``;
* node rows: ``dG/dY0`` at columns ``Y[k, 0]``, ``dG/dY1 . dPhi_{k,M-1}/dY`` at
  columns ``Y[k, M-1]``, ``dG/dY1 . dPhi_{k,M-1}/dmu`` at column ``mu_k``,
  ``dG/dnode`` at the node columns.

Parameters stay in ``p`` (traced); nothing continuous is static.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping
from typing import Any, ClassVar

import diffrax
import equinox
import jax
import jax.numpy as jnp
import numpy as np

from continuation.exported import source_digest
from continuation.problem import Problem
from rodnet.integrate import Integrator
from rodnet.network import Network, NetworkError
from rodnet.strip import N_STATES, STATE_NAMES, StripParams, energy_density, rhs, rhs_with_energy

__all__ = ["Shooting", "ShootingOptions"]

NS = N_STATES


def _repeat(sp: StripParams, M: int) -> StripParams:
    return jax.tree_util.tree_map(lambda v: jnp.repeat(v, M, axis=0), sp)


def _checked_segments(segments) -> int:
    """``segments`` as an ``int``, or :class:`NetworkError` unless it is a positive integer."""
    if not isinstance(segments, (int, np.integer)) or isinstance(segments, bool) or segments < 1:
        raise NetworkError(f"segments per strip must be a positive integer, got {segments!r}")
    return int(segments)


@dataclasses.dataclass(frozen=True)
class ShootingOptions:
    """How a scene discretises its strips: the settings of its :class:`Shooting` system.

    One value that a scene builder takes and passes on (to the scenes and states it is
    built from), and whose fields a scene's description stores flat
    (``{"segments": 4, "steps": 8, "solver": "dopri8", "method": "tableau", ...}``).
    Checked when made: the same errors as :class:`Shooting` and
    :class:`rodnet.integrate.Integrator` give.

    Attributes:
        segments: ``M`` shooting segments per strip (a positive integer).
        steps: equal Runge--Kutta steps per segment (a positive integer).
        solver: ``"dopri8"`` | ``"tsit5"`` | ``"dopri5"`` (stored lower case).
        method: ``"tableau"`` | ``"rolled"`` | ``"step"`` (:mod:`rodnet.integrate`).
    """

    segments: int = 4
    steps: int = 8
    solver: str = "dopri8"
    method: str = "tableau"

    FIELDS: ClassVar[tuple[str, ...]] = ("segments", "steps", "solver", "method")

    def __post_init__(self):
        integrator = Integrator(self.solver, self.steps, self.method)  # checks steps, solver, method
        object.__setattr__(self, "segments", _checked_segments(self.segments))
        object.__setattr__(self, "steps", integrator.steps)
        object.__setattr__(self, "solver", integrator.solver)

    @property
    def integrator(self) -> Integrator:
        """The fixed-step integration settings (``solver``, ``steps``, ``method``)."""
        return Integrator(self.solver, self.steps, self.method)

    def shooting(self, network: Network) -> "Shooting":
        """The :class:`Shooting` system of ``network`` with these settings."""
        return Shooting(network, self.segments, self.integrator)

    def replace(self, **fields) -> "ShootingOptions":
        """These options with ``fields`` (a subset of :attr:`FIELDS`) changed."""
        return dataclasses.replace(self, **fields)

    def to_json(self) -> dict[str, Any]:
        """``{"segments", "steps", "solver", "method"}``: the entries of a scene description."""
        return {"segments": self.segments, "steps": self.steps, "solver": self.solver, "method": self.method}


@dataclasses.dataclass(frozen=True, eq=False)
class Shooting:
    """The multiple-shooting system of a :class:`Network`.

    Attributes:
        network: the validated network.
        segments: ``M`` segments per strip (default 4).
        integrator: fixed-step settings (default Dopri8, 8 steps per segment).
    """

    network: Network
    segments: int = 4
    integrator: Integrator = Integrator()

    def __post_init__(self):
        object.__setattr__(self, "segments", _checked_segments(self.segments))
        K, M = self.network.n_strips, self.segments
        n = NS * K * M + K + self.network.n_node_unknowns
        n_eq = NS * K * (M - 1) + self.network.n_conditions
        if n != n_eq:  # cannot happen for a validated network; kept as a guard
            raise NetworkError(f"{n} unknowns but {n_eq} equations")
        object.__setattr__(self, "n_unknowns", n)
        self._build_indices()

    # -- layout -----------------------------------------------------------------------
    @property
    def K(self) -> int:
        return self.network.n_strips

    @property
    def M(self) -> int:
        return self.segments

    @property
    def options(self) -> ShootingOptions:
        """The settings of this system (``segments`` and the integrator's)."""
        return ShootingOptions(self.segments, self.integrator.steps, self.integrator.solver, self.integrator.method)

    @property
    def n_states(self) -> int:
        return NS * self.K * self.M

    def unpack(self, u):
        """``u -> (Y (K, M, 13), mu (K,), node_u (n_node,))``."""
        K, M, ny = self.K, self.M, self.n_states
        return u[:ny].reshape(K, M, NS), u[ny : ny + K], u[ny + K :]

    def pack(self, Y, mu, node_u):
        """Inverse of :meth:`unpack`."""
        return jnp.concatenate([jnp.reshape(Y, (-1,)), jnp.reshape(mu, (-1,)), jnp.reshape(node_u, (-1,))]).astype(
            jnp.float64
        )

    def unknown_labels(self) -> list[str]:
        """A label per entry of ``u``, e.g. ``"strip 1 seg 0 k2"``, ``"mu 2"``, ``"B.psi"``."""
        out = [
            f"strip {s.name} seg {m} {STATE_NAMES[i]}"
            for s in self.network.strips
            for m in range(self.M)
            for i in range(NS)
        ]
        out += [f"mu {s.name}" for s in self.network.strips]
        return out + list(self.network.node_unknown_names())

    def _build_indices(self):
        K, M = self.K, self.M
        colY = np.arange(NS * K * M).reshape(K, M, NS)
        colmu = NS * K * M + np.arange(K)
        colnode = NS * K * M + K + np.arange(self.network.n_node_unknowns)
        rows_c = np.arange(NS * K * (M - 1)).reshape(K, M - 1, NS)
        object.__setattr__(self, "_colY", colY)
        object.__setattr__(self, "_colmu", colmu)
        object.__setattr__(self, "_colnode", colnode)
        object.__setattr__(self, "_rows_c", rows_c)
        s = np.arange(M + 1, dtype=np.float64) / M
        object.__setattr__(self, "_s0", np.tile(s[:-1], K))
        object.__setattr__(self, "_s1", np.tile(s[1:], K))

    # -- pieces ---------------------------------------------------------------------
    def strip_params(self, p) -> StripParams:
        return self.network.strip_params(p)

    def _segment_inputs(self, u, p):
        Y, mu, node_u = self.unpack(u)
        sp = self.strip_params(p)
        return Y, mu, node_u, sp, Y.reshape(-1, NS), jnp.repeat(mu, self.M), _repeat(sp, self.M)

    def segment_ends(self, u, p):
        """``Phi`` of every segment, shape ``(K, M, 13)`` (states at segment ends).

        The first output of :meth:`ends_and_energies`: measures built from segment ends and
        from strip energies then trace the same integration twice, and XLA's common
        subexpression elimination compiles it once."""
        return self.ends_and_energies(u, p)[0]

    def ends_and_energies(self, u, p):
        """``(Phi (K, M, 13), energies (K,))`` from one integration of the 14-state system
        ``(y, e)``, ``e' = energy_density(y)`` (:func:`rodnet.strip.rhs_with_energy`), over
        every segment: the states at segment ends and ``0.5 int_0^1 (a (k1-k1n)^2 +
        b (k2-k2n)^2 + (tau-taun)^2) ds`` per strip. Measures only; the residual integrates
        the 13 states alone."""
        Y, mu, node_u, sp, Ys, mus, sps = self._segment_inputs(u, p)
        Ye = jnp.concatenate([Ys, jnp.zeros((Ys.shape[0], 1))], axis=1)
        out = self.integrator.flows(rhs_with_energy, Ye, mus, jnp.asarray(self._s0), jnp.asarray(self._s1), sps)
        return out[:, :NS].reshape(self.K, self.M, NS), out[:, NS].reshape(self.K, self.M).sum(axis=1)

    def end_states(self, u, p):
        """States at the ``0`` and ``1`` ends of every strip: ``(Y0 (K, 13), Y1 (K, 13))``."""
        Y = self.unpack(u)[0]
        return Y[:, 0], self.segment_ends(u, p)[:, -1]

    def _assemble_residual(self, Y, Yend, node_u, p, sp):
        cont = (Yend[:, :-1] - Y[:, 1:]).reshape(-1)
        G = self.network.node_conditions(Y[:, 0], Yend[:, -1], node_u, p, sp)
        return jnp.concatenate([cont, G])

    # -- residual and Jacobian ----------------------------------------------------------
    def residual(self, u, p):
        """``F(u, p)``, float64 ``(n,)``."""
        Y, mu, node_u, sp, Ys, mus, sps = self._segment_inputs(u, p)
        Y1 = self.integrator.flows(rhs, Ys, mus, jnp.asarray(self._s0), jnp.asarray(self._s1), sps)
        return self._assemble_residual(Y, Y1.reshape(self.K, self.M, NS), node_u, p, sp)

    def residual_and_jacobian(self, u, p):
        """``(F (n,), F_u (n, n))`` from one integration with 14 tangents per segment."""
        K, M, n = self.K, self.M, self.n_unknowns
        Y, mu, node_u, sp, Ys, mus, sps = self._segment_inputs(u, p)
        Y1, J = self.integrator.flows_and_jacobians(
            rhs, Ys, mus, jnp.asarray(self._s0), jnp.asarray(self._s1), sps
        )
        Y1 = Y1.reshape(K, M, NS)
        J = J.reshape(K, M, NS, NS + 1)
        Jy, Jmu = J[..., :NS], J[..., NS]
        F = self._assemble_residual(Y, Y1, node_u, p, sp)

        # continuity rows
        nc = NS * K * (M - 1)
        Fc = jnp.zeros((nc, n))
        if M > 1:
            rows = self._rows_c  # (K, M-1, NS)
            Fc = Fc.at[rows[..., :, None], self._colY[:, :-1, None, :]].set(Jy[:, :-1])
            Fc = Fc.at[rows, np.broadcast_to(self._colmu[:, None, None], rows.shape)].set(Jmu[:, :-1])
            Fc = Fc.at[rows, self._colY[:, 1:]].set(-1.0)

        # node rows: jacfwd of G alone
        def G(Y0, Ye, nu):
            return self.network.node_conditions(Y0, Ye, nu, p, sp)

        G0, G1, Gn = jax.jacfwd(G, argnums=(0, 1, 2))(Y[:, 0], Y1[:, -1], node_u)
        ng = G0.shape[0]
        Fg = jnp.zeros((ng, n))
        Fg = Fg.at[:, self._colY[:, 0]].add(G0)  # (ng, K, NS)
        Fg = Fg.at[:, self._colY[:, -1]].add(jnp.einsum("gki,kij->gkj", G1, Jy[:, -1]))
        Fg = Fg.at[:, self._colmu].add(jnp.einsum("gki,ki->gk", G1, Jmu[:, -1]))
        if Gn.shape[1]:
            Fg = Fg.at[:, self._colnode].add(Gn)
        return F, jnp.concatenate([Fc, Fg], axis=0)

    def jacobian(self, u, p):
        """The structured ``F_u(u, p)``, float64 ``(n, n)``."""
        return self.residual_and_jacobian(u, p)[1]

    # -- measures helpers (integrate only; never part of the residual) --------------------
    def strip_energies(self, u, p):
        """``0.5 int_0^1 (a (k1-k1n)^2 + b (k2-k2n)^2 + (tau-taun)^2) ds`` per strip, ``(K,)``:
        the second output of :meth:`ends_and_energies`."""
        return self.ends_and_energies(u, p)[1]

    def sample(self, u, p, s):
        """States at the arc lengths ``s`` (``(n_s,)`` in ``[0, 1]``) of every strip,
        ``(K, n_s, 13)``: each from the start of its segment with the integrator's steps."""
        Y, mu, node_u, sp, *_ = self._segment_inputs(u, p)
        s = jnp.asarray(s, dtype=jnp.float64)
        m = jnp.clip(jnp.floor(s * self.M).astype(jnp.int32), 0, self.M - 1)
        s0 = m / self.M

        def one_strip(Yk, muk, spk):
            return jax.vmap(lambda mi, a, b: self.integrator.flow(rhs, Yk[mi], muk, a, b, spk))(m, s0, s)

        return jax.vmap(one_strip)(Y, mu, sp)

    def resample(self, u, p, target: "Shooting"):
        """``u`` carried to ``target``, the same network with other segments or steps:
        the states at ``target``'s segment starts sampled from this solution, the
        ``mu`` and node unknowns copied. A start for Newton in ``target`` (a
        refinement study), float64 ``(target.n_unknowns,)``."""
        if target.network.to_json() != self.network.to_json():
            raise NetworkError("resample needs the same network in both shooting systems")
        Y, mu, node_u = self.unpack(jnp.asarray(u, dtype=jnp.float64))
        s = jnp.arange(target.M, dtype=jnp.float64) / target.M
        return target.pack(self.sample(u, p, s), mu, node_u)

    def energy_density_samples(self, u, p, s):
        """Energy density at ``s`` per strip, ``(K, n_s)``."""
        ys = self.sample(u, p, s)
        sp = jax.tree_util.tree_map(lambda v: v[:, None], self.strip_params(p))
        return energy_density(ys, sp)

    def problem(self, params, **fields) -> Problem:
        """The :class:`continuation.problem.Problem` of this shooting system.

        Its ``residual``, ``n_unknowns``, structured ``jacobian`` and ``residual_and_jacobian``
        (both from one integration) are this system's; ``params`` and every other field
        (``measures``, ``units``, ``description``, ``describe_kernel``, ``domains``, ...) are
        the scene's, passed through unchanged.
        """
        return Problem(residual=self.residual, n_unknowns=self.n_unknowns, params=params,
                       jacobian=self.jacobian, residual_and_jacobian=self.residual_and_jacobian, **fields)

    def to_json(self) -> dict[str, Any]:
        return {"segments": self.segments, "integrator": self.integrator.to_json(), "network": self.network.to_json()}

    def kernel_key(self, description: Mapping[str, Any]) -> str:
        """A :attr:`continuation.problem.Problem.kernel_key` for a scene of this system whose
        measures are rodnet's own code (a builder of :mod:`rodnet.scenes`).

        JSON of this system (:meth:`to_json`: network, integrator, segments), the scene's
        ``description`` (the builder's options, which its measures depend on), a digest of
        rodnet's sources and the versions of diffrax, equinox and NumPy: what the traced
        residual, Jacobian and measures are made of. A scene whose code is not all rodnet's
        (a network with plugins, measures written by a user) must not use it.
        """
        return json.dumps({"shooting": self.to_json(), "description": description,
                           "rodnet": source_digest(os.path.dirname(os.path.abspath(__file__))),
                           "diffrax": diffrax.__version__, "equinox": equinox.__version__, "numpy": np.__version__},
                          sort_keys=True, default=_json_value)


def _json_value(obj: Any) -> Any:
    """A value JSON cannot write, for a kernel key: arrays in full (their ``repr`` elides
    entries), anything else by ``repr`` (an object's address makes its key unique to the
    process, so it can only miss the store, never hit a wrong program)."""
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return repr(obj)
