r"""Stability of equilibria: the index of the second variation of the total energy.

An equilibrium of a strip network is stable when the second variation of its
total potential energy is positive on every admissible perturbation -- one that
keeps clamps clamped, rigid joints rigid, the strips inextensible and
unshearable -- and its **index** is the number of independent admissible
directions along which the second variation is negative. The index changes
exactly where the shooting Jacobian is singular (a fold or a branch point of
the continuation): a zero eigenvalue of the second variation is a solution of
the linearised boundary-value problem (a Jacobi field).

Energy (normalised by ``GJ``), for strips ``k`` of length ``l_k`` over
``s in [0, 1]``:

.. math::

    V = \sum_k l_k \int_0^1 \tfrac12\big(a(\kappa_1-\hat\kappa_1)^2
        + b(\kappa_2-\hat\kappa_2)^2 + (\tau-\hat\tau)^2\big)\,ds
        + g \sum_k l_k \int_0^1 z_k\,ds - \sum_{\text{nodes}} F\cdot X_{\text{node}},

the elastic energy, the work of gravity (load ``-g z_hat`` per length) and of the
applied node forces ``F`` (dead loads; an applied node *moment* has no potential
in three dimensions and is refused unless it vanishes at the point).

Discretisation (``n`` elements per strip, ``h = 1/n``, samples ``s_i = i h``).
The solution is sampled from the shooting solution: frames ``q_{k,i}``
(normalised quaternions) and the start ``X_{k,0}``. Ambient coordinates
``z`` are, per strip, a spatial rotation vector ``theta_{k,i}`` at every sample
(Cayley chart, smooth at 0) and a translation ``xi_k`` of the strip's start:

.. math::

    q_{k,i}(z) = \mathrm{cay}(\theta_{k,i}) \otimes \bar q_{k,i},\qquad
    \mathrm{cay}(\theta) = (1, \theta/2)/\sqrt{1+|\theta|^2/4},

so that ``theta = 0`` is the sampled equilibrium. Element strains come from
the relative rotation ``r = q_i^* (x) q_{i+1}``: its rotation vector
``log r = l h (tau, -k2, k1)`` (reference-basis components, see
:mod:`rodnet.rotations`) is exact for piecewise-constant strain, computed by a
smooth formula (a series below ``|vec r|^2 < 1e-10``). Positions follow from
inextensibility and unshearability by the midpoint rule,
``X_{i+1} = X_i + l h d_3(\mathrm{normalise}(q_i + q_{i+1}))`` (the midpoint
frame of the element's rotation), so no perturbation stretches or shears a
strip. The energy ``V_h(z)`` is the sum over elements (gravity by the
trapezoidal rule); its error is ``O(h^2)``.

Constraints ``c(z) = 0`` per node kind (its :meth:`rodnet.network.NodeKind.stability_constraints`):

* clamped: ``theta = 0`` and ``X = const`` at every end;
* free rigid: ``theta_j = theta_1`` (every end turns with the node: the strips'
  frames are the node frame turned by fixed angles, ``q_j = q_node (x) beta_j``,
  and a left perturbation ``Q`` acts on all of them alike) and ``X_j = X_1``;
  the applied force enters ``V`` as ``-F . X_1``;
* sliding clamp: ``theta = 0``, ``X_j = X_1``, ``X_1`` fixed across the axis;
  the axial force enters ``V`` as ``-f axis . X_1``.

Rotation constraints are linear in ``z``; position constraints are not.
Second-order condition: at an equilibrium ``grad V = J^T lambda``
(``J = dc/dz``); the multipliers ``lambda`` are the constraint forces and
moments (at a clamp and at each joint: the contact force ``N`` and moment
``M`` of the strip ends -- the BVP solution's end values). They are computed
here by least squares from the discrete gradient (sign- and convention-free;
the relative residual ``|grad V - J^T lambda| / |grad V|`` is reported and is
``O(h^2)``). The second variation on admissible perturbations is the Hessian of
the Lagrangian

.. math::  H = \nabla^2 V(0) - \sum_j \lambda_j \nabla^2 c_j(0)

restricted to ``ker J`` (an orthonormal basis ``Z`` from the SVD of ``J``),
both by JAX autodiff. Eigenvalues are those of the pencil

.. math::  Z^T H Z\, y = \omega\, Z^T W Z\, y,\qquad
           W = \mathrm{diag}(l_k h w_i\ \text{per rotation sample},\ 1/l_k\ \text{per translation}),

``w_i`` the trapezoid weights: ``omega`` is the Rayleigh quotient of the second
variation over the ``L^2`` norm of the rotation field, so the lowest ``omega``
converge (``O(h^2)``) as ``n`` grows. By Sylvester's law of inertia the index
(the number of ``omega < -zero_tol``) does not depend on ``W``. Richardson
extrapolation of the two finest resolutions, ``(4 omega_{2n} - omega_n)/3``,
is reported when more than one resolution is computed.

Modes: ``theta_k(s)`` and the centreline displacement
``dX_k(s) = xi_k + l_k \int_0^s \theta_k \times d_3\,ds`` (a JVP of the position
map), renderable with :func:`mode_shape` / :func:`rodnet.render.render_mode`.

Everything is float64; ``z`` has ``K (3 (n+1) + 3)`` entries.
"""

