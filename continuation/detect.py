"""Evaluation of points along a branch, the test functions between them, and the location
of folds, branch points, events and user values.

A :class:`Tracer` corrects predicted points with the compiled step kernel
(:mod:`continuation.kernels`) and keeps each corrected point with its analysis as a
:class:`State` (tangent, ``sign det B``, ``log|det B|``, eigenvalues of ``B`` nearest zero,
smallest singular triplets, measures). The continuation loop (:mod:`continuation.trace`)
asks it what lies between two consecutive states and where.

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

Location works on the family ``z(sigma)`` of corrections on the hyperplanes
``t_a . (z - z_a) = sigma``, ``sigma in [0, sigma_b]``, each started from the Hermite
interpolant of the family through the points already known (:meth:`Tracer.family_guess`):
Illinois (regula falsi) on ``t_lam`` for folds; for an odd crossing on the singular value
of ``B`` whose triplet crosses zero, followed from the bracket's ends and signed by
``det B`` (:meth:`Tracer.tracked_singular`), else on
``sign(det B) exp(log|det B| - log|det B_a|)``. An interval holding several crossings
(two branch points closer than one step) is split between the estimated zeros of the
crossing triplets, else by bisection on the eigenvalue counts, until each piece holds
one location, located to ``locate_tol * max(1, |lam|)``. Crossings that stay together
are a multiple branch point (``multiplicity`` = number of eigenvalues), located on the
sum of their singular values and polished to the minimum of ``s_m(F_u)``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .kernels import kernels_for
from .options import ContinuationOptions
from .problem import Problem

__all__ = ["State", "Tracer", "state_to_arrays", "state_from_arrays"]


@dataclasses.dataclass
class State:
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
    iterations: int  # Newton iterations of the correction (each a Jacobian and its LU)
    sigma: float = 0.0  # position along the location family
    fz: Any = None  # device (n, n+1): F_z from the corrector's last bordered matrix (None: not kept)
    lu: Any = None  # (n+1, n+1) LU factors of that bordered matrix: chord factors of a later call
    pivots: Any = None  # (n+1,) int32 its row pivots (None with lu: corrections from here take no chord)
    located_within: float | None = None  # a located point: width in lam of the bracket it was found in
    note: str | None = None  # a located point: how it was located, when not by its own test function
    chord_iterations: int = 0  # chord updates of the correction before its Newton iterations

    @property
    def lam(self) -> float:
        return float(self.z[-1])


_STATE_ARRAYS = ("z", "t", "eigs", "eigvecs", "eig_resid", "sing", "sing_u", "sing_v", "ritz")
#: arrays a state may lack (a checkpoint written before they existed): the chord factors
_STATE_OPTIONAL = ("lu", "pivots")
_STATE_SCALARS = ("det_sign", "log_abs_det", "iterations", "sigma")


def state_to_arrays(s: State, measure_names) -> dict[str, np.ndarray]:
    """The arrays that rebuild ``s`` exactly (host copies; measures in ``measure_names`` order)."""
    out = {k: np.asarray(getattr(s, k)) for k in _STATE_ARRAYS}
    out.update({k: np.asarray(getattr(s, k)) for k in _STATE_OPTIONAL if getattr(s, k) is not None})
    out.update({k: np.asarray(getattr(s, k), dtype=np.float64) for k in _STATE_SCALARS})
    out["chord_iterations"] = np.asarray(s.chord_iterations, dtype=np.float64)
    out["measures"] = np.array([s.measures[m] for m in measure_names], dtype=np.float64).reshape(-1)
    return out


def state_from_arrays(d, measure_names) -> State:
    """The inverse of :func:`state_to_arrays` (warm-start blocks back on the device)."""
    kw = {k: np.asarray(d[k]) for k in _STATE_ARRAYS}
    kw.update({k: np.asarray(d[k]) for k in _STATE_OPTIONAL if k in d})
    kw["ritz"] = jnp.asarray(kw["ritz"])
    kw["sing_u"] = jnp.asarray(kw["sing_u"])
    kw["det_sign"] = float(d["det_sign"])
    kw["log_abs_det"] = float(d["log_abs_det"])
    kw["iterations"] = int(d["iterations"])
    kw["sigma"] = float(d["sigma"])
    kw["chord_iterations"] = int(d["chord_iterations"]) if "chord_iterations" in d else 0
    kw["measures"] = {m: float(v) for m, v in zip(measure_names, np.asarray(d["measures"]).reshape(-1))}
    return State(**kw)


def _widest_gap(sing) -> tuple[int, float, float] | None:
    """The widest gap (in ratio) between consecutive sorted singular values in their smaller half.

    Returns ``(k, ratio, tau)``: the gap lies after the ``k+1`` smallest, ``ratio`` is
    ``s_{k+1} / s_k`` (``s_k`` taken at least ``eps`` times the largest) and ``tau`` their
    geometric mean; ``None`` for fewer than two values
    or a non-finite one.
    """
    sv = np.sort(np.asarray(sing, dtype=np.float64))
    if sv.size < 2 or not np.all(np.isfinite(sv)):
        return None
    half = max(1, sv.size // 2)
    # values below rounding of the largest are zeros to working accuracy: a ratio against an
    # exact zero (B singular to the last bit) says nothing about the gap
    floor = max(np.finfo(np.float64).eps * float(sv[-1]), 1e-300)
    ratios = sv[1 : half + 1] / np.maximum(sv[:half], floor)
    k = int(np.argmax(ratios))
    return k, float(ratios[k]), math.sqrt(sv[k] * sv[k + 1])


class Tracer:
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
        self.chord_max = np.int32(options.chord_max)
        self.no_chord_max = np.int32(0)

    # -- evaluations ------------------------------------------------------------------
    def evaluate(self, z_pred, t_row, t_orient, *, max_iter=None, polish=0, warm: State | None = None,
                 sigma=0.0, chord: bool = False) -> State | None:
        """Correct ``z_pred`` on the hyperplane normal to ``t_row`` and analyse it (``None`` if it fails).

        ``warm``: a nearby analysed point; its Ritz and singular blocks start the block
        iterations, and with ``chord`` its LU the chord updates before Newton
        (``options.chord_max`` of them at most; see :mod:`continuation.kernels`).
        One call of the step kernel and one transfer of all its results to the host (the
        arguments go in as NumPy arrays of the kernel's dtypes, so that no conversion runs in
        Python between calls).
        """
        # chord_max = 0 (the option, or no factors to chord on) makes the kernel skip the chord
        if chord and warm is not None and warm.lu is not None:
            factors, chord_max = (warm.lu, warm.pivots), self.chord_max
        else:
            factors, chord_max = self.k.no_chord(), self.no_chord_max
        out = self.k.step(
            np.asarray(z_pred, dtype=np.float64), np.asarray(t_row, dtype=np.float64),
            np.asarray(t_orient, dtype=np.float64), self.pfixed, self.tol,
            self.max_iter if max_iter is None else np.int32(max_iter),
            np.int32(polish), self.eig_start if warm is None else warm.ritz,
            self.eig_start if warm is None else warm.sing_u, self.eig_iters, *factors, chord_max,
            with_eigs=self.with_eigs,
        )
        c, a = jax.device_get(out)
        if not c.converged:
            return None
        sing, sing_u, sing_v = a.singular_values, a.left_singular, a.right_singular
        if self.with_eigs and not np.all(np.isfinite(sing)):
            # B singular to the last bit (a zero pivot): the block iteration through its LU is
            # not defined, the p smallest triplets come from a dense SVD of B = [F_z; t_row^T]
            sing, sing_u, sing_v = self._dense_triplets(np.vstack([a.jacobian_z, np.asarray(t_row, np.float64)]))
        t = a.tangent
        if not np.all(np.isfinite(t)):
            # B is exactly singular (the point sits on a branch point): keep the orientation direction
            t = np.asarray(t_orient, dtype=np.float64) / np.linalg.norm(t_orient)
        return State(
            z=c.z,
            t=t,
            det_sign=float(a.det_sign),
            log_abs_det=float(a.log_abs_det),
            eigs=a.eigenvalues,
            eigvecs=a.eigenvectors,
            eig_resid=a.eig_residual,
            sing=sing,
            sing_u=sing_u,
            sing_v=sing_v,
            ritz=a.ritz_basis,
            measures={k: float(v) for k, v in a.measures.items()},
            iterations=int(c.iterations),
            sigma=sigma,
            fz=a.jacobian_z,
            lu=a.lu,
            pivots=a.pivots,
            chord_iterations=int(c.chord_iterations),
        )

    def _dense_triplets(self, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ``p`` smallest singular triplets of ``b`` (dense SVD): ``(sigma (p,) ascending, u, v)``."""
        u, sv, vt = np.linalg.svd(b)
        return sv[::-1][: self.p].copy(), u[:, ::-1][:, : self.p].copy(), vt[::-1][: self.p].T.copy()

    def residual_norm(self, z) -> float:
        return float(np.max(np.abs(np.asarray(self.k.residual(jnp.asarray(z), self.pfixed)))))

    def point_at(self, a: State, sigma: float, polish: int = 0, near: tuple = (), chord: bool = False) -> State | None:
        """The point of the family ``z(sigma)``: the correction on the hyperplane
        ``t_a . (z - z_a) = sigma`` (normal to ``t_a``).

        ``chord``: the correction from ``z_a + sigma t_a`` starts with chord updates on
        ``a``'s LU (a continuation step; a location's corrections start within rounding of
        their point from the family's interpolant, or beside a singular ``B``, and take none).

        Without points ``near`` the correction starts from ``z_a + sigma t_a``. With points
        ``near`` of the same family it starts from the family's interpolant through the points
        nearest ``sigma`` (:meth:`family_guess`), which lies on the same hyperplane and, inside a
        narrow bracket, within rounding of the point (one Newton update instead of three); the
        eigen- and singular blocks are warm-started from the nearest point. If that correction
        fails, it is tried from ``z_a + sigma t_a`` and then from the nearest point,
        ``z_near + (sigma - sigma_near) t_a``.
        """
        if near:
            guess = self.family_guess(a, sigma, near)
            w = min(near, key=lambda s_: abs(s_.sigma - sigma))
            out = self.evaluate(guess, a.t, a.t, polish=polish, warm=w, sigma=sigma)
            if out is not None:
                return out
        out = self.evaluate(a.z + sigma * a.t, a.t, a.t, polish=polish, warm=a, sigma=sigma, chord=chord and not near)
        if out is not None or not near:
            return out
        b = min(near, key=lambda s_: abs(s_.sigma - sigma))
        return self.evaluate(b.z + (sigma - b.sigma) * a.t, a.t, a.t, polish=polish, warm=b,
                             sigma=sigma)

    @staticmethod
    def family_guess(a: State, sigma: float, near: tuple) -> np.ndarray:
        """A prediction of ``z(sigma)`` from known points of the family (``a`` and ``near``).

        Along the family ``t_a . (z(sigma) - z_a) = sigma``, so ``dz/dsigma = t / (t_a . t)`` at
        a point with branch tangent ``t``. Between the nearest known points on either side the
        prediction is the cubic Hermite interpolant with these slopes (error ``O(h^4)`` in the
        bracket width ``h``; linear interpolation where a slope is unusable, ``|t_a . t| < 1/2``),
        beyond them the first-order Taylor step from the nearest. Both keep ``t_a . (z - z_a)``
        linear in ``sigma``. They interpolate the deviation from the straight predictor
        ``z_a + sigma t_a`` (values ``z_k - z_a - sigma_k t_a``, slopes ``dz/dsigma - t_a``), so
        that along a straight family the prediction is that predictor to the last bit.
        """
        known = [a, *near]
        left = [s_ for s_ in known if s_.sigma <= sigma]
        right = [s_ for s_ in known if s_.sigma >= sigma]
        base = a.z + sigma * a.t

        def dev(s_):
            return s_.z - (a.z + s_.sigma * a.t)

        def slope_dev(s_):
            c = float(a.t @ s_.t)
            return s_.t / c - a.t if abs(c) >= 0.5 else None

        if left and right:
            lo = max(left, key=lambda s_: s_.sigma)
            hi = min(right, key=lambda s_: s_.sigma)
            h = hi.sigma - lo.sigma
            if h <= 0.0:
                return base + dev(lo)
            x = (sigma - lo.sigma) / h
            d_lo, d_hi = slope_dev(lo), slope_dev(hi)
            if d_lo is None or d_hi is None:
                return base + (1.0 - x) * dev(lo) + x * dev(hi)
            return base + ((2 * x**3 - 3 * x**2 + 1) * dev(lo) + (x**3 - 2 * x**2 + x) * h * d_lo
                           + (3 * x**2 - 2 * x**3) * dev(hi) + (x**3 - x**2) * h * d_hi)
        b = min(known, key=lambda s_: abs(s_.sigma - sigma))
        d = slope_dev(b)
        return base + dev(b) + (0.0 if d is None else (sigma - b.sigma) * d)

    def point_at_param(self, a: State, b: State, value: float) -> State | None:
        """The point with ``lam = value`` between ``a`` and ``b`` (natural-parameter correction)."""
        frac = (value - a.lam) / (b.lam - a.lam) if b.lam != a.lam else 1.0
        z_pred = a.z + frac * (b.z - a.z)
        z_pred[-1] = value
        e = np.zeros(self.n + 1)
        e[-1] = 1.0
        landed = self.evaluate(z_pred, e, a.t, max_iter=2 * self.options.max_iterations, polish=1, warm=a)
        if landed is None:
            return None
        # analyse with the same bordering row as the other points of this step
        return self.evaluate(landed.z, a.t, a.t, warm=a, sigma=float(a.t @ (landed.z - a.z)))

    # -- test functions ---------------------------------------------------------------
    def trusted(self, s: State) -> int:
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

    def trusted_moduli(self, s: State) -> np.ndarray:
        """Moduli of the converged eigenvalues of ``B`` nearest zero (see :meth:`trusted`)."""
        return np.abs(s.eigs[: self.trusted(s)])

    def window(self, a: State, b: State) -> float:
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

    def counts(self, s: State, radius: float) -> tuple[int, int]:
        lam = s.eigs[: self.trusted(s)]
        if lam.size == 0:
            return 0, 0
        scale = float(np.max(np.abs(lam)))
        real = np.abs(lam.imag) <= 1e-6 * np.abs(lam) + 1e-13 * (1.0 + scale)
        inside = np.abs(lam) < radius
        return int(np.sum(real & inside & (lam.real < 0))), int(np.sum(real & inside & (lam.real > 0)))

    def singular_match(self, a: State, b: State) -> tuple[int, bool]:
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
        pairs, resolved = self.matched_triplets(a, b)
        return sum(1 for _, _, flip in pairs if flip), resolved

    def matched_triplets(self, a: State, b: State) -> tuple[list[tuple[int, int, bool]], bool]:
        """The matching of :meth:`singular_match`: ``([(i, j, crossed)], resolved)``, triplet
        ``i`` of ``a`` followed to triplet ``j`` of ``b``, ``crossed`` when its singular value
        passed through zero."""
        if a.sing.size == 0 or not (np.all(np.isfinite(a.sing)) and np.all(np.isfinite(b.sing))):
            return [], True
        k = max(1, a.sing.size // 2 + 1)  # the better converged half of the block
        ua, va = np.asarray(a.sing_u)[:, :k], a.sing_v[:, :k]
        ub, vb = np.asarray(b.sing_u)[:, :k], b.sing_v[:, :k]
        ov, ou = va.T @ vb, ua.T @ ub
        used_a, used_b, pairs = set(), set(), []
        for flat in np.argsort(-np.abs(ov), axis=None):
            i, j = np.unravel_index(flat, ov.shape)
            if abs(ov[i, j]) < 0.6:
                break
            if i in used_a or j in used_b or abs(ou[i, j]) < 0.6:
                continue
            used_a.add(i)
            used_b.add(j)
            pairs.append((int(i), int(j), bool(ov[i, j] * ou[i, j] < 0)))
        resolved = all(i in used_a for i in range(k))
        return pairs, resolved

    def follow_triplet(self, ref: State, i: int, s: State) -> tuple[int, float] | None:
        """The triplet of ``s`` that continues triplet ``i`` of ``ref``: ``(index, sign)``.

        Matched as in :meth:`singular_match` (``|v_ref . v| >= 0.6`` and ``|u_ref . u| >= 0.6``,
        the largest ``|v_ref . v|`` among the better converged half of the block); ``sign`` is
        ``sign(u_ref . u) sign(v_ref . v)``, so that ``sign * sigma`` continues the analytic
        singular value of ``ref`` (``-1``: it passed through zero). ``None`` if none matches.
        """
        if s.sing.size == 0 or not np.all(np.isfinite(s.sing)):
            return None
        k = max(1, s.sing.size // 2 + 1)
        ov = s.sing_v[:, :k].T @ ref.sing_v[:, i]
        ou = np.asarray(s.sing_u)[:, :k].T @ np.asarray(ref.sing_u)[:, i]
        j = int(np.argmax(np.abs(ov)))
        if abs(ov[j]) < 0.6 or abs(ou[j]) < 0.6:
            return None
        return j, (1.0 if ov[j] * ou[j] > 0 else -1.0)

    def tracked_singular(self, lo: State, hi: State) -> Callable[[State], float | None] | None:
        """The analytic singular value of ``B`` that crosses zero between ``lo`` and ``hi``, as a
        test function for a bracket holding one crossing (``None`` if no single triplet crossed).

        At the bracket's ends the crossing triplet is the one :meth:`matched_triplets` finds
        flipped; at a point of the family it is followed from the nearer end
        (:meth:`follow_triplet`). Its magnitude is that triplet's singular value and its sign
        that of ``det B / det B_lo`` (with one crossing in the bracket the two change sign
        together, and the determinant's sign is what defines the bracket). Analytic in
        ``sigma`` with a simple zero at the branch point, it is nearly linear across the whole
        bracket, where ``det B`` carries the other eigenvalues near zero (a second crossing close
        by bends it) and ``sigma_min`` belongs to another direction away from the point. Where
        the triplet cannot be followed it returns ``None``.
        """
        if not self.with_eigs:
            return None
        pairs, _ = self.matched_triplets(lo, hi)
        crossed = [(i, j) for i, j, flip in pairs if flip]
        if len(crossed) != 1:
            return None
        i_lo, i_hi = crossed[0]

        def value(s_: State) -> float | None:
            if s_ is lo:
                return float(lo.sing[i_lo])
            if s_ is hi:
                return float(hi.det_sign * lo.det_sign * hi.sing[i_hi])
            ref, i = (lo, i_lo) if abs(s_.sigma - lo.sigma) <= abs(s_.sigma - hi.sigma) else (hi, i_hi)
            got = self.follow_triplet(ref, i, s_)
            if got is None:
                return None
            return float(s_.det_sign * lo.det_sign * s_.sing[got[0]])

        return value

    def crossing_estimates(self, lo: State, hi: State) -> tuple[list[tuple[int, int]], list[float]]:
        """The triplets that cross zero between ``lo`` and ``hi`` and where, to first order.

        Returns the flipped pairs ``(i, j)`` of :meth:`matched_triplets` and, for each, the zero
        of the straight line through its analytic singular value (``+sigma_i`` at ``lo``,
        ``-sigma_j`` at ``hi``), sorted.
        """
        if not self.with_eigs:
            return [], []
        pairs, _ = self.matched_triplets(lo, hi)
        crossed = [(i, j) for i, j, flip in pairs if flip]
        zs = []
        for i, j in crossed:
            s_lo, s_hi = float(lo.sing[i]), float(hi.sing[j])
            if s_lo + s_hi > 0.0:
                zs.append(lo.sigma + (hi.sigma - lo.sigma) * s_lo / (s_lo + s_hi))
        return crossed, sorted(zs)

    def tracked_multiple(self, lo: State, hi: State, crossed: list[tuple[int, int]]) -> Callable[[State], float | None]:
        """A test function for ``m >= 2`` crossings at one point between ``lo`` and ``hi``.

        The sum of the singular values of the crossing triplets ``crossed`` (followed from the
        nearer end, :meth:`follow_triplet`), positive on ``lo``'s side of the crossings and
        negative on ``hi``'s (the side from the eigenvalue counts, :meth:`crossings`). Each of
        those singular values vanishes like ``|sigma - sigma*|`` at a multiple point, so the sum is
        nearly linear through its zero. ``None`` where a triplet cannot be followed or a point
        splits the crossings (they are not at one point).
        """
        def value(s_: State) -> float | None:
            if s_ is lo:
                return float(sum(lo.sing[i] for i, _ in crossed))
            if s_ is hi:
                return -float(sum(hi.sing[j] for _, j in crossed))
            cl, cr = self.crossings(lo, s_), self.crossings(s_, hi)
            if (cl == 0) == (cr == 0):
                return None
            near_lo = abs(s_.sigma - lo.sigma) <= abs(s_.sigma - hi.sigma)
            total = 0.0
            for i, j in crossed:
                got = self.follow_triplet(lo, i, s_) if near_lo else self.follow_triplet(hi, j, s_)
                if got is None:
                    return None
                total += float(s_.sing[got[0]])
            return total if cl == 0 else -total

        return value

    def singular_flips(self, a: State, b: State) -> int:
        return self.singular_match(a, b)[0]

    def crossings(self, a: State, b: State) -> int:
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

    def det_ratio(self, s: State, ref: State) -> float:
        return s.det_sign * math.exp(max(min(s.log_abs_det - ref.log_abs_det, 700.0), -700.0))

    # -- location ---------------------------------------------------------------------
    def tolerance(self, s: State) -> float:
        return self.options.locate_tol * max(1.0, abs(s.lam))

    def illinois(self, a: State, lo: State, hi: State, f: Callable[[State], float]) -> State:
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
        best, lo, hi, _ = self._bracket_zero(a, lo, hi, f)
        return dataclasses.replace(best, located_within=float(abs(hi.lam - lo.lam)))

    def _bracket_zero(self, a: State, lo: State, hi: State, f: Callable[[State], float | None],
                      ends_only: bool = False):
        """The iteration of :meth:`illinois`: ``(best, lo, hi, complete)``.

        ``f`` may return ``None`` at a point where it is not defined (a tracked singular
        triplet that could not be followed): the iteration then stops with ``complete``
        false and the bracket it had, whose ends keep the signs ``f`` gave them.
        ``best`` is the evaluated point with the smallest ``|f|``, or with ``ends_only`` the
        end of the final bracket with the smaller ``|f|``: for a test function whose sign is
        exact but whose magnitude may not vanish at the zero (a triplet followed to the wrong
        partner), only the bracket says where the zero is.
        """
        f_lo, f_hi = f(lo), f(hi)
        if f_lo is None or f_hi is None:
            return (lo, lo, hi, False)
        raw = {id(lo): f_lo, id(hi): f_hi}  # f at the bracket ends, before Illinois halves them

        def result(best, lo, hi, complete):
            if ends_only:
                best = lo if abs(raw[id(lo)]) <= abs(raw[id(hi)]) else hi
            return best, lo, hi, complete

        best, f_best = (lo, f_lo) if abs(f_lo) < abs(f_hi) else (hi, f_hi)
        side = 0
        s_prev = probe = None
        widths = []  # (sigma width, lam width) of the bracket before each evaluation
        for _ in range(80):
            tol = self.tolerance(best)
            if self.closed(lo, hi, tol):
                break
            widths.append((abs(hi.sigma - lo.sigma), abs(hi.lam - lo.lam)))
            if self.stalled(widths):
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
            if f_m is None:
                return result(best, lo, hi, False)
            raw[id(m)] = f_m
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
            if probe is None and f_hi != f_lo:
                # the next estimate is within a twentieth of the tolerance of m: m is the zero to
                # that accuracy, so the probe that closes the bracket goes out now, not a step later
                s_next = hi.sigma - f_hi * (hi.sigma - lo.sigma) / (f_hi - f_lo)
                if abs(s_next - m.sigma) <= 0.05 * tol:
                    other = hi if m is lo else lo
                    slope = abs(other.lam - m.lam) / max(abs(other.sigma - m.sigma), 1e-300)
                    probe = m.sigma + math.copysign(0.9 * tol / max(1.0, slope), other.sigma - m.sigma)
        return result(best, lo, hi, True)

    #: evaluations over which :meth:`stalled` compares the bracket's widths
    STALL_WINDOW = 6

    @classmethod
    def stalled(cls, widths: list[tuple[float, float]]) -> bool:
        """Whether a bracket shrinks in ``sigma`` but no longer in ``lam``.

        Along one family ``z(sigma)`` the two widths shrink together (``dlam = t_lam / (t_a . t)
        dsigma``). Beside a crossing of two branches that meet the step's hyperplane at a grazing
        angle (the bigon's branches near gamma = 180 deg), the corrections land on either sheet:
        the sign of the test function follows the sheet, the ``sigma`` bracket still halves, and
        the ``lam`` bracket stays as wide as the sheets are apart. ``widths`` holds the bracket's
        ``(sigma, lam)`` widths before each evaluation; stalled when over the last
        :data:`STALL_WINDOW` evaluations ``sigma`` shrank eightfold and ``lam`` not twofold. The
        location then ends with the bracket it has (its ``lam`` width is the reported bound).
        """
        k = cls.STALL_WINDOW
        if len(widths) <= k:
            return False
        (s0, l0), (s1, l1) = widths[-1 - k], widths[-1]
        return s1 <= s0 / 8.0 and l1 > l0 / 2.0

    @staticmethod
    def closed(lo: State, hi: State, tol: float) -> bool:
        """Whether a bracket is closed: within ``tol`` in ``sigma`` and in ``lam`` (``locate_tol`` is a
        tolerance in the parameter; along a family that turns, ``lam`` can move faster than ``sigma``)."""
        return abs(hi.sigma - lo.sigma) <= tol and abs(hi.lam - lo.lam) <= tol

    def interior_point(self, a: State, sigma: float, lo: State, hi: State) -> State | None:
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

    def locate_fold(self, a: State, b: State) -> State:
        return self.illinois(a, a, b, lambda s: float(s.t[-1]))

    def onto_fold(self, bp: State, fold: State, a: State, b: State) -> State:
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

    def locate_bps(self, a: State, lo: State, hi: State, c: int, depth: int = 0,
                   span: tuple[float, float] | None = None) -> list[tuple[State, int]]:
        """Branch points between ``lo`` and ``hi`` holding ``c`` crossings in all (``span``: the
        step's interval in ``sigma``, which the polish of an even crossing does not leave)."""
        if c == 0:
            return []
        if span is None:
            span = (min(lo.sigma, hi.sigma), max(lo.sigma, hi.sigma))
        multiple_tried = False
        for _ in range(200):
            odd = lo.det_sign * hi.det_sign < 0
            if self.closed(lo, hi, self.tolerance(hi)):
                located = self._finish_bp(a, lo, hi, odd)
                if not odd and c >= 2:
                    located = self.polish_multiple(a, located, c, span)
                return [(dataclasses.replace(located, located_within=abs(hi.lam - lo.lam)), c)]
            if odd and c == 1:
                return [(self._locate_simple(a, lo, hi), 1)]
            crossed, zs = self.crossing_estimates(lo, hi)
            split = None
            if len(zs) >= 2:
                gaps = np.diff(zs)
                k = int(np.argmax(gaps))
                if gaps[k] > 0.01 * abs(hi.sigma - lo.sigma):
                    split = 0.5 * (zs[k] + zs[k + 1])  # between two separate crossings
                elif not odd and len(crossed) == c and not multiple_tried:
                    # the crossings at one point (a multiple point): Illinois on the sum of their
                    # singular values; the bracket it reaches keeps the sides of the counts
                    multiple_tried = True
                    best, lo, hi, complete = self._bracket_zero(a, lo, hi, self.tracked_multiple(lo, hi, crossed),
                                                                  ends_only=True)
                    if complete and self.closed(lo, hi, self.tolerance(hi)):
                        located = self.polish_multiple(a, best, c, span)
                        return [(dataclasses.replace(located, located_within=abs(hi.lam - lo.lam)), c)]
                    continue
            m = None
            if split is not None and min(lo.sigma, hi.sigma) < split < max(lo.sigma, hi.sigma):
                m = self.point_at(a, split, polish=1, near=(lo, hi))
            # Next to a multiple point the corrector from z_a (a step away) may fail: B is singular
            # there and nearly so around. Any interior point splits the bracket, so points off the
            # middle are tried, each also from the nearer bracket end (an excellent guess). Before,
            # the first failure ended the search with the bracket's end: IOOIOO's double point on
            # the 6-bigon ring (w/t = 8) came out at 33.81596 deg from a bracket 4.7e-4 wide,
            # where the pair's singular values of F_u vanish together at 33.8165.
            for frac in (0.5, 0.3, 0.7, 0.15, 0.85):
                if m is not None:
                    break
                m = self.point_at(a, lo.sigma + frac * (hi.sigma - lo.sigma), polish=1, near=(lo, hi))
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

    def scan_bps(self, a: State, lo: State, hi: State, depth: int) -> list[tuple[State, int]]:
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
        m = self.point_at(a, 0.5 * (lo.sigma + hi.sigma), near=(lo, hi))
        if m is None:
            return []
        return self.scan_bps(a, lo, m, depth - 1) + self.scan_bps(a, m, hi, depth - 1)

    def sv_multiplicity(self, s: State) -> int | None:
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

    def dipping(self, s: State, a: State, b: State) -> int:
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

    def same_bp(self, s1: State, s2: State) -> bool:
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

    def genuine(self, s: State, a: State, b: State) -> bool:
        """A located branch point must make ``B`` (nearly) singular.

        Its smallest singular value must be below a tenth of the larger of those
        at the ends of the step; otherwise the detection was spurious and is dropped.
        """
        if not self.with_eigs or s.sing.size == 0 or not np.isfinite(s.sing[0]):
            return True
        ends = max(float(a.sing[0]), float(b.sing[0]))
        return s.det_sign == 0.0 or float(s.sing[0]) <= 0.1 * ends or self.extra_small(s, a, b) >= 1

    def extra_small(self, s: State, a: State, b: State) -> int:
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

    def refine_dip(self, a: State, lo: State, hi: State, depth: int) -> list[tuple[State, int]]:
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
            s = self.point_at(a, float(sigma), polish=1, near=(lo, hi))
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

    def kernel_ratio(self, s: State) -> float:
        """``s_2(F_u) / s_1(F_u)`` at ``s``: how clearly the kernel of a simple point stands apart."""
        fz = s.fz if s.fz is not None else self.k.jacobian(s.z, self.pfixed)
        sv = np.linalg.svd(np.asarray(fz)[:, :-1], compute_uv=False)
        return float(sv[-2] / max(sv[-1], 1e-300))

    def kernel_gap(self, s: State, m: int) -> float:
        """The ``m``-th smallest singular value of ``F_u`` at ``s`` (a dense SVD)."""
        fz = s.fz if s.fz is not None else self.k.jacobian(s.z, self.pfixed)
        fu = np.asarray(fz)[:, :-1]  # F_z = [F_u | F_lam]
        return float(np.linalg.svd(fu, compute_uv=False)[-m])

    def polish_multiple(self, a: State, s: State, m: int, span: tuple[float, float]) -> State:
        """The point near ``s`` where ``F_u`` comes closest to a kernel of dimension ``m``.

        Why: an even crossing is located on eigenvalue counts and singular values of ``B``, but
        the eigenvalues of the non-normal ``B`` that leave together may form a complex pair whose
        real part changes sign a little away from where ``F_u`` is singular: on the 6-bigon ring
        IOOIOO (w/t = 8) the double point came out 1e-4..6e-4 deg short, depending on the step.
        The kernel, not the eigenvalues, defines the point: the ``m`` smallest singular values of
        ``F_u`` vanish there, each like ``|sigma - sigma*|``. So ``f = s_m(F_u)`` (dense SVD) is
        minimised along ``z(sigma)``: steps out both ways, doubling from ten location tolerances,
        until ``f`` rises (inside ``span``); then, in the bracket ``L < M < R`` around the lowest
        point ``M``, the vertex of the V ``f ~ c |sigma - sigma*|`` through the three points (``c``
        the steeper of the two secants, the one that does not straddle the vertex) is evaluated
        and replaces the bracket point on its side, until the next vertex is within the location
        tolerance of a point already evaluated (at most 30 points). Returns ``s`` when no such
        bracket is found or nothing is smaller.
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
                    end = (pt, fx)
                    break
                run_min = fx
                h *= 2.0
            ends.append(end)
        if None in ends:
            return best
        (left, f_l), (right, f_r) = ends
        mid, f_m = best, f_best
        if not left.sigma < mid.sigma < right.sigma:
            return best
        seen = [left.sigma, mid.sigma, right.sigma]
        for _ in range(30):
            c_l = (f_l - f_m) / (mid.sigma - left.sigma)
            c_r = (f_r - f_m) / (right.sigma - mid.sigma)
            c = max(c_l, c_r)
            if not c > 0.0:
                break
            if c_l >= c_r:  # the vertex lies right of mid: left line through mid, right line through R
                x = (f_m - f_r + c * (mid.sigma + right.sigma)) / (2.0 * c)
            else:
                x = (f_l - f_m + c * (left.sigma + mid.sigma)) / (2.0 * c)
            if not left.sigma < x < right.sigma or min(abs(x - y) for y in seen) <= tol:
                break
            pt = self.point_at(a, x, polish=1, near=(left, mid, right))
            if pt is None:
                break
            seen.append(x)
            fx = self.kernel_gap(pt, m)
            if fx < f_m:  # the new lowest point; the old one bounds its side
                if x > mid.sigma:
                    left, f_l = mid, f_m
                else:
                    right, f_r = mid, f_m
                mid, f_m = pt, fx
            elif x > mid.sigma:
                right, f_r = pt, fx
            else:
                left, f_l = pt, fx
        return mid if f_m < f_best else best

    def _locate_simple(self, a: State, lo: State, hi: State) -> State:
        """A simple branch point between ``lo`` and ``hi`` (``det B`` changes sign once).

        Illinois on the tracked singular value (:meth:`tracked_singular`); where that triplet
        cannot be followed, Illinois goes on from the bracket reached on
        ``det B / det B_a``.
        """
        g = self.tracked_singular(lo, hi)
        if g is not None:
            best, lo2, hi2, complete = self._bracket_zero(a, lo, hi, g, ends_only=True)
            if complete:
                return dataclasses.replace(best, located_within=float(abs(hi2.lam - lo2.lam)))
            lo, hi = lo2, hi2
        return self.illinois(a, lo, hi, lambda s_: self.det_ratio(s_, a))

    def _finish_bp(self, a: State, lo: State, hi: State, odd: bool) -> State:
        if odd:
            f_lo, f_hi = self.det_ratio(lo, a), self.det_ratio(hi, a)
            s = lo.sigma - f_lo * (hi.sigma - lo.sigma) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo.sigma + hi.sigma)
        else:
            s = 0.5 * (lo.sigma + hi.sigma)
        m = self.point_at(a, s, polish=1, near=(lo, hi))
        return m if m is not None else hi

    def locate_event(self, a: State, b: State, name: str) -> State:
        return self.illinois(a, a, b, lambda s: s.measures[name])
