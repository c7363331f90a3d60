"""Pseudo-arclength continuation with detection and location of special points.

Given an accepted point ``z_a`` with unit tangent ``t_a``, a step ``ds`` predicts
``z_a + ds t_a`` and corrects on the hyperplane ``t_a . (z - z_pred) = 0``
(see :mod:`continuation.kernels`). A step is rejected, and retried with
``ds * shrink``, when the corrector fails or the tangent turns by more than
``max_turn``; after an easy step ``ds`` grows by ``growth``.

Test functions between consecutive points ``a, b``:

* fold: ``t_lam`` (parameter component of the tangent) changes sign;
* branch point: ``sign det B`` changes (an odd number of real eigenvalues of
  the bordered Jacobian ``B`` crossed zero);
* eigenvalue test: the numbers ``(N_-, N_+)`` of real eigenvalues of ``B`` in
  ``(-r, 0)`` and ``(0, r)``, counted in a disc of radius ``r`` that both
  points resolve. A crossing moves one eigenvalue from one side to the other
  (``dN_- = -dN_+``); two crossings at once (a double branch point of a
  symmetric problem) leave ``det B`` unchanged but change the counts by two.
* singular triplets: the smallest singular triplets ``(sigma, u, v)`` of ``B``,
  followed by their vectors; ``sign(u_a . u_b) sign(v_a . v_b) < 0`` marks a
  singular value of the analytic SVD passing through zero. This sees two
  branch points within one step whose eigenvalues cross in *opposite*
  directions (det and counts unchanged), and it is immune to the complex
  pairs that the eigenvalues of a non-normal ``B`` form near zero. A step is
  accepted only if these triplets can be followed across it;
* a local minimum of ``log|det B|`` deeper than ``det_dip`` on both sides is
  searched inside (``refine_dip``);
* events: a chosen measure changes sign;
* user values: the continued parameter passes a value of ``user_values``
  (the point there is located exactly, by a correction at that value).

A located branch point is kept only if ``B`` is nearly singular there (its
smallest singular value below a tenth of those at the step's ends, or, beside a
direction nearly singular along the whole step, one small singular value more
than the ends have).

Location works on the family ``z(sigma)`` of corrections from ``z_a + sigma t_a``,
``sigma in [0, sigma_b]``: Illinois (regula falsi) on ``t_lam`` for folds, on
``sign(det B) exp(log|det B| - log|det B_a|)`` for an odd crossing, and
bisection on the eigenvalue counts that splits an interval holding several
crossings (two branch points closer than one step) until each piece holds one
location, located to ``locate_tol * max(1, |lam|)``. An even crossing that never
splits is a multiple branch point (``multiplicity`` = number of eigenvalues).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import jax.numpy as jnp
import numpy as np

from .branch import Branch, Point, SpecialPoint
from .kernels import kernels_for
from .nullspace import kernel_at
from .options import ContinuationOptions
from .problem import Problem, ProblemError
from .store import BranchWriter

__all__ = ["BranchStart", "trace", "continue_branch", "ContinuationError"]


#: largest and smallest offsets in the continued parameter at which the stability index is
#: evaluated on either side of a special point (``info["stability_sides"]``)
SIDE_MAX = 1e-3
SIDE_MIN = 2e-6
#: below this ratio of the two smallest singular values of F_u a simple point's mode is marked uncertain
UNCERTAIN_KERNEL_RATIO = 10.0


class ContinuationError(RuntimeError):
    """A continuation that cannot start (e.g. the start point does not converge)."""


@dataclasses.dataclass(frozen=True)
class BranchStart:
    """A start point and direction for a new branch.

    Attributes:
        z: ``(n+1,)`` point ``(u, lam)`` on (or at the junction of) the branch.
        direction: ``(n+1,)`` unit direction of the first step.
        param: the continued parameter.
        params: values of all parameters (the continued one is ``z[-1]``).
        parent, parent_point: name of the branch it came from and the row there.
        label: label of the special point it came from (e.g. ``"B1"``).
        on_branch: whether ``z`` already solves ``F = 0`` (so it is recorded as
            the first point) — true for switch points.
        info: extra data (e.g. the reduced-equation solution that gave the direction).
    """

    z: np.ndarray
    direction: np.ndarray
    param: str
    params: dict
    parent: str | None = None
    parent_point: int = -1
    label: str = ""
    on_branch: bool = True
    info: dict = dataclasses.field(default_factory=dict)

    def reversed(self) -> "BranchStart":
        return dataclasses.replace(self, direction=-np.asarray(self.direction))


@dataclasses.dataclass
class _State:
    """Host copy of one corrected point and its analysis."""

    z: np.ndarray
    t: np.ndarray
    det_sign: float
    log_abs_det: float
    eigs: np.ndarray  # complex (p,)
    eigvecs: np.ndarray  # complex (n+1, p) unit Ritz vectors
    eig_resid: np.ndarray  # (p,) |B y - lam y| of each Ritz pair
    sing: np.ndarray  # (p,) smallest singular values of B
    sing_u: Any  # (n+1, p) left singular vectors (device; warm start)
    sing_v: np.ndarray  # (n+1, p) right singular vectors
    ritz: Any  # device array (n+1, p), warm start for the next point
    measures: dict
    iterations: int
    sigma: float = 0.0  # position along the location family
    fz: Any = None  # device (n, n+1): F_z from the corrector's last bordered matrix (None: not kept)
    located_within: float | None = None  # a located point: width in lam of the bracket it was found in
    note: str | None = None  # a located point: how it was located, when not by its own test function

    @property
    def lam(self) -> float:
        return float(self.z[-1])


_STATE_ARRAYS = ("z", "t", "eigs", "eigvecs", "eig_resid", "sing", "sing_u", "sing_v", "ritz")
_STATE_SCALARS = ("det_sign", "log_abs_det", "iterations", "sigma")


def state_to_arrays(s: _State, measure_names) -> dict[str, np.ndarray]:
    """The arrays that rebuild ``s`` exactly (host copies; measures in ``measure_names`` order)."""
    out = {k: np.asarray(getattr(s, k)) for k in _STATE_ARRAYS}
    out.update({k: np.asarray(getattr(s, k), dtype=np.float64) for k in _STATE_SCALARS})
    out["measures"] = np.array([s.measures[m] for m in measure_names], dtype=np.float64).reshape(-1)
    return out


def state_from_arrays(d, measure_names) -> _State:
    """The inverse of :func:`state_to_arrays` (warm-start blocks back on the device)."""
    kw = {k: np.asarray(d[k]) for k in _STATE_ARRAYS}
    kw["ritz"] = jnp.asarray(kw["ritz"])
    kw["sing_u"] = jnp.asarray(kw["sing_u"])
    kw["det_sign"] = float(d["det_sign"])
    kw["log_abs_det"] = float(d["log_abs_det"])
    kw["iterations"] = int(d["iterations"])
    kw["sigma"] = float(d["sigma"])
    kw["measures"] = {m: float(v) for m, v in zip(measure_names, np.asarray(d["measures"]).reshape(-1))}
    return _State(**kw)


def _widest_gap(sing) -> tuple[int, float, float] | None:
    """The widest gap (in ratio) between consecutive sorted singular values in their smaller half.

    Returns ``(k, ratio, tau)``: the gap lies after the ``k+1`` smallest, ``ratio`` is
    ``s_{k+1} / s_k`` and ``tau`` their geometric mean; ``None`` for fewer than two values
    or a non-finite one.
    """
    sv = np.sort(np.asarray(sing, dtype=np.float64))
    if sv.size < 2 or not np.all(np.isfinite(sv)):
        return None
    half = max(1, sv.size // 2)
    ratios = sv[1 : half + 1] / np.maximum(sv[:half], 1e-300)
    k = int(np.argmax(ratios))
    return k, float(ratios[k]), math.sqrt(sv[k] * sv[k + 1])


class _Tracer:
    def __init__(self, problem: Problem, param: str, pfixed_values: dict, options: ContinuationOptions,
                 data: dict | None = None):
        self.problem = problem
        self.param = param
        self.options = options
        self.k = kernels_for(problem, param)
        self.pfixed_values = {k: v for k, v in pfixed_values.items() if k != param}
        self.pfixed = problem.inputs(self.pfixed_values, data)
        self.n = problem.n_unknowns
        self.p = min(options.n_eigs, self.n + 1)
        self.tol = jnp.asarray(np.float64(options.tol))
        self.max_iter = jnp.asarray(np.int32(options.max_iterations))
        rng = np.random.default_rng(0)
        self.eig_start = jnp.asarray(rng.standard_normal((self.n + 1, self.p)))
        self.eig_iters = jnp.asarray(np.int32(options.eig_iters))
        self.with_eigs = bool(options.detect_bps and options.eigen_test)
        self.k.step_shape = (self.p, self.with_eigs)

    # -- evaluations ------------------------------------------------------------------
    def evaluate(self, z_pred, t_row, t_orient, *, max_iter=None, polish=0, warm=None, sigma=0.0) -> _State | None:
        """Correct ``z_pred`` on the hyperplane normal to ``t_row`` and analyse it (``None`` if it fails)."""
        c, a = self.k.step(
            jnp.asarray(z_pred, dtype=jnp.float64), jnp.asarray(t_row, dtype=jnp.float64),
            jnp.asarray(t_orient, dtype=jnp.float64), self.pfixed, self.tol,
            self.max_iter if max_iter is None else jnp.asarray(np.int32(max_iter)),
            jnp.asarray(np.int32(polish)), self.eig_start if warm is None else warm[0],
            self.eig_start if warm is None else warm[1], self.eig_iters,
            with_eigs=self.with_eigs,
        )
        if not bool(c.converged):
            return None
        t = np.asarray(a.tangent)
        if not np.all(np.isfinite(t)):
            # B is exactly singular (the point sits on a branch point): keep the orientation direction
            t = np.asarray(t_orient, dtype=np.float64) / np.linalg.norm(t_orient)
        return _State(
            z=np.asarray(c.z),
            t=t,
            det_sign=float(a.det_sign),
            log_abs_det=float(a.log_abs_det),
            eigs=np.asarray(a.eigenvalues),
            eigvecs=np.asarray(a.eigenvectors),
            eig_resid=np.asarray(a.eig_residual),
            sing=np.asarray(a.singular_values),
            sing_u=a.left_singular,
            sing_v=np.asarray(a.right_singular),
            ritz=a.ritz_basis,
            measures={k: float(v) for k, v in a.measures.items()},
            iterations=int(c.iterations),
            sigma=sigma,
            fz=a.jacobian_z,
        )

    def residual_norm(self, z) -> float:
        return float(np.max(np.abs(np.asarray(self.k.residual(jnp.asarray(z), self.pfixed)))))

    def point_at(self, a: _State, sigma: float, polish: int = 0, near: tuple = ()) -> _State | None:
        """Correction from ``z_a + sigma t_a`` on the hyperplane through it normal to ``t_a``.

        If that fails and points ``near`` of the same family are given, the correction is tried
        again from the nearest of them, ``z_near + (sigma - sigma_near) t_a``, which lies on the
        same hyperplane.
        """
        out = self.evaluate(a.z + sigma * a.t, a.t, a.t, polish=polish, warm=(a.ritz, a.sing_u), sigma=sigma)
        if out is not None or not near:
            return out
        b = min(near, key=lambda s_: abs(s_.sigma - sigma))
        return self.evaluate(b.z + (sigma - b.sigma) * a.t, a.t, a.t, polish=polish, warm=(b.ritz, b.sing_u),
                             sigma=sigma)

    def point_at_param(self, a: _State, b: _State, value: float) -> _State | None:
        """The point with ``lam = value`` between ``a`` and ``b`` (natural-parameter correction)."""
        frac = (value - a.lam) / (b.lam - a.lam) if b.lam != a.lam else 1.0
        z_pred = a.z + frac * (b.z - a.z)
        z_pred[-1] = value
        e = np.zeros(self.n + 1)
        e[-1] = 1.0
        landed = self.evaluate(z_pred, e, a.t, max_iter=2 * self.options.max_iterations, polish=1, warm=(a.ritz, a.sing_u))
        if landed is None:
            return None
        # analyse with the same bordering row as the other points of this step
        return self.evaluate(landed.z, a.t, a.t, warm=(a.ritz, a.sing_u), sigma=float(a.t @ (landed.z - a.z)))

    # -- test functions ---------------------------------------------------------------
    def trusted(self, s: _State) -> int:
        """How many of the Ritz values nearest zero are converged (sorted by modulus).

        With the whole spectrum (``p = n + 1``) every eigenvalue; otherwise the
        leading run of the nearer half of the block whose residuals
        ``|B y - lam y|`` are below a tenth of ``|lam|`` (so the sign of a real
        ``lam`` is certain): an unconverged Ritz value must never be counted.
        """
        lam = s.eigs
        if lam.size == 0 or not np.all(np.isfinite(lam)):
            return 0
        if self.p >= self.n + 1:
            return lam.size
        k = max(1, self.p // 2 + 1)
        ok = s.eig_resid[:k] <= 0.1 * np.abs(lam[:k])
        return int(np.argmin(ok)) if not np.all(ok) else k

    def trusted_moduli(self, s: _State) -> np.ndarray:
        """Moduli of the converged eigenvalues of ``B`` nearest zero (see :meth:`trusted`)."""
        return np.abs(s.eigs[: self.trusted(s)])

    def window(self, a: _State, b: _State) -> float:
        """A counting radius ``r`` resolved at both points, placed in a spectral gap.

        ``r`` must not exceed what either point resolves, and no eigenvalue of
        either point may sit near the circle ``|lam| = r`` (an eigenvalue entering
        or leaving the disc would otherwise look like a crossing). Among the gaps
        between consecutive moduli of both points, the widest (in ratio) is used.
        """
        ma, mb = self.trusted_moduli(a), self.trusted_moduli(b)
        if ma.size == 0 or mb.size == 0:
            return 0.0
        full = self.p >= self.n + 1
        limit = math.inf if full else float(min(ma[-1], mb[-1]))
        mods = np.sort(np.concatenate([ma, mb]))
        mods = mods[mods < limit]
        if mods.size == 0:
            return limit
        if full:
            return float(mods[-1]) * 2.0
        cand = np.concatenate([mods, [limit]])
        ratios = cand[1:] / np.maximum(cand[:-1], 1e-300)
        i = int(np.argmax(ratios))
        return float(math.sqrt(cand[i] * cand[i + 1]))

    def counts(self, s: _State, radius: float) -> tuple[int, int]:
        lam = s.eigs[: self.trusted(s)]
        if lam.size == 0:
            return 0, 0
        scale = float(np.max(np.abs(lam)))
        real = np.abs(lam.imag) <= 1e-6 * np.abs(lam) + 1e-13 * (1.0 + scale)
        inside = np.abs(lam) < radius
        return int(np.sum(real & inside & (lam.real < 0))), int(np.sum(real & inside & (lam.real > 0)))

    def singular_match(self, a: _State, b: _State) -> tuple[int, bool]:
        """Zero crossings of singular values of ``B`` followed by their vectors.

        Along a path the analytic SVD ``B = U S V^T`` has singular values that
        pass through zero where ``B`` is singular; a computed SVD returns
        ``|sigma|`` and flips one of the two vectors instead. Triplets of ``a``
        and ``b`` are matched by ``|v_a . v_b|`` (at least 0.6, with the left
        vectors agreeing too); a matched pair with ``sign(u_a . u_b) sign(v_a . v_b) < 0``
        crossed zero. Unlike eigenvalues these vectors are real and robust, so
        two nearby crossings in opposite directions are both seen.

        Returns ``(crossings, resolved)``; ``resolved`` is false when one of the
        trusted smallest triplets of ``a`` found no partner at ``b`` (the step is
        too long for the test to follow them, see :meth:`scan_bps`).
        """
        if a.sing.size == 0 or not (np.all(np.isfinite(a.sing)) and np.all(np.isfinite(b.sing))):
            return 0, True
        k = max(1, a.sing.size // 2 + 1)  # the better converged half of the block
        ua, va = np.asarray(a.sing_u)[:, :k], a.sing_v[:, :k]
        ub, vb = np.asarray(b.sing_u)[:, :k], b.sing_v[:, :k]
        ov, ou = va.T @ vb, ua.T @ ub
        used_a, used_b, c = set(), set(), 0
        for flat in np.argsort(-np.abs(ov), axis=None):
            i, j = np.unravel_index(flat, ov.shape)
            if abs(ov[i, j]) < 0.6:
                break
            if i in used_a or j in used_b or abs(ou[i, j]) < 0.6:
                continue
            used_a.add(i)
            used_b.add(j)
            if ov[i, j] * ou[i, j] < 0:
                c += 1
        resolved = all(i in used_a for i in range(k))
        return c, resolved

    def singular_flips(self, a: _State, b: _State) -> int:
        return self.singular_match(a, b)[0]

    def crossings(self, a: _State, b: _State) -> int:
        """Number of real eigenvalues of ``B`` that crossed zero between ``a`` and ``b``."""
        det_changed = a.det_sign * b.det_sign < 0
        c = 0
        if self.with_eigs:
            r = self.window(a, b)
            na, pa = self.counts(a, r)
            nb, pb = self.counts(b, r)
            dn, dp = nb - na, pb - pa
            if dn * dp < 0:
                c = min(abs(dn), abs(dp))
            # (eigenvector-matched sign changes are not used: a real eigenvalue of the
            # non-normal B can change sign through a complex pair without B turning singular)
            c = max(c, self.singular_flips(a, b))
        if det_changed and c % 2 == 0:
            c += 1  # the determinant's parity is exact; trust it over a truncated window
        return c

    def det_ratio(self, s: _State, ref: _State) -> float:
        return s.det_sign * math.exp(max(min(s.log_abs_det - ref.log_abs_det, 700.0), -700.0))

    # -- location ---------------------------------------------------------------------
    def tolerance(self, s: _State) -> float:
        return self.options.locate_tol * max(1.0, abs(s.lam))

    def illinois(self, a: _State, lo: _State, hi: _State, f: Callable[[_State], float]) -> _State:
        """Zero of ``f`` along ``z(sigma)`` between ``lo`` and ``hi`` (bracketing, Illinois).

        Regula falsi whose retained end has its value halved when it is kept
        twice (superlinear, never leaves the bracket), until the bracket is below
        the location tolerance. When the estimates converge from one side (the
        last move below half the tolerance) the next evaluation is placed just
        past the estimate, towards the other end, so that the bracket closes.
        Returns the evaluated point with the smallest ``|f|``; its
        ``located_within`` is the final bracket's width in ``lam``, a bound on
        its error.
        """
        f_lo, f_hi = f(lo), f(hi)
        best, f_best = (lo, f_lo) if abs(f_lo) < abs(f_hi) else (hi, f_hi)
        side = 0
        s_prev = probe = None
        for _ in range(80):
            tol = self.tolerance(best)
            if self.closed(lo, hi, tol):
                break
            if probe is not None:
                s, probe = probe, None
            else:
                s = hi.sigma - f_hi * (hi.sigma - lo.sigma) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo.sigma + hi.sigma)
            if not (min(lo.sigma, hi.sigma) < s < max(lo.sigma, hi.sigma)):
                s = 0.5 * (lo.sigma + hi.sigma)
            m = self.interior_point(a, s, lo, hi)
            if m is None:
                break
            f_m = f(m)
            if abs(f_m) <= abs(f_best):
                best, f_best = m, f_m
            if f_m == 0.0:
                lo = hi = m
                break
            if s_prev is not None and abs(m.sigma - s_prev) <= 0.5 * tol:
                other = lo if (f_m > 0) == (f_hi > 0) else hi  # the end where f has the other sign
                # 0.9 tolerances in lam as well as in sigma (lam may move faster than sigma)
                slope = abs(other.lam - m.lam) / max(abs(other.sigma - m.sigma), 1e-300)
                probe = m.sigma + math.copysign(0.9 * tol / max(1.0, slope), other.sigma - m.sigma)
            s_prev = m.sigma
            if (f_m > 0) == (f_hi > 0):
                hi, f_hi = m, f_m
                if side == 1:
                    f_lo *= 0.5
                side = 1
            else:
                lo, f_lo = m, f_m
                if side == -1:
                    f_hi *= 0.5
                side = -1
        return dataclasses.replace(best, located_within=float(abs(hi.lam - lo.lam)))

    @staticmethod
    def closed(lo: _State, hi: _State, tol: float) -> bool:
        """Whether a bracket is closed: within ``tol`` in ``sigma`` and in ``lam`` (``locate_tol`` is a
        tolerance in the parameter; along a family that turns, ``lam`` can move faster than ``sigma``)."""
        return abs(hi.sigma - lo.sigma) <= tol and abs(hi.lam - lo.lam) <= tol

    def interior_point(self, a: _State, sigma: float, lo: _State, hi: _State) -> _State | None:
        """A point of the family strictly inside ``(lo, hi)``: at ``sigma`` if its correction converges.

        Beside a branch point the correction from ``z_a + sigma t_a`` (a step away) can fail:
        the bordered matrix is singular at the point. It is retried from the nearer bracket end
        (a guess as close as the bracket is narrow), then at other points of the bracket, any of
        which shrinks it; ending the location at the first failure would leave the point as far
        off as the last bracket was wide (docs/findings/2026-12-22-location-accuracy.md).
        """
        m = self.point_at(a, sigma, polish=1, near=(lo, hi))
        for frac in (0.5, 0.3, 0.7):
            if m is not None:
                break
            m = self.point_at(a, lo.sigma + frac * (hi.sigma - lo.sigma), polish=1, near=(lo, hi))
        return m

    def locate_fold(self, a: _State, b: _State) -> _State:
        return self.illinois(a, a, b, lambda s: float(s.t[-1]))

    def onto_fold(self, bp: _State, fold: _State, a: _State, b: _State) -> _State:
        """A branch point located beside a fold at which ``B`` is singular: the two are one point.

        On the branch born at a pitchfork, ``lam`` turns where the branch meets the one it
        bifurcates from (``lam - lam* ~ amplitude^2``), so the pitchfork is a fold of the
        branch at which ``F_z`` has a two-dimensional kernel and ``B`` is singular, while at a
        plain fold ``B`` is regular. The fold is a regular zero of ``t_lam`` and is located to
        the tolerance; the branch point's own location cannot be: beside it the corrections
        from the step's start land on either branch, and its bracket stays wide. A branch
        point whose final bracket holds the fold, when ``B`` is singular at the fold (the test
        of :meth:`genuine`), is replaced by the fold's point.
        """
        width = max(bp.located_within or 0.0, 2.0 * self.tolerance(fold))
        if abs(bp.lam - fold.lam) > width or not self.genuine(fold, a, b):
            return bp
        return dataclasses.replace(fold, note="at a fold where B is singular (a pitchfork crossed on its "
                                              "bifurcating branch): located as the fold")

    def locate_bps(self, a: _State, lo: _State, hi: _State, c: int, depth: int = 0,
                   span: tuple[float, float] | None = None) -> list[tuple[_State, int]]:
        """Branch points between ``lo`` and ``hi`` holding ``c`` crossings in all (``span``: the
        step's interval in ``sigma``, which the polish of an even crossing does not leave)."""
        if c == 0:
            return []
        if span is None:
            span = (min(lo.sigma, hi.sigma), max(lo.sigma, hi.sigma))
        for _ in range(200):
            odd = lo.det_sign * hi.det_sign < 0
            if self.closed(lo, hi, self.tolerance(hi)):
                located = self._finish_bp(a, lo, hi, odd)
                if not odd and c >= 2:
                    located = self.polish_multiple(a, located, c, span)
                return [(dataclasses.replace(located, located_within=abs(hi.lam - lo.lam)), c)]
            if odd and c == 1:
                s = self.illinois(a, lo, hi, lambda s_: self.det_ratio(s_, a))
                return [(s, 1)]
            m = None
            # Next to a multiple point the corrector from z_a (a step away) may fail: B is singular
            # there and nearly so around. Any interior point splits the bracket, so points off the
            # middle are tried, each also from the nearer bracket end (an excellent guess). Before,
            # the first failure ended the search with the bracket's end: IOOIOO's double point on
            # the 6-bigon ring (w/t = 8) came out at 33.81596 deg from a bracket 4.7e-4 wide,
            # where the pair's singular values of F_u vanish together at 33.8165.
            for frac in (0.5, 0.3, 0.7, 0.15, 0.85):
                m = self.point_at(a, lo.sigma + frac * (hi.sigma - lo.sigma), polish=1, near=(lo, hi))
                if m is not None:
                    break
            if m is None:
                return [(dataclasses.replace(hi, located_within=abs(hi.lam - lo.lam)), c)]
            if m.det_sign == 0.0:
                return [(dataclasses.replace(m, located_within=0.0), c)]  # B exactly singular: the branch point
            cl, cr = self.crossings(lo, m), self.crossings(m, hi)
            if cl > 0 and cr > 0 and depth < 40:
                return self.locate_bps(a, lo, m, cl, depth + 1, span) + self.locate_bps(a, m, hi, cr, depth + 1, span)
            if cl > 0:
                hi, c = m, cl
            elif cr > 0:
                lo, c = m, cr
            else:
                # counts lost (window too small): keep the half where det changed, else the nearer zero
                if lo.det_sign * m.det_sign < 0:
                    hi = m
                else:
                    lo = m
        return [(dataclasses.replace(hi, located_within=abs(hi.lam - lo.lam)), c)]

    def scan_bps(self, a: _State, lo: _State, hi: _State, depth: int) -> list[tuple[_State, int]]:
        """Branch points between ``lo`` and ``hi``.

        When the end-point tests see no crossing but the smallest singular
        triplets could not be followed across the interval (their vectors turned
        too far), the interval is halved and both halves examined, ``depth``
        levels: a step too long for the test functions is never trusted.
        """
        c = self.crossings(lo, hi)
        if c > 0:
            return self.locate_bps(a, lo, hi, c)
        if depth <= 0 or not self.with_eigs or self.singular_match(lo, hi)[1]:
            return []
        m = self.point_at(a, 0.5 * (lo.sigma + hi.sigma))
        if m is None:
            return []
        return self.scan_bps(a, lo, m, depth - 1) + self.scan_bps(a, m, hi, depth - 1)

    def sv_multiplicity(self, s: _State) -> int | None:
        """Dimension of the kernel of ``B`` at a located branch point, from its singular values.

        The number of smallest singular values below the widest gap (ratio) among the
        first half of the computed ones, if that gap exceeds ``1e3``; else ``None``.
        At a branch point of multiplicity ``m`` the bordered matrix ``B`` has an
        ``m``-dimensional kernel; the eigenvalue counts can miss one of two
        eigenvalues that cross together (a double point held by a symmetry).
        """
        if not self.with_eigs:
            return None
        gap = _widest_gap(s.sing)
        if gap is None:
            return None
        k, ratio, _ = gap
        return k + 1 if ratio >= 1e3 else None

    def dipping(self, s: _State, a: _State, b: _State) -> int:
        """How many singular values of ``B`` at ``s`` lie below a tenth of the smallest at ``a`` and ``b``.

        The singular values that vanish at a branch point dip there from their size at
        the ends of the step; one as small at both ends belongs to a nearly singular
        direction along the whole step, not to this point.
        """
        if not self.with_eigs or s.sing.size == 0:
            return 0
        ends = [float(x.sing[0]) for x in (a, b) if x.sing.size and np.isfinite(x.sing[0])]
        if not ends or not np.all(np.isfinite(s.sing)):
            return 0
        return int(np.sum(np.asarray(s.sing) < 0.1 * min(ends)))

    def same_bp(self, s1: _State, s2: _State) -> bool:
        """Whether two located branch points are one.

        Within twice the location tolerance they are. A multiple point is located
        less sharply: its eigenvalues cross together, and each bisection stops on
        one of them, so the two locations of one double point can differ by a few
        hundred tolerances in the parameter (and, with a tight ``locate_tol``, by
        ``~1e-7`` whatever the tolerance), more in arclength. Two locations whose
        parameter values agree to ``max(1e3 tol, 1e-6 max(1, |lam|))`` and at *each*
        of which ``B`` has a kernel of dimension ``>= 2`` are one multiple point (two
        distinct multiple points that close could not be told apart anyway).
        """
        tol = self.tolerance(s2)
        if abs(s2.sigma - s1.sigma) <= 2.0 * tol:
            return True
        if abs(s2.lam - s1.lam) > max(1e3 * tol, 1e-6 * max(1.0, abs(s2.lam))):
            return False
        m1, m2 = self.sv_multiplicity(s1), self.sv_multiplicity(s2)
        return m1 is not None and m2 is not None and m1 >= 2 and m2 >= 2

    def genuine(self, s: _State, a: _State, b: _State) -> bool:
        """A located branch point must make ``B`` (nearly) singular.

        Its smallest singular value must be below a tenth of the larger of those
        at the ends of the step; otherwise the detection was spurious and is dropped.
        """
        if not self.with_eigs or s.sing.size == 0 or not np.isfinite(s.sing[0]):
            return True
        ends = max(float(a.sing[0]), float(b.sing[0]))
        return s.det_sign == 0.0 or float(s.sing[0]) <= 0.1 * ends or self.extra_small(s, a, b) >= 1

    def extra_small(self, s: _State, a: _State, b: _State) -> int:
        """How many more singular values of ``B`` are small at ``s`` than at the step's ends.

        "Small" is below the widest gap (in ratio) among the smaller half of the singular
        values at the ends. A flat strip keeps a nearly singular direction along the whole
        step (w/t = 20: a singular value ~1e-8 at every point below 3 deg), so the smallest
        singular value at a branch point located to the tolerance (~1e-9) is not a tenth of
        the ends'; the point shows instead as one small singular value more than the ends have.
        """
        taus = []
        for x in (a, b):
            gap = _widest_gap(x.sing)
            if gap is None or gap[1] < 1e2:
                return 0  # no clear gap: nothing persistently small
            taus.append(gap[2])
        tau = min(taus)
        sv_s = np.asarray(s.sing, dtype=np.float64)
        if not np.all(np.isfinite(sv_s)):
            return 0
        n_ends = max(int(np.sum(np.asarray(x.sing) < tau)) for x in (a, b))
        return int(np.sum(sv_s < tau)) - n_ends

    def refine_dip(self, a: _State, lo: _State, hi: _State, depth: int) -> list[tuple[_State, int]]:
        """Branch points hidden in an interval beside a ``log|det B|`` dip.

        Two branch points closer together than the step, whose eigenvalues
        cross in opposite directions, change neither ``sign det B`` nor the
        eigenvalue counts at the ends. The interval is sampled at
        ``det_refine_points`` interior points; each piece is tested again, and
        a piece that still holds a dip (an interior sample lower than both of
        its neighbours by ``det_dip``) is refined further, ``depth`` levels.
        """
        m = self.options.det_refine_points
        pieces = [lo]
        for sigma in np.linspace(lo.sigma, hi.sigma, m + 2)[1:-1]:
            s = self.point_at(a, float(sigma), polish=1)
            if s is not None:
                pieces.append(s)
        pieces.append(hi)
        out = []
        for left, right in zip(pieces[:-1], pieces[1:]):
            out += self.scan_bps(a, left, right, 0)
        if not out and depth > 1:
            lds = [p.log_abs_det for p in pieces]
            for i in range(1, len(pieces) - 1):
                if lds[i] < lds[i - 1] - self.options.det_dip * 0.25 and lds[i] < lds[i + 1] - self.options.det_dip * 0.25:
                    out += self.refine_dip(a, pieces[i - 1], pieces[i], depth - 1)
                    out += self.refine_dip(a, pieces[i], pieces[i + 1], depth - 1)
        return out

    def kernel_ratio(self, s: _State) -> float:
        """``s_2(F_u) / s_1(F_u)`` at ``s``: how clearly the kernel of a simple point stands apart."""
        fz = s.fz if s.fz is not None else self.k.jacobian(s.z, self.pfixed)
        sv = np.linalg.svd(np.asarray(fz)[:, :-1], compute_uv=False)
        return float(sv[-2] / max(sv[-1], 1e-300))

    def kernel_gap(self, s: _State, m: int) -> float:
        """The ``m``-th smallest singular value of ``F_u`` at ``s`` (a dense SVD)."""
        fz = s.fz if s.fz is not None else self.k.jacobian(s.z, self.pfixed)
        fu = np.asarray(fz)[:, :-1]  # F_z = [F_u | F_lam]
        return float(np.linalg.svd(fu, compute_uv=False)[-m])

    def polish_multiple(self, a: _State, s: _State, m: int, span: tuple[float, float]) -> _State:
        """The point near ``s`` where ``F_u`` comes closest to a kernel of dimension ``m``.

        Why: an even crossing is located by bisection on eigenvalue counts of ``B``, but the
        eigenvalues of the non-normal ``B`` that leave together may form a complex pair whose
        real part changes sign a little away from where ``F_u`` is singular: on the 6-bigon ring
        IOOIOO (w/t = 8) the double point came out 1e-4..6e-4 deg short, depending on the step.
        The kernel, not the eigenvalues, defines the point: the ``m`` smallest singular values of
        ``F_u`` vanish there, each like ``|sigma - sigma*|``. So ``f = s_m(F_u)`` (dense SVD) is
        minimised along ``z(sigma)``: steps out both ways, doubling from ten location tolerances,
        until ``f`` rises (inside ``span``), then golden-section search to the location
        tolerance. Returns ``s`` when no such bracket is found or nothing is smaller.
        """
        f_s = self.kernel_gap(s, m)
        best, f_best = s, f_s
        tol = self.tolerance(s)
        ends = []
        for direction in (-1.0, 1.0):
            h, run_min, end = 10.0 * tol, f_s, None
            while span[0] <= s.sigma + direction * h <= span[1] and h < 1e6 * tol:
                pt = self.point_at(a, s.sigma + direction * h, polish=1, near=(s,))
                if pt is None:
                    break
                fx = self.kernel_gap(pt, m)
                if fx < f_best:
                    best, f_best = pt, fx
                if fx > run_min:  # rising: the minimum is bracketed on this side
                    end = pt
                    break
                run_min = fx
                h *= 2.0
            ends.append(end)
        if None in ends:
            return best
        lo_x, hi_x = ends[0].sigma, ends[1].sigma
        ratio = 0.5 * (math.sqrt(5.0) - 1.0)
        x1, x2 = hi_x - ratio * (hi_x - lo_x), lo_x + ratio * (hi_x - lo_x)
        p1, p2 = self.point_at(a, x1, polish=1, near=(best,)), self.point_at(a, x2, polish=1, near=(best,))
        f1 = None if p1 is None else self.kernel_gap(p1, m)
        f2 = None if p2 is None else self.kernel_gap(p2, m)
        for _ in range(200):
            if p1 is None or p2 is None or hi_x - lo_x <= tol:
                break
            for p_, fp in ((p1, f1), (p2, f2)):
                if fp < f_best:
                    best, f_best = p_, fp
            if f1 < f2:  # the minimum lies in [lo, x2]
                hi_x, x2, p2, f2 = x2, x1, p1, f1
                x1 = hi_x - ratio * (hi_x - lo_x)
                p1 = self.point_at(a, x1, polish=1, near=(best,))
                f1 = None if p1 is None else self.kernel_gap(p1, m)
            else:  # in [x1, hi]
                lo_x, x1, p1, f1 = x1, x2, p2, f2
                x2 = lo_x + ratio * (hi_x - lo_x)
                p2 = self.point_at(a, x2, polish=1, near=(best,))
                f2 = None if p2 is None else self.kernel_gap(p2, m)
        return best

    def _finish_bp(self, a: _State, lo: _State, hi: _State, odd: bool) -> _State:
        if odd:
            f_lo, f_hi = self.det_ratio(lo, a), self.det_ratio(hi, a)
            s = lo.sigma - f_lo * (hi.sigma - lo.sigma) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo.sigma + hi.sigma)
        else:
            s = 0.5 * (lo.sigma + hi.sigma)
        m = self.point_at(a, s, polish=1)
        return m if m is not None else hi

    def locate_event(self, a: _State, b: _State, name: str) -> _State:
        return self.illinois(a, a, b, lambda s: s.measures[name])