from __future__ import annotations

import dataclasses
import sys
import types
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

from continuation.problem import as_param_dict
from rodnet.errors import StabilityError
from rodnet.network import NodeKind
from rodnet.rotations import directors, quat_conj, quat_mul, tangent
from rodnet.strip import SLICE_Q, SLICE_X

__all__ = [
    "StabilityError",
    "StabilityResult",
    "stability",
    "stability_index",
    "mode_shape",
    "register_stability_rule",
    "DEFAULT_ELEMENTS",
]

DEFAULT_ELEMENTS = (32, 64)
"""Elements per strip of the discrete second variation: two resolutions, whose
Richardson extrapolation gives the index (eigenvalue errors ``O(h^4)``; see
``benchmarks/stability.py``)."""


# ----------------------------------------------------------------------------- result
@dataclasses.dataclass(frozen=True)
class StabilityResult:
    """Index and lowest eigenvalues of the second variation at one equilibrium.

    Attributes:
        index: number of eigenvalues ``< -zero_tol``: of the Richardson-extrapolated
            eigenvalues when the two finest resolutions are ``n/2`` and ``n`` (the
            default), else of the finest resolution.
        eigenvalues: ``(m,)`` float64, the lowest eigenvalues ``omega`` (ascending), finest resolution.
        modes: ``(m, K, n+1, 3)`` rotation fields ``theta`` of the eigenvectors (Cartesian),
            ``W``-normalised.
        displacements: ``(m, K, n+1, 3)`` centreline displacements ``dX`` of the modes.
        s: ``(n+1,)`` sample arc lengths in ``[0, 1]``.
        elements: ``n``, elements per strip of the finest resolution.
        refinement: ``((n_j, eigenvalues_j), ...)`` for every resolution computed, coarse to fine.
        extrapolated: Richardson extrapolation of the two finest resolutions, ``(m,)``, or ``None``.
        indices: index of the raw eigenvalues at every resolution (same order as
            ``refinement``); they differ from ``index`` only next to a zero eigenvalue.
        multiplier_residual: ``|grad V - J^T lambda| / |grad V|`` at the finest resolution
            (``0/0`` is reported as 0).
        null_dim: dimension of the admissible space (``ker J``) at the finest resolution.
        zero_tol: the threshold used for the index.
    """

    index: int
    eigenvalues: np.ndarray
    modes: np.ndarray
    displacements: np.ndarray
    s: np.ndarray
    elements: int
    refinement: tuple
    extrapolated: np.ndarray | None
    indices: tuple
    multiplier_residual: float
    null_dim: int
    zero_tol: float

    @property
    def stable(self) -> bool:
        return self.index == 0

    @property
    def converged(self) -> bool:
        """True when every resolution computed (and the extrapolation) gives the same index."""
        return len(set(self.indices) | {self.index}) == 1

    @property
    def lowest(self) -> float:
        return float(self.eigenvalues[0])


