r"""The single bigon (paper section 5, Figure BigonAnisotropy; appendix "Inside-out flip").

Small functions that compute what ``notebooks/01_bigon.ipynb`` draws. They take
a bigon scene (``rodnet.scenes.build_scene("bigon")``): one scene serves every
``w/t``, which is a parameter of its problem (no recompilation). Angles are in
degrees at this module's interface (``to_deg``, ``from_deg``) and in radians on
the branches (``branch.params["gamma"]``), as everywhere in rodnet.

* :func:`planar_branch` -- the planar two-arc family, from its exact start.
* :func:`planar_and_switched` -- Figure BigonAnisotropy(a, b): the planar branch
  and the branches born at its first branch points (B1: the stable out-of-plane
  pair; B2: the S-like pair).
* :func:`buckled_from_b1` -- Figure BigonAnisotropy(c): the buckled branch
  (``alpha > 0``) born at B1 of a given ``w/t``.
* :func:`bp_loci` -- Figure BigonAnisotropy(d): loci of B1 and B2 in
  ``(gamma, w/t)``, each traced both ways from ``w/t = 2`` and joined.
* :func:`approx_lateral_buckling` -- the lateral-buckling estimate
  ``m pi sqrt(a / b^2)`` (Timoshenko) drawn with the loci.
* :func:`flipped`, :func:`flip_locus`, :func:`reflect` -- the appendix: the
  planar branch continued past 180 deg (the bilobate, flipped state) and the B1
  locus over ``gamma in [180, 360]`` deg reflected about 180 deg
  (Figure BigonFlipped(b)).
* :func:`planar_det_scan`, :func:`planar_crossing` -- an independent check of the
  planar branch points: the sign of ``det F_u`` on the *exact* planar solutions
  over a fine grid, and bisection on it.
* :func:`point_near`, :func:`gamma_at`, :func:`w_at` -- reading branches.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from scipy.interpolate import CubicSpline

import continuation as C
from continuation.join import join_halves
from continuation.newton import newton
from rodnet.errors import OptionError, SceneError
from rodnet.material import rigidity_ratios
from rodnet.scenes.scene import Scene
from rodnet.study import DEFAULT_OPTIONS

__all__ = [
    "buckled_cells",
    "DEG",
    "planar_branch",
    "planar_and_switched",
    "buckled_from_b1",
    "bp_loci",
    "approx_lateral_buckling",
    "flipped",
    "flip_locus",
    "reflect",
    "planar_det_scan",
    "planar_crossing",
    "point_near",
    "gamma_at",
    "w_at",
]

DEG = math.pi / 180.0
"""One degree in radians."""

LOCUS_STEPS = dict(ds=0.05, ds_max=0.5)
"""Step settings of the two-parameter (locus) continuations."""

DET_CHUNK = 32
"""Angles per call of the compiled ``det F_u`` kernel (:func:`planar_det_scan`)."""


def _options(options: dict | None) -> dict:
    return {**DEFAULT_OPTIONS, **(options or {})}


def planar_branch(scene, w_over_t: float, *, from_deg: float = 1.0, to_deg: float = 180.0,
                  name: str | None = None, options: dict | None = None) -> C.Branch:
    """The planar two-arc branch of ``scene`` at ``w/t = w_over_t``, traced in ``gamma``
    from ``from_deg`` to ``to_deg`` (degrees) from the exact start ``scene.start``.

    Its branch points (``branch.specials("bp")``, labelled ``B1, B2, ...`` in order
    of increasing ``gamma``) are where the planar bigon meets the buckled families.
    ``from_deg`` should be a degree or more: ``F_u`` is singular at ``gamma = 0``.
    """
    g0 = float(from_deg) * DEG
    u0 = np.asarray(scene.start(g0))
    return C.trace(scene.problem, u0, "gamma", params={"gamma": g0, "w_over_t": float(w_over_t)},
                   bounds=(g0, float(to_deg) * DEG), name=name or f"planar w/t={w_over_t:g}",
                   **_options(options))


def planar_and_switched(scene, w_over_t: float, to_deg: float = 180.0, *,
                        labels: Sequence[str] = ("B1", "B2"), options: dict | None = None):
    """The planar branch on ``[1, to_deg]`` deg and the branches born at its branch points ``labels``.

    Each switched branch is traced both ways from its branch point (both halves of
    the pitchfork: ``alpha > 0`` and ``alpha < 0``, mirror images) and joined, within
    ``gamma in [1, to_deg]`` deg.

    Returns:
        ``(planar, switched)`` with ``switched`` a dict ``{label: Branch}`` (name
        ``"<label> branch"``); a label whose switch gives several directions
        contributes ``label``, ``label.2``, ...
    """
    planar = planar_branch(scene, w_over_t, to_deg=to_deg, name="planar", options=options)
    bounds = (planar.params["gamma"][0], float(to_deg) * DEG)
    switched = {}
    for label in labels:
        starts = C.switch(planar, label)
        for k, start in enumerate(starts):
            key = label if k == 0 else f"{label}.{k + 1}"
            switched[key] = C.trace_both(scene.problem, start, bounds=bounds, name=f"{key} branch",
                                         **_options(options))
    return planar, switched


def _alpha_along(scene, start: C.BranchStart, h: float = 1e-3) -> float:
    """``alpha`` a small step ``h`` along the start direction (its sign tells the half)."""
    z = np.asarray(start.z) + h * np.asarray(start.direction)
    params = {**start.params, start.param: float(z[-1])}
    return float(scene.describe(z[:-1], scene.params(**params))["alpha"])


def buckled_from_b1(scene, w_over_t: float, to_deg: float = 180.0, *, half: str = "positive",
                    search_deg: float | None = None, options: dict | None = None):
    """The out-of-plane branch born at the first branch point B1 of the planar branch at ``w/t``.

    The planar branch is traced from 1 deg (below B1 for every ``w/t`` of the
    paper) up to ``search_deg``, and on to ``to_deg`` if it met no branch point
    by then; its first located branch point is B1. The branch is switched there
    and traced up to ``to_deg``.

    Args:
        half: ``"positive"`` -- only the half with ``alpha > 0`` (the stable buckled
            branch of Figure BigonAnisotropy(c)), which starts at B1. ``"both"`` --
            both halves, joined.
        search_deg: end of the first planar trace (default: 1.5 times the
            lateral-buckling estimate of B1 plus 1 deg, at most ``to_deg``); it
            only saves locating the many branch points that follow B1 at large ``w/t``.

    Returns:
        ``(branch, b1)``: the :class:`continuation.Branch` (``parent_point``: B1's row
        on the planar branch) and B1, the located :class:`continuation.SpecialPoint`
        of the planar branch (``b1.params["gamma"]`` in radians).
    """
    if half not in ("positive", "both"):
        raise OptionError(f"half must be 'positive' or 'both', got {half!r}")
    if search_deg is None:
        search_deg = 1.5 * float(approx_lateral_buckling(w_over_t, 1)) + 1.0
    search_deg = min(float(search_deg), float(to_deg))
    planar = planar_branch(scene, w_over_t, to_deg=search_deg, options=options)
    if not planar.specials("bp") and search_deg < to_deg:
        planar = planar_branch(scene, w_over_t, to_deg=to_deg, options=options)
    bps = planar.specials("bp")
    if not bps:
        raise RuntimeError(f"no branch point on the planar branch at w/t={w_over_t:g} below {to_deg} deg")
    (start, *_) = C.switch(planar, bps[0].label)
    bounds = (planar.params["gamma"][0], float(to_deg) * DEG)
    name = f"buckled w/t={w_over_t:g}"
    if half == "both":
        return C.trace_both(scene.problem, start, bounds=bounds, name=name, **_options(options)), bps[0]
    if _alpha_along(scene, start) < 0:
        start = start.reversed()
    return C.trace(scene.problem, start, bounds=bounds, name=name, **_options(options)), bps[0]


def bp_loci(scene, labels: Sequence[str] = ("B1", "B2"), w_range: tuple[float, float] = (1.0, 10.0), *,
            w_start: float = 2.0, planar: C.Branch | None = None, to_deg: float = 180.0,
            steps: dict | None = None) -> dict[str, C.Branch]:
    """Loci of the planar branch points ``labels`` in the ``(gamma, w/t)`` plane.

    Each branch point of the planar branch at ``w/t = w_start`` (traced here up
    to ``to_deg`` unless ``planar`` is given) is followed as a pitchfork of the
    minimally augmented system (:func:`continuation.locus`) in ``w/t``, down to
    ``w_range[0]`` and up to ``w_range[1]``; the halves are joined
    (:func:`continuation.join.join_halves`) so each locus runs from
    ``w/t = w_range[0]`` to ``w_range[1]``. Both ends lie exactly on the bounds
    (``end`` points), so ``gamma`` at ``w/t = w_range[0]`` is the first point's.

    Returns:
        ``{label: Branch}``; ``branch.params["gamma"]`` (rad) and
        ``branch.params["w_over_t"]`` along each locus, ``measures["delta"]`` ~ 0.
    """
    if planar is None:
        planar = planar_branch(scene, w_start, to_deg=to_deg, name="planar")
    steps = {**LOCUS_STEPS, **(steps or {})}
    lo, hi = map(float, w_range)
    out = {}
    for label in labels:
        halves = {}
        for direction in (-1, +1):
            halves[direction] = C.locus(planar, label, "w_over_t", bounds=(lo, hi), direction=direction,
                                        name=f"{label} locus", **steps)
        out[label] = join_halves(halves[-1], halves[+1], name=f"{label} locus")
    return out


def approx_lateral_buckling(w_over_t, m: int = 1):
    """The lateral-buckling estimate of the planar bigon's ``m``-th branch point, in degrees.

    A half bigon is a beam under pure end moments (Timoshenko): it buckles at the
    moment ``(m pi / l) sqrt(EI_1 GJ)``; the planar arc's moment ``EI_2 gamma / l``
    gives ``gamma_m = m pi sqrt(a / b^2)`` (``a, b`` from ``w/t``, paper eq. coefficients).
    Meant for ``w/t >> 1`` (shallow arcs). ``w_over_t``: a number or an array.
    """
    w = np.asarray(w_over_t, dtype=np.float64)
    a, b = rigidity_ratios(w)
    return np.degrees(m * math.pi * np.sqrt(a) / b)


def flipped(scene, w_over_t: float, to_deg: float = 360.0, *, from_deg: float = 1.0,
            options: dict | None = None):
    """The planar branch continued past 180 deg up to ``to_deg`` (at most 360).

    For ``gamma > 180`` deg the two arcs overlap into the planar bilobate shape:
    the bigon of angle ``360 - gamma`` turned inside out (appendix
    "Inside-out flip"). At 360 deg each strip is a full circle.

    Returns:
        ``(branch, bps)``: the planar branch over ``[from_deg, to_deg]`` and its
        branch points (``SpecialPoint`` s, ``gamma`` in radians).
    """
    branch = planar_branch(scene, w_over_t, from_deg=from_deg, to_deg=min(float(to_deg), 360.0),
                           name=f"planar w/t={w_over_t:g} to {to_deg:g} deg", options=options)
    return branch, branch.specials("bp")


def flip_locus(scene, w_min: float = 0.1, *, w_start: float = 2.0, planar: C.Branch | None = None,
               steps: dict | None = None) -> C.Branch:
    """The B1 locus from ``w/t = w_start`` down to ``w_min`` (rows in that order: ``w/t`` falls, ``gamma`` grows).

    Below ``w/t = 1`` the B1 of the planar branch lies past 180 deg: this part,
    ``gamma in [180, 360]`` deg, bounds the stability of the flipped (bilobate)
    state once reflected about 180 deg (:func:`reflect`).
    """
    if planar is None:
        planar = planar_branch(scene, w_start, name="planar")
    steps = {**LOCUS_STEPS, **(steps or {})}
    return C.locus(planar, "B1", "w_over_t", bounds=(float(w_min), float(w_start)), direction=-1,
                   name="B1 locus (flip)", **steps)


def reflect(gamma_deg):
    """``360 - gamma`` (degrees): the bigon of angle ``gamma > 180`` flipped inside out."""
    return 360.0 - np.asarray(gamma_deg, dtype=np.float64)


def _det_kernel(scene):
    """Compiled ``(gammas (chunk,), p) -> (sign det F_u, log|det F_u|)`` on the exact planar solutions."""
    problem = scene.problem

    def one(gam, p):
        return jnp.linalg.slogdet(problem.jac_u(scene.start(gam), {**p, "gamma": gam}))

    # lax.map (a compiled loop), not vmap: a vmapped batch of these Jacobians and
    # factorizations deadlocked XLA's CPU runtime in a test run
    return scene.jitted("planar_det", lambda gams, p: jax.lax.map(lambda x: one(x, p), gams))


def _det_on(scene, w_over_t: float, gammas_deg: np.ndarray, chunk: int = DET_CHUNK):
    fn = _det_kernel(scene)
    p = scene.params(w_over_t=float(w_over_t))
    signs, logs = [], []
    for i in range(0, len(gammas_deg), chunk):
        block = gammas_deg[i:i + chunk]
        pad = np.pad(block, (0, chunk - len(block)), mode="edge")
        s, l = fn(jnp.asarray(pad * DEG), p)
        signs.append(np.asarray(s)[: len(block)])
        logs.append(np.asarray(l)[: len(block)])
    return np.concatenate(signs), np.concatenate(logs)


def planar_det_scan(scene, w_over_t: float, gammas_deg: Iterable[float]):
    """``sign det F_u`` and ``log|det F_u|`` on the *exact* planar solutions over a grid of angles.

    An engine-independent check of the branch points that continuation locates
    on the planar branch: there ``F_u`` is singular, and an odd number of
    crossings in a grid cell flips the sign of ``det F_u`` (a close pair inside
    one cell cancels: use a fine grid).

    Returns:
        ``(gammas_deg, sign, log_abs_det, crossings_deg)`` -- arrays over the grid,
        and the midpoints of the grid cells where the sign flips.
    """
    g = np.asarray(list(gammas_deg), dtype=np.float64)
    sign, logdet = _det_on(scene, w_over_t, g)
    flips = np.nonzero(sign[1:] != sign[:-1])[0]
    return g, sign, logdet, 0.5 * (g[flips] + g[flips + 1])


def planar_crossing(scene, w_over_t: float, lo_deg: float, hi_deg: float, *, tol_deg: float = 1e-9) -> float:
    """The ``gamma`` (degrees) in ``[lo_deg, hi_deg]`` where ``det F_u`` of the exact planar
    solution changes sign, to ``tol_deg``: an engine-independent value of a planar
    branch point. The bracket must hold exactly one crossing; it is cut into
    ``DET_CHUNK - 1`` cells per pass (the compiled kernel of :func:`planar_det_scan`)."""
    lo, hi = float(lo_deg), float(hi_deg)
    while hi - lo > tol_deg:
        g = np.linspace(lo, hi, DET_CHUNK)
        sign, _ = _det_on(scene, w_over_t, g)
        flips = np.nonzero(sign[1:] != sign[:-1])[0]
        if len(flips) != 1:
            raise OptionError(f"det F_u changes sign {len(flips)} times in [{lo}, {hi}] deg (w/t={w_over_t:g}); "
                             "give a bracket with one crossing")
        lo, hi = g[flips[0]], g[flips[0] + 1]
    return 0.5 * (lo + hi)


def point_near(branch: C.Branch, gamma_deg: float, *, where=None) -> C.Point:
    """The point of ``branch`` nearest ``gamma_deg`` (optionally among rows where ``where`` is true)."""
    g = np.degrees(branch.params["gamma"])
    mask = np.ones(len(g), bool) if where is None else np.asarray(where, bool)
    idx = np.nonzero(mask)[0]
    return branch.point(int(idx[np.argmin(np.abs(g[idx] - gamma_deg))]))


def gamma_at(locus: C.Branch, w_over_t: float) -> float:
    """``gamma`` (degrees) of a locus at ``w/t`` (cubic interpolation in ``w/t`` between the
    stored points; the locus must be monotone in ``w/t``; exact at a stored point such as
    an end on a bound)."""
    w, g = locus.params["w_over_t"], np.degrees(locus.params["gamma"])
    order = np.argsort(w)
    w, g = w[order], g[order]
    keep = np.concatenate([[True], np.diff(w) > 1e-12])
    return float(CubicSpline(w[keep], g[keep])(w_over_t))


def w_at(locus: C.Branch, gamma_deg: float) -> float:
    """``w/t`` of a locus where it reaches ``gamma_deg`` (cubic interpolation in ``gamma``;
    the locus must be monotone in ``gamma`` there)."""
    g, w = np.degrees(locus.params["gamma"]), locus.params["w_over_t"]
    order = np.argsort(g)
    g, w = g[order], w[order]
    keep = np.concatenate([[True], np.diff(g) > 1e-9])
    return float(CubicSpline(g[keep], w[keep])(gamma_deg))


_BUCKLED: dict = {}


def buckled_cells(bigon_scene: Scene, w_over_t: float, gammas: Sequence[float], *, to_deg: float = 120.0,
                  tol: float = 1e-12) -> tuple[list, list]:
    """Single-bigon solutions on the buckled branch (``alpha > 0``, born at B1) at each of ``gammas`` (rad).

    The branch is traced once per bigon scene and ``w/t`` (:func:`buckled_from_b1`,
    up to ``to_deg``) and cached; each solution is the branch point nearest ``gamma_i`` corrected by
    Newton at ``gamma_i`` exactly. Returns ``(solutions, params)``, one per cell.
    """
    key = (id(bigon_scene), float(w_over_t), float(to_deg))
    if key not in _BUCKLED:
        _BUCKLED[key] = (bigon_scene, buckled_from_b1(bigon_scene, float(w_over_t), to_deg=float(to_deg))[0])
    branch = _BUCKLED[key][1]
    lo, hi = (math.degrees(v) for v in (branch.params["gamma"].min(), branch.params["gamma"].max()))
    sols, params = [], []
    for g in gammas:
        gd = math.degrees(float(g))
        if not lo <= gd <= hi:
            raise SceneError(f"gamma = {gd:.4g} deg is outside the buckled branch traced at w/t = {w_over_t:g} "
                             f"({lo:.4g} to {hi:.4g} deg)")
        pt = point_near(branch, gd)
        q = bigon_scene.problem.param_values({**pt.params, "gamma": float(g)})
        r = newton(bigon_scene.problem, pt.u, q, tol=tol, max_iter=40)
        if not bool(r.converged):
            raise RuntimeError(f"the buckled bigon did not converge at gamma = {gd:.6g} deg")
        sols.append(np.asarray(r.u))
        params.append(q)
    return sols, params