def _params_of(problem: Problem, param: str, pfixed: dict, z: np.ndarray) -> dict[str, float]:
    values = dict(pfixed)
    values[param] = float(z[-1])
    for i, name in enumerate(problem.free_params):
        values[name] = float(z[problem.n_unknowns - len(problem.free_params) + i])
    return {k: float(values[k]) for k in problem.params}


def _tests_of(tr: _Tracer, s: _State, next_ds: float) -> dict[str, float]:
    lam = s.eigs
    nearest = float(lam[0].real) if lam.size and np.isfinite(lam[0]) else float("nan")
    neg, pos = tr.counts(s, tr.window(s, s)) if tr.with_eigs else (-1, -1)
    return {
        "fold": float(s.t[-1]),
        "det_sign": s.det_sign,
        "log_abs_det": s.log_abs_det,
        "eig_nearest": nearest,
        "eig_neg": float(neg),
        "eig_pos": float(pos),
        "next_ds": float(next_ds),
    }


def trace(
    problem: Problem,
    start,
    param: str | None = None,
    *,
    params: dict | None = None,
    bounds: tuple[float, float] | None = None,
    direction: int = 1,
    options: ContinuationOptions | None = None,
    callback: Callable[[Branch, int], Any] | None = None,
    writer=None,
    path=None,
    force: bool = False,
    name: str | None = None,
    stability: Callable[[np.ndarray, dict], int] | None = None,
    data: dict | None = None,
    stability_every: int = 1,
    **option_changes,
) -> Branch:
    """Trace a branch of ``F(u, p) = 0`` in the parameter ``param``.

    Args:
        problem: the :class:`Problem`.
        start: an initial guess ``u0`` of shape ``(n,)`` (first corrected by
            Newton at ``lam = params[param]``), or a :class:`BranchStart`
            (e.g. from :func:`continuation.switch`).
        param: the continued parameter (taken from ``start`` when it is a BranchStart).
        params: values of the parameters (defaults: ``problem.params``).
        bounds: ``(lo, hi)`` for the continued parameter; the branch ends
            exactly on a bound with an ``end`` point.
        direction: ``+1`` or ``-1``, sign of the first step in ``lam``
            (ignored for a BranchStart, which carries its direction).
        options: :class:`ContinuationOptions`; keyword arguments override fields.
        callback: ``callback(branch, index)`` after every accepted point. A
            truthy return value ends the branch there (a string is kept as the
            reason, else ``"callback"``): the points already accepted by then
            (at most two more: a point is written once its successor is known)
            are written, the last one becomes an ``end`` point with
            ``info["reason"]``, and the status is ``"complete"`` -- a stopping
            rule of the caller's, not a failure.
        writer: an object with ``append(point)``, ``add_special(sp)``,
            ``set_status(s)`` (e.g. :class:`continuation.store.BranchWriter`),
            called as the branch grows so a killed run keeps what it had.
        path: an HDF5 file to stream the branch into as ``/branches/<name>``
            (with its options, so :func:`continue_branch` can resume it);
            an existing branch of that name is refused unless ``force``.
        name: branch name (required with ``path``).
        stability: optional ``stability(u, params) -> int`` (number of unstable
            directions, ``-1`` unknown) evaluated at every ``stability_every``-th
            point, at every special point and at the points on both sides of
            each one (so a change of stability is bracketed by its special
            point); other points store ``-1``.
        stability_every: ``k >= 1`` (see ``stability``).
        data: values of the problem's ``data`` arrays for this branch (stored
            with the branch options so a resume uses the same).

    Returns:
        The :class:`Branch`, whose ``status`` is ``"complete"`` or ``"failed: <why>"``.
    """
    options = (options or ContinuationOptions()).replace(**option_changes) if option_changes else (options or ContinuationOptions())
    if isinstance(start, BranchStart):
        param = start.param
        values = problem.param_values({k: v for k, v in start.params.items() if k in problem.params})
        problem.check_param(param)
    else:
        if param is None:
            raise ProblemError("trace needs the name of the continued parameter")
        problem.check_param(param)
        values = problem.param_values(params)
        if direction not in (1, -1):
            raise ProblemError(f"direction must be +1 or -1, got {direction!r}")
    for ev in options.events:
        if ev not in problem.measures:
            raise ProblemError(f"event measure {ev!r} is not a measure of this problem; measures: {', '.join(problem.measures)}")
    lo, hi = bounds if bounds is not None else (-math.inf, math.inf)
    if not (lo < hi) or math.isnan(lo) or math.isnan(hi):
        raise ProblemError(f"bounds must satisfy lo < hi, got {bounds!r}")
    stability = _every(stability, stability_every)

    tr = _Tracer(problem, param, values, options, data)
    stored_data = {k: np.asarray(v, dtype=np.float64).tolist() for k, v in (data or {}).items()}
    branch = Branch(
        param,
        tuple(problem.params),
        tuple(problem.measures),
        problem.n_unknowns,
        name=name,
        description=problem.description,
        units=problem.units,
        options={**options.to_dict(), "bounds": [lo, hi], **({"data": stored_data} if stored_data else {})},
        parent=start.parent if isinstance(start, BranchStart) else None,
        parent_point=start.parent_point if isinstance(start, BranchStart) else -1,
        problem=problem,
    )

    if path is not None:
        if writer is not None:
            raise ProblemError("give either path or writer, not both")
        if not name:
            raise ProblemError("streaming a branch to a file needs a branch name")
        writer = BranchWriter(path, name, branch, force=force)
        try:
            return _start_and_run(tr, branch, problem, start, values, param, direction, options, (lo, hi),
                                  callback, writer, stability)
        except ContinuationError as error:
            # the file says why the branch has no points, and is not left "running"
            writer.set_status(f"failed: {error}")
            raise
        finally:
            writer.close()
    return _start_and_run(tr, branch, problem, start, values, param, direction, options, (lo, hi),
                          callback, writer, stability)