# ----------------------------------------------------------------------------- node rules
def register_stability_rule(kind_cls: type):
    """Decorator: give the node kind ``kind_cls`` the rule ``rule(kind, ends, theta, X, p) ->
    (constraints, potential)`` as its :meth:`rodnet.network.NodeKind.stability_constraints`
    (for a kind defined elsewhere; a kind of one's own defines the method itself).
    ``rule.check(kind, p)``, if defined, becomes its ``check_stability``.
    """

    def wrap(fn):
        kind_cls.stability_constraints = fn
        check = getattr(fn, "check", None)
        if check is not None:
            kind_cls.check_stability = check
        return fn

    return wrap


def _rule(kind: NodeKind):
    """The kind's stability rule as a function ``(kind, ends, theta, X, p)``."""
    method = type(kind).stability_constraints
    if method is None:
        raise StabilityError(
            f"no stability rule for node kind {kind.kind!r}; define its stability_constraints "
            "(or register one with rodnet.stability.register_stability_rule)"
        )
    return method


# ----------------------------------------------------------------------------- discrete energy
def _cayley(theta):
    """Unit quaternion ``(1, theta/2)/sqrt(1 + |theta|^2/4)``, shape ``(..., 4)``."""
    half = 0.5 * theta
    q = jnp.concatenate([jnp.ones(theta.shape[:-1] + (1,)), half], axis=-1)
    return q / jnp.sqrt(1.0 + jnp.sum(half * half, axis=-1, keepdims=True))


def _rotation_vector(r):
    """Rotation vector of the unit quaternion ``r`` (scalar part ``> 0``), smooth at the
    identity: ``2 atan2(|v|, w) v / |v|``, by its series when ``|v|^2 < 1e-10``."""
    w, v = r[..., 0], r[..., 1:]
    v2 = jnp.sum(v * v, axis=-1)
    small = v2 < 1e-10
    v2s = jnp.where(small, 1.0, v2)
    nv = jnp.sqrt(v2s)
    exact = 2.0 * jnp.arctan2(nv, w) / nv
    x2 = v2 / (w * w)
    series = 2.0 * (1.0 - x2 / 3.0 + x2 * x2 / 5.0) / w
    return jnp.where(small, series, exact)[..., None] * v


class _Discrete:
    """The discrete model of one network at ``n`` elements per strip (see the module docstring)."""

    def __init__(self, network, n: int):
        self.network = network
        self.n = int(n)
        self.K = network.n_strips
        self.n_theta = self.K * (self.n + 1) * 3
        self.n_z = self.n_theta + 3 * self.K
        ends = []
        for node in network.nodes:
            ends.append([(network.strip_index(att.strip), 0 if att.end == 0 else self.n) for att in node.ends])
        self.node_ends = ends
        self.rules = [_rule(node.kind) for node in network.nodes]

    def unpack(self, z):
        theta = z[: self.n_theta].reshape(self.K, self.n + 1, 3)
        xi = z[self.n_theta :].reshape(self.K, 3)
        return theta, xi

    def frames(self, z, qbar):
        theta, _ = self.unpack(z)
        return quat_mul(_cayley(theta), qbar)

    def positions(self, z, qbar, x0, length):
        """``X (K, n+1, 3)`` from the frames by the midpoint rule."""
        _, xi = self.unpack(z)
        q = self.frames(z, qbar)
        mid = q[:, :-1] + q[:, 1:]
        mid = mid / jnp.linalg.norm(mid, axis=-1, keepdims=True)
        steps = (length / self.n)[:, None, None] * tangent(mid)
        start = (x0 + xi)[:, None, :]
        return jnp.concatenate([start, start + jnp.cumsum(steps, axis=1)], axis=1)

    def strains(self, z, qbar, length):
        """``(k1, k2, tau)`` per element, ``(K, n, 3)``."""
        q = self.frames(z, qbar)
        r = quat_mul(quat_conj(q[:, :-1]), q[:, 1:])
        v = _rotation_vector(r) / (length / self.n)[:, None, None]
        return jnp.stack([v[..., 2], -v[..., 1], v[..., 0]], axis=-1)

    def energy_and_constraints(self, z, qbar, x0, p):
        sp = self.network.strip_params(p)
        length = sp.l
        kappa = self.strains(z, qbar, length)
        if sp.kn is not None:
            kappa = kappa - sp.kn[:, None, :]
        stiff = jnp.stack([sp.a, sp.b, jnp.ones_like(sp.a)], axis=-1)[:, None, :]
        h = length / self.n
        V = jnp.sum(h[:, None] * 0.5 * jnp.sum(stiff * kappa**2, axis=-1))
        X = self.positions(z, qbar, x0, length)
        if sp.g is not None:
            w = jnp.ones(self.n + 1).at[0].set(0.5).at[-1].set(0.5)
            V = V + jnp.sum(sp.g * h * jnp.sum(w[None, :] * X[..., 2], axis=1))
        theta, _ = self.unpack(z)
        cons = []
        for node, ends, rule in zip(self.network.nodes, self.node_ends, self.rules):
            c, pot = rule(node.kind, ends, lambda k, i: theta[k, i], lambda k, i: X[k, i], p)
            cons += [jnp.reshape(ci, (-1,)) for ci in c]
            V = V + pot
        return V, jnp.concatenate(cons)

    def metric(self, length: np.ndarray) -> np.ndarray:
        """Diagonal of ``W`` (see the module docstring), ``(n_z,)``."""
        w = np.ones(self.n + 1)
        w[0] = w[-1] = 0.5
        rot = (length[:, None] / self.n) * w[None, :]  # (K, n+1)
        rot = np.repeat(rot[..., None], 3, axis=-1).reshape(-1)
        return np.concatenate([rot, np.repeat(1.0 / length, 3)])


def _kernels(scene, n: int):
    """Jitted ``first(qbar, x0, p) -> (grad V, J)``, ``second(lam, qbar, x0, p) -> H`` and
    ``disp(dz, qbar, x0, p) -> dX``, cached on the scene per resolution."""
    key = f"stability/{n}"
    if key in scene._jitted:
        return scene._jitted[key]
    model = _Discrete(scene.shooting.network, n)

    def first(qbar, x0, p):
        z0 = jnp.zeros(model.n_z)
        gV = jax.grad(lambda z: model.energy_and_constraints(z, qbar, x0, p)[0])(z0)
        J = jax.jacfwd(lambda z: model.energy_and_constraints(z, qbar, x0, p)[1])(z0)
        return gV, J

    def second(lam, qbar, x0, p):
        z0 = jnp.zeros(model.n_z)

        def lagrangian(z):
            V, c = model.energy_and_constraints(z, qbar, x0, p)
            return V - jnp.dot(lam, c)

        return jax.hessian(lagrangian)(z0)

    def disp(dz, qbar, x0, p):
        length = model.network.strip_params(p).l
        return jax.jvp(lambda z: model.positions(z, qbar, x0, length), (jnp.zeros(model.n_z),), (dz,))[1]

    out = (model, jax.jit(first), jax.jit(second), jax.jit(jax.vmap(disp, in_axes=(0, None, None, None))))
    scene._jitted[key] = out
    return out