def _start_and_run(tr, branch, problem, start, values, param, direction, options, bounds, callback, writer,
                   stability) -> Branch:
    n = problem.n_unknowns
    if isinstance(start, BranchStart):
        z0 = np.asarray(start.z, dtype=np.float64)
        d = np.asarray(start.direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        first = tr.evaluate(z0, d, d, max_iter=50)
        if first is None:
            raise ContinuationError("the start point of the branch did not converge")
        if start.on_branch:
            # z0 is the located branch point; [F_z; d^T] is singular there (its kernel holds the
            # parent's tangent), so Newton would drift along the parent branch: keep z0 itself.
            first.z = z0
        # At a branch point B is singular; orient the first step by the given direction.
        first.t = d
        skip_first_detection = True
    else:
        u0 = np.asarray(start, dtype=np.float64)
        if u0.shape != (n,):
            raise ProblemError(f"start has shape {u0.shape}, the problem has {n} unknowns")
        # Newton at fixed lam is the corrector with the hyperplane lam = lam0 (one compiled kernel)
        e_lam = np.zeros(n + 1)
        e_lam[-1] = 1.0
        z_start = np.concatenate([u0, [values[param]]])
        first = tr.evaluate(z_start, e_lam, float(direction) * e_lam, max_iter=50)
        if first is None:
            raise ContinuationError(
                f"Newton did not converge at the start ({param}={values[param]:.6g}): "
                f"max|F| = {tr.residual_norm(z_start):.3e} at the initial guess"
            )
        # re-analyse bordered by its own tangent, as every later point is (eigenvalue counts compare)
        again = tr.evaluate(first.z, first.t, first.t)
        if again is not None:
            again.z = first.z  # the point itself stays exactly on lam = lam0
            first = again
        skip_first_detection = False
    return _run(tr, branch, first, options.ds, bounds, callback, writer, stability, skip_first_detection)


def _every(stability, every):
    """``stability`` tagged with its spacing ``every`` (checked), or ``None``."""
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise ProblemError(f"stability_every must be a positive integer, got {every!r}")
    if stability is None:
        return None
    return (stability, every)


def continue_branch(problem: Problem, branch: Branch, *, writer=None, callback=None, stability=None,
                    stability_every: int = 1, checkpoint: dict | None = None, **option_changes) -> Branch:
    """Continue an interrupted ``branch`` (``status == "running"``) from its file's checkpoint.

    A streamed branch carries, with each accepted point it writes, a checkpoint
    of the loop (see :func:`trace`): the full analysed state of that point
    (tangent, determinant, the eigen- and singular blocks that warm-start the
    next point), the step to try next and the test decisions already taken.
    Continuing from it repeats exactly what the uninterrupted run did next, so
    the resumed branch has the same points, special points and labels.
    ``checkpoint`` defaults to ``writer.checkpoint`` (set by
    :func:`continuation.store.open_for_resume`, which also trims ``branch`` to
    the rows the checkpoint covers). Without one (a file written before
    checkpoints existed) the last stored point is corrected and analysed again
    and the run goes on from there (test decisions at that point may differ).

    Points are appended to ``branch`` (and ``writer``).
    """
    if len(branch) == 0:
        raise ContinuationError(f"branch {branch.name!r} has no points to resume from")
    if checkpoint is None:
        checkpoint = getattr(writer, "checkpoint", None)
    opts = dict(branch.options)
    bounds = tuple(opts.pop("bounds", (-math.inf, math.inf)))
    data = opts.pop("data", None)
    opts["events"] = tuple(opts.get("events", ()))
    options = ContinuationOptions(**{k: v for k, v in opts.items() if k in {f.name for f in dataclasses.fields(ContinuationOptions)}})
    if option_changes:
        options = options.replace(**option_changes)
    last = branch.point(len(branch) - 1)
    tr = _Tracer(problem, branch.param, dict(last.params), options, data)
    branch.problem = problem
    stability = _every(stability, stability_every)
    if checkpoint is not None:
        values = checkpoint["values"]
        if int(values["n_points"]) != len(branch):
            raise ContinuationError(
                f"branch {branch.name!r}: its checkpoint covers {values['n_points']} points but {len(branch)} are loaded")
        state = state_from_arrays(checkpoint["arrays"], problem.measures)
        if state.z.shape != (problem.n_unknowns + 1,):
            raise ContinuationError(f"branch {branch.name!r}: its checkpoint does not fit this problem")
        return _run(tr, branch, state, float(values["ds"]), bounds, callback, writer, stability,
                    skip_first_detection=bool(values["skip_first_detection"]), append_first=False,
                    resumed=_Resumed(dip=bool(values["dip"]), checks_done=bool(values["checks_done"]),
                                     stab_next=bool(values["stab_next"])))
    z = np.concatenate([last.u, [last.params[branch.param]]])
    state = tr.evaluate(z, np.asarray(last.tangent), np.asarray(last.tangent))
    if state is None:
        raise ContinuationError(f"the last stored point of branch {branch.name!r} no longer solves the problem")
    state.t = np.asarray(last.tangent)
    ds = float(last.tests.get("next_ds", options.ds))
    return _run(tr, branch, state, ds, bounds, callback, writer, stability, skip_first_detection=False, append_first=False)


@dataclasses.dataclass(frozen=True)
class _Resumed:
    """Loop flags restored from a checkpoint (see :func:`_run`)."""

    dip: bool  # the dip search between the checkpointed point and its successor was run
    checks_done: bool  # the loop's end checks were already made with this point current
    stab_next: bool  # the next recorded point gets its stability evaluated


@dataclasses.dataclass
class _Step:
    """An accepted step from ``a``: the new point, what lies between, and the step sizes."""

    b: _State
    found: list  # (sigma, kind, state, multiplicity) between a and b, sorted along the step
    end_value: float | None  # the bound b landed on, if any
    ds: float  # the step that reached b
    next_ds: float  # the step to try from b


def _run(tr: _Tracer, branch: Branch, a: _State, ds: float, bounds, callback, writer, stability,
         skip_first_detection: bool, append_first: bool = True, resumed: _Resumed | None = None) -> Branch:
    """The continuation loop.

    A point is written once its successor is known (one point of delay): a
    local minimum of ``log|det B|`` at a point deeper than ``det_dip`` on both
    sides marks a likely pair of nearby branch points whose crossings cancel,
    and both intervals beside it are searched (``scan_bps``) before the point
    and the special points before it are written in order.

    Each regular point is written with a checkpoint (when the writer takes
    one): the point's full state, the step to try from it and the loop's
    decisions about it. Restarting the loop from a checkpoint (``resumed``)
    recomputes the unwritten successor exactly as the first run did, with the
    dip search it had decided on, and skips the end checks it had passed.
    """
    problem, param, options = tr.problem, tr.param, tr.options
    lo, hi = bounds
    prefix = {"fold": "F", "bp": "B", "event": "E", "user": "U"}
    counters = {kind: sum(1 for s in branch.special if s.kind == kind) for kind in prefix}

    stab_fn, stab_every = stability if stability is not None else (None, 1)
    stab_next = [stab_fn is not None and resumed is not None and resumed.stab_next]  # the point after a special point is always evaluated
    stop_reason: list[str | None] = [None]  # set by a truthy callback return
    checkpoints = writer is not None and getattr(writer, "takes_checkpoints", False)

    def record(s: _State, step: float, next_ds: float, force_stability: bool = False,
               checkpoint: dict | None = None) -> int:
        u = s.z[:-1]
        pv = _params_of(problem, param, tr.pfixed_values, s.z)
        st = -1
        if stab_fn is not None and (force_stability or stab_next[0] or len(branch) % stab_every == 0):
            st = int(stab_fn(u, pv))
            stab_next[0] = False
        point = Point(u=u.copy(), params=pv, measures=dict(s.measures), tangent=s.t.copy(), step=float(step),
                      tests=_tests_of(tr, s, next_ds), stability=st)
        index = branch.append(point)
        if writer is not None:
            if checkpoints and checkpoint is not None:
                values = {**checkpoint, "ds": float(next_ds), "stab_next": bool(stab_next[0]),
                          "n_points": len(branch), "n_special": len(branch.special)}
                writer.append(point, checkpoint={"arrays": state_to_arrays(s, problem.measures), "values": values})
            else:
                writer.append(point)
        if callback is not None:
            verdict = callback(branch, index)
            if verdict and stop_reason[0] is None:
                stop_reason[0] = verdict if isinstance(verdict, str) else "callback"
        return index

    def special(kind: str, s: _State, step: float, next_ds: float, multiplicity: int = 1, info=None, label=None,
                index=None, sides=None):
        if sides is not None:
            # the stability index just before and just after the point along the branch: at the
            # point itself an eigenvalue of the second variation is zero and its sign is noise
            info = {**(info or {}), **side_stability(*sides)}
        if label is None:
            counters[kind] += 1
            label = f"{prefix[kind]}{counters[kind]}"
        if stab_fn is not None:
            # both sides of a special point: the point before it (if not yet known) and the next one
            before = len(branch) - 1 if index is None else index - 1
            if before >= 0 and branch.point(before).stability < 0:
                pt = branch.point(before)
                st = int(stab_fn(pt.u, dict(pt.params)))
                branch.set_stability(before, st)
                if writer is not None:
                    writer.set_stability(before, st)
            if index is not None and branch.point(index).stability < 0:
                pt = branch.point(index)
                st = int(stab_fn(pt.u, dict(pt.params)))
                branch.set_stability(index, st)
                if writer is not None:
                    writer.set_stability(index, st)
        if index is None:
            index = record(s, step, next_ds, force_stability=True)
        stab_next[0] = stab_fn is not None
        if kind == "bp" and problem.describe_kernel is not None:

            try:
                vecs = kernel_at(problem, param, s.z, s.t, tr.pfixed, multiplicity, fz=s.fz)
                info = {**(info or {}), **dict(problem.describe_kernel(s.z[:-1], branch.point(index).params, vecs))}
            except Exception as error:  # a description is optional: never lose the point for it
                info = {**(info or {}), "mode": f"undescribed ({type(error).__name__}: {error})"}
            ratio = info.get("kernel_ratio")
            if ratio is not None and ratio < UNCERTAIN_KERNEL_RATIO and "mode" in info:
                info["mode"] = f"{info['mode']} (uncertain: s2/s1 of F_u = {ratio:.2g})"
        sp = SpecialPoint(kind=kind, label=label, index=index, params=branch.point(index).params,
                          measures=dict(s.measures), multiplicity=multiplicity, info=dict(info or {}))
        branch.add_special(sp)
        if writer is not None:
            writer.add_special(sp)
        return sp

    def finish(status: str):
        branch.status = status
        if writer is not None:
            writer.set_status(status)
        return branch

    def detect(a0: _State, b: _State) -> list:
        """Special points strictly between ``a0`` (sigma = 0) and ``b``, sorted along the step."""
        found = []
        fold = None
        if options.detect_folds and a0.t[-1] * b.t[-1] < 0:
            fold = tr.locate_fold(a0, b)
            found.append((fold.sigma, "fold", fold, 1))
        if options.detect_bps:
            bps = []
            for s_, m in sorted(tr.scan_bps(a0, a0, b, options.det_refine_depth), key=lambda x: x[0].sigma):
                if not tr.genuine(s_, a0, b):
                    continue
                if bps and tr.same_bp(bps[-1][0], s_):
                    # the split search reached the same point from both halves: one point, and
                    # write_specials takes its multiplicity from the kernel of B
                    bps[-1] = (bps[-1][0], max(bps[-1][1], m))
                    continue
                bps.append((s_, m))
            if fold is not None and tr.with_eigs:
                bps = [(tr.onto_fold(s_, fold, a0, b), m) for s_, m in bps]
            found.extend((s_.sigma, "bp", s_, m) for s_, m in bps)
        for ev in options.events:
            if a0.measures[ev] * b.measures[ev] < 0:
                s_ = tr.locate_event(a0, b, ev)
                found.append((s_.sigma, "event", s_, 1))
        for v in options.user_values:
            if (a0.lam - v) * (b.lam - v) < 0:
                s_ = tr.point_at_param(a0, b, v)  # lam = v exactly, by a natural-parameter correction
                if s_ is not None:
                    found.append((s_.sigma, "user", s_, 1))
        return sorted(found, key=lambda x: x[0])

    def dip_extras(left: _State, right: _State) -> list:
        """Branch points hidden beside a dip of ``log|det B|``, between ``left`` and ``right``."""
        l0 = dataclasses.replace(left, sigma=0.0)
        return [(s_.sigma, "bp", s_, m) for s_, m in
                tr.refine_dip(l0, l0, right, options.det_refine_depth) if tr.genuine(s_, l0, right)]

    def advance(a: _State, ds: float, skip: bool):
        """The accepted step from ``a`` (a :class:`_Step`), or the reason the branch fails (a str).

        A failed corrector or a tangent that turns more than ``max_turn`` shrinks
        the step; a step over a bound is landed on it.
        """
        while True:
            # next to a branch point the Jacobian is nearly singular: polish the first step off it
            b = tr.point_at(a, ds, polish=1 if skip else 0)
            # A step is accepted only if the tangent turned less than max_turn and the test
            # functions are resolved: the smallest singular triplets of B can be followed.
            turn_ok = (b is not None and float(a.t @ b.t) >= cos_max
                       and (skip or not tr.with_eigs or tr.singular_match(a, b)[1]))
            if b is None or (not turn_ok and ds > options.ds_min):
                if ds <= options.ds_min * (1 + 1e-12):
                    why = "corrector did not converge" if b is None else "tangent or test functions turned too sharply"
                    return f"failed: {why} at the minimum step ds={options.ds_min:g} from {param}={a.lam:.10g}"
                ds = max(ds * options.shrink, options.ds_min)
                continue
            end_value = None
            if b.lam > hi and a.lam <= hi:
                end_value = hi
            elif b.lam < lo and a.lam >= lo:
                end_value = lo
            if end_value is not None:
                e = tr.point_at_param(a, b, end_value)
                if e is None:
                    ds = max(ds * options.shrink, options.ds_min)
                    if ds <= options.ds_min * (1 + 1e-12):
                        return f"failed: could not land on the bound {param}={end_value:g}"
                    continue
                b = e
            a0 = dataclasses.replace(a, sigma=0.0)  # location families are parametrised from a
            found = [] if skip else detect(a0, b)
            # A fold on a bound (a branch symmetric about the bound, e.g. the bigon at 180 deg)
            # ends the branch there rather than turning it back inside the bounds.
            for f in found:
                if f[1] == "fold" and any(abs(f[2].lam - v) <= 10 * tr.tolerance(f[2]) for v in (lo, hi)):
                    found = [g for g in found if g[0] < f[0]]
                    b = f[2]
                    end_value = min((lo, hi), key=lambda v: abs(v - b.lam))
                    break
            next_ds = min(ds * options.growth, options.ds_max) if b.iterations <= options.easy_iterations else ds
            return _Step(b, found, end_value, ds, next_ds)

    def side_stability(base: _State, s_: _State, sigmas: list) -> dict:
        """``stability_sides``: the index at ``sigma -+ d`` on the location family from ``base``.

        ``d`` is a tenth of the distance to the nearest other located point or end of the
        step, and at most ``SIDE_MAX`` in the parameter; a branch point whose offset in the
        parameter would be below ``SIDE_MIN`` (the stability model's own resolution) gets
        ``-1`` (unknown) on both sides.
        """
        sigma = s_.sigma
        gaps = [abs(x - sigma) for x in sigmas if abs(x - sigma) > 0.0]
        d = 0.1 * min(gaps) if gaps else 0.1 * abs(sigma)
        slope = abs(float(s_.t[-1]))
        if slope * d > SIDE_MAX:
            d = SIDE_MAX / slope
        out = []
        for offset in (-d, d):
            pt = tr.point_at(base, sigma + offset, polish=1, near=(s_,)) if d > 0 else None
            if pt is None or (slope * d < SIDE_MIN and slope > 1e-3):
                out.append(-1)
                continue
            out.append(int(stab_fn(pt.z[:-1], _params_of(problem, param, tr.pfixed_values, pt.z))))
        return {"stability_sides": out, "side_offset": float(d * slope)}

    def write_specials(found, bracket, ds_used, base: _State, end: _State):
        """Write the special points ``found`` on the step from ``base`` to ``end``."""
        sigmas = [0.0, end.sigma] + [f[0] for f in found]
        for sigma, kind, s_, mult in found:
            info = {"sigma": sigma, "bracket": bracket}
            if s_.located_within is not None:
                # the width in the parameter of the bracket the location ended with: the point's
                # own error bound, to be compared with locate_tol * max(1, |lam|)
                info["located_within"] = s_.located_within
            if s_.note is not None:
                info["located"] = s_.note
            elif s_.located_within is not None and s_.located_within > tr.tolerance(s_):
                # say so when the bracket could not be closed to the tolerance asked for
                info["located"] = (f"to {s_.located_within:.1e} in {param} only: the bracket did not close to "
                                   f"locate_tol ({tr.tolerance(s_):.1e})")
            if kind == "bp":
                info["det_changes"] = bool(mult % 2 == 1)
                m_sv = tr.sv_multiplicity(s_)
                if m_sv is not None and m_sv != mult:
                    if m_sv > mult and tr.dipping(s_, base, end) < m_sv:
                        # a small singular value that is as small at the ends of the step does
                        # not cross here (a flat strip's nearly singular second mode: w/t = 8's
                        # B1 read as double): the counts stand
                        info["sv_multiplicity"] = m_sv
                    else:
                        # the kernel of B is what a multiplicity means; counts that disagree
                        # (a pair crossing together, one of them unresolved) are overruled
                        info["counted_multiplicity"] = mult
                        mult = m_sv
            if kind == "bp" and mult == 1 and problem.describe_kernel is not None:
                # s_2 / s_1 of F_u: when small the kernel vector (and the mode read from it) mixes
                # with the next singular direction (a close partner point, a flat strip's nearly
                # singular direction); below UNCERTAIN_KERNEL_RATIO the mode is marked uncertain
                info["kernel_ratio"] = tr.kernel_ratio(s_)
            sides = (base, s_, sigmas) if stab_fn is not None and kind in ("bp", "fold") else None
            special(kind, s_, sigma, ds_used, multiplicity=mult, info=info, sides=sides)

    def has_bp(found):
        return any(k == "bp" for _, k, _, _ in found)

    def write_pending():
        """Write the accepted point ``a`` not yet written, with the special points before it."""
        if pending:
            write_specials(*pending[:3], prev, a)
            record(a, pending[2], pending[3])

    def end_here(reason: str) -> Branch:
        """End the branch at its last accepted point: an ``end`` point with ``reason``, complete."""
        write_pending()
        special("end", a, 0.0, ds, label="END", info={"reason": reason}, index=len(branch) - 1)
        return finish("complete")

    first_checkpoint = {"skip_first_detection": bool(skip_first_detection), "dip": False, "checks_done": False}
    if append_first:
        if not (lo <= a.lam <= hi):
            return finish(f"failed: the start {param}={a.lam:.6g} lies outside the bounds [{lo:.6g}, {hi:.6g}]")
        record(a, 0.0, ds, checkpoint=first_checkpoint)
    cos_max = math.cos(options.max_turn)
    # pending: the accepted point not yet written, with what lies between its predecessor and it
    prev: _State | None = None  # written predecessor of `a` (sigma family from prev reaches a)
    pending = None  # (found, bracket, step, next_ds) of `a` when `a` is not yet written
    # after a checkpoint: the end checks already passed, and whether the dip search runs on this step
    checks_done = resumed is not None and resumed.checks_done
    dip_now = resumed is not None and resumed.dip
    while True:
        if not checks_done:
            if stop_reason[0] is not None:
                return end_here(stop_reason[0])
            if len(branch) + (1 if pending else 0) >= options.max_points:
                return end_here("max_points")
            reached = next((kind for kind, limit in (("fold", options.max_folds), ("bp", options.max_bps))
                            if limit and counters[kind] >= limit
                            and len(branch) - 1 > next(sp.index for sp in reversed(branch.special) if sp.kind == kind)),
                           None)
            if reached is not None:
                # a point past the k-th fold / branch point is written (its stability too): end with the pending one
                return end_here(f"max_{reached}s")
        checks_done = False
        step = advance(a, ds, skip_first_detection)
        skip_first_detection = False
        if isinstance(step, str):
            write_pending()
            return finish(step)
        b, found_ab, end_value, ds, next_ds = step.b, step.found, step.end_value, step.ds, step.next_ds
        if dip_now:
            # the run that wrote the checkpoint searched this step beside the dip at `a`
            found_ab = sorted(found_ab + dip_extras(a, b), key=lambda x: x[0])
            dip_now = False
        if pending is not None:
            found_pa, bracket_pa, step_pa, next_pa = pending
            # a local minimum of log|det B| at `a`: search both sides for a hidden pair
            dip = options.det_dip
            dip_at_a = (options.detect_bps and prev is not None and not has_bp(found_pa) and not has_bp(found_ab)
                        and a.log_abs_det < prev.log_abs_det - dip and a.log_abs_det < b.log_abs_det - dip)
            if dip_at_a:
                found_pa = sorted(found_pa + dip_extras(prev, a), key=lambda x: x[0])
                found_ab = sorted(found_ab + dip_extras(a, b), key=lambda x: x[0])
            write_specials(found_pa, bracket_pa, step_pa, prev, a)
            record(a, step_pa, next_pa, checkpoint={"skip_first_detection": False, "dip": bool(dip_at_a),
                                                    "checks_done": True})
        if end_value is not None:
            write_specials(found_ab, [a.lam, b.lam], ds, a, b)
            special("end", b, float(b.sigma), ds, label="END", info={"reason": "bound"})
            return finish("complete")
        prev = a
        pending = (found_ab, [a.lam, b.lam], ds, next_ds)
        a = b
        ds = next_ds