def _sample(scene, u, p, n: int):
    s = jnp.linspace(0.0, 1.0, n + 1)
    ys = np.asarray(scene.jitted("sample")(u, p, s))
    q = ys[..., SLICE_Q]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    # one sign along each strip (consecutive samples in the same hemisphere)
    for k in range(q.shape[0]):
        for i in range(1, q.shape[1]):
            if q[k, i] @ q[k, i - 1] < 0:
                q[k, i] = -q[k, i]
    return np.asarray(s), q, ys[:, 0, SLICE_X]


def _solve(scene, u, p, n: int, n_modes: int, zero_tol: float, want_modes: bool):
    model, first, second, disp = _kernels(scene, n)
    s, qbar, x0 = _sample(scene, u, p, n)
    qj, xj = jnp.asarray(qbar), jnp.asarray(x0)
    gV, J = (np.asarray(a) for a in first(qj, xj, p))
    lam, *_ = np.linalg.lstsq(J.T, gV, rcond=None)
    gnorm = float(np.linalg.norm(gV))
    resid = float(np.linalg.norm(gV - J.T @ lam)) / gnorm if gnorm > 0 else 0.0
    H = np.asarray(second(jnp.asarray(lam), qj, xj, p))
    H = 0.5 * (H + H.T)
    _, sv, vt = np.linalg.svd(J, full_matrices=True)
    rank = int(np.sum(sv > 1e-10 * (sv[0] if sv.size else 1.0)))
    Z = vt[rank:].T  # (n_z, d)
    length = np.asarray(model.network.strip_params(p).l, dtype=np.float64)
    Wd = model.metric(length)
    A = Z.T @ H @ Z
    B = (Z.T * Wd) @ Z
    m = min(n_modes, Z.shape[1])
    # all eigenvalues are needed for the index; the pencil is small (a few thousand at most)
    w = scipy.linalg.eigh(A, B, eigvals_only=True)
    index = int(np.sum(w < -zero_tol))
    modes = disps = None
    if want_modes and m > 0:
        _, y = scipy.linalg.eigh(A, B, subset_by_index=[0, m - 1])
        dz = (Z @ y[:, :m]).T  # (m, n_z)
        theta = dz[:, : model.n_theta].reshape(m, model.K, n + 1, 3)
        disps = np.asarray(disp(jnp.asarray(dz), qj, xj, p))
        modes = theta
    return dict(s=s, eig=w[:m], all=w, index=index, modes=modes, disps=disps, resid=resid, null_dim=Z.shape[1])


def _point(point, params):
    if params is not None:
        return np.asarray(point, dtype=np.float64), params
    if hasattr(point, "u") and hasattr(point, "params"):
        return np.asarray(point.u, dtype=np.float64), dict(point.params)
    u, params = point
    return np.asarray(u, dtype=np.float64), params


def _check(network, p):
    for node in network.nodes:
        _rule(node.kind)
        node.kind.check_stability(p)


# ----------------------------------------------------------------------------- public API
def stability(
    scene,
    point,
    params: Mapping[str, float] | None = None,
    *,
    elements: int | Sequence[int] = DEFAULT_ELEMENTS,
    n_modes: int = 6,
    zero_tol: float = 1e-8,
) -> StabilityResult:
    """Index, lowest eigenvalues and modes of the second variation at an equilibrium.

    Args:
        scene: a built :class:`rodnet.scenes.scene.Scene`.
        point: a :class:`continuation.Point` (its ``u`` and ``params``), a pair
            ``(u, params)``, or ``u`` itself with ``params`` given.
        params: parameter values (radians for angles) when ``point`` is ``u``.
        elements: elements per strip, or a sequence of resolutions (a refinement
            study; the finest gives the modes, and with its half also the
            extrapolated eigenvalues that give ``index``).
        n_modes: number of lowest eigenvalues and modes returned.
        zero_tol: eigenvalues below ``-zero_tol`` count as unstable directions.

    Returns:
        A :class:`StabilityResult`.

    Raises:
        StabilityError: a node kind without a rule, or a non-zero applied moment.
    """
    u, values = _point(point, params)
    p = as_param_dict({**scene.problem.params, **{k: v for k, v in values.items() if k in scene.problem.params}})
    network = scene.shooting.network
    _check(network, {k: float(v) for k, v in p.items()})
    levels = [int(elements)] if np.ndim(elements) == 0 else [int(e) for e in elements]
    if not levels or any(e < 2 for e in levels):
        raise StabilityError(f"elements per strip must be at least 2, got {elements!r}")
    levels = sorted(levels)
    uj = jnp.asarray(u)
    runs = [_solve(scene, uj, p, n, n_modes, zero_tol, want_modes=(n == levels[-1])) for n in levels]
    fine = runs[-1]
    extrap, index = None, fine["index"]
    if len(runs) > 1 and levels[-2] * 2 == levels[-1]:
        # Richardson on the lowest eigenvalues (those in the asymptotic range: the
        # negative ones and n_modes more); the rest keep the finest values
        coarse = runs[-2]["all"]
        m_ext = min(fine["index"] + max(n_modes, 1), coarse.size)
        ext = (4.0 * fine["all"][:m_ext] - coarse[:m_ext]) / 3.0
        index = int(np.sum(ext < -zero_tol)) + int(np.sum(fine["all"][m_ext:] < -zero_tol))
        extrap = np.sort(ext)[: fine["eig"].size]
    return StabilityResult(
        index=index,
        eigenvalues=fine["eig"],
        modes=fine["modes"],
        displacements=fine["disps"],
        s=fine["s"],
        elements=levels[-1],
        refinement=tuple((n, r["eig"]) for n, r in zip(levels, runs)),
        extrapolated=extrap,
        indices=tuple(r["index"] for r in runs),
        multiplier_residual=fine["resid"],
        null_dim=fine["null_dim"],
        zero_tol=float(zero_tol),
    )


def stability_index(scene, *, elements=DEFAULT_ELEMENTS, zero_tol: float = 1e-8) -> Callable[[Any, dict], int]:
    """The hook ``stability(u, params) -> int`` for :func:`continuation.trace` (-1 where the
    test cannot be made, e.g. a non-finite eigenvalue)."""

    def index(u, params) -> int:
        try:
            res = stability(scene, u, params, elements=elements, n_modes=1, zero_tol=zero_tol)
        except np.linalg.LinAlgError:
            return -1
        return int(min(res.index, 127))

    return index


def mode_shape(scene, point, result: StabilityResult, k: int = 0, amplitude: float = 0.1, params=None,
               n_samples: int | None = None):
    """The equilibrium displaced along mode ``k``: ``(X (K, n+1, 3), d1 (K, n+1, 3))``, NumPy.

    ``X = X_bar + amplitude dX / max|dX|`` and ``d1`` turned by the same multiple of
    the mode's rotation field (first order), at the samples ``result.s``.
    """
    u, values = _point(point, params)
    p = as_param_dict({**scene.problem.params, **{kk: v for kk, v in values.items() if kk in scene.problem.params}})
    ys = np.asarray(scene.jitted("sample")(jnp.asarray(u), p, jnp.asarray(result.s)))
    X = ys[..., SLICE_X]
    d1 = np.asarray(directors(jnp.asarray(ys[..., SLICE_Q])))[..., :, 0]
    dX = result.displacements[k]
    scale = amplitude / (float(np.max(np.linalg.norm(dX, axis=-1))) or 1.0)
    th = result.modes[k]
    d1n = d1 + scale * np.cross(th, d1)
    d1n /= np.linalg.norm(d1n, axis=-1, keepdims=True)
    return X + scale * dX, d1n


class _CallableModule(types.ModuleType):
    """``rodnet.stability(scene, point, ...)`` calls :func:`stability`: the module is callable."""

    def __call__(self, *args, **kwargs) -> StabilityResult:
        return stability(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
