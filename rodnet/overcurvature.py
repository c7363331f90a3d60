r"""Overcurvature of a bigon ring: ``N_b alpha / 180 deg`` (paper section 6.1).

``alpha`` is the tangent angle of the *isolated* bigon with the same ``gamma`` and
``w/t`` (paper Figure BigonAnisotropy(c)): ``0`` while the planar bigon is the
stable state (``gamma`` at or below its first branch point ``B1``), and beyond
``B1`` the ``alpha > 0`` state of the buckled branch born there. A chain of
``N_b`` such bigons turns its bisector by ``2 alpha`` per cell and covers
``N_b alpha / 180 deg`` loops: the overcurvature.

It is a property of the single bigon, not of the ring's state, so it is computed
here by continuation of :func:`rodnet.scenes.bigon.bigon`: the planar branch
from 1 deg (or from a quarter of the thin-strip estimate ``pi sqrt(a) / b`` of
``B1`` when that is smaller) to 180 deg with branch-point detection, and, when ``B1`` lies below
``gamma``, the buckled branch switched at ``B1`` and traced to exactly ``gamma``
(its end point). The planar branch to ``B1`` is cached per ``(w/t, settings)``.
Above ``w/t = 8`` (``B1`` within a degree of zero, where the planar family is
nearly singular) the buckled state at ``gamma`` is continued in ``w/t`` from ``w/t = 8``.
"""

from __future__ import annotations

import math

import continuation as C
from rodnet.errors import OptionError
from rodnet.material import rigidity_ratios
from rodnet.scenes.bigon import bigon
from rodnet.study import DEFAULT_OPTIONS

__all__ = ["bigon_tangent_angle", "overcurvature"]

_B1_CACHE: dict = {}


def _bigon_b1(w_over_t: float, segments: int, steps: int):
    """``(scene, planar branch, B1 special point or None)`` of the planar bigon up to 180 deg."""
    key = (float(w_over_t), int(segments), int(steps))
    if key not in _B1_CACHE:
        scene = bigon(float(w_over_t), segments=segments, steps=steps)
        # start below B1: 1 deg, or a quarter of the thin-strip estimate pi sqrt(a) / b
        # of B1 when that is smaller (w/t = 20: B1 ~ 0.54 deg)
        a, b = rigidity_ratios(float(w_over_t))
        g0, g1 = min(math.radians(1.0), 0.25 * math.pi * math.sqrt(a) / b), math.pi
        planar = C.trace(scene.problem, scene.start(g0), "gamma",
                         params={"gamma": g0, "w_over_t": float(w_over_t)}, bounds=(g0, g1),
                         name="planar", **_opts())
        bps = planar.specials("bp")
        _B1_CACHE[key] = (scene, planar, bps[0] if bps else None)
    return _B1_CACHE[key]


REFERENCE_W_OVER_T = 8.0
"""Above this w/t, B1 lies within a degree of 0 (0.54 deg at w/t = 20) where the planar
family is nearly singular (the self-stress mode, singular value ~ gamma^2); there the
buckled state is reached from w/t = 8 at the same gamma by continuation in w/t."""


def _opts(**changes) -> dict:
    return {**DEFAULT_OPTIONS, "max_points": 400, **changes}


def _buckled_end(gamma: float, w_over_t: float, segments: int, steps: int):
    """``(scene, point)``: the buckled branch born at ``B1`` traced to exactly ``gamma``;
    ``point`` is ``None`` when the bigon is planar there (``gamma <= gamma(B1)`` or no ``B1``)."""
    scene, planar, b1 = _bigon_b1(w_over_t, segments, steps)
    if b1 is None or gamma <= b1.params["gamma"]:
        return scene, None
    start = C.switch(planar, b1.label)[0]
    for st in (start, start.reversed()):
        half = C.trace(scene.problem, st, bounds=(b1.params["gamma"], gamma), name="buckled", **_opts())
        end = half.point(len(half) - 1)
        if abs(end.params["gamma"] - gamma) <= 1e-9 * max(1.0, gamma):
            return scene, end
    raise C.ContinuationError(
        f"the buckled bigon branch born at B1 = {math.degrees(b1.params['gamma']):.4f} deg "
        f"(w/t = {w_over_t}) did not reach gamma = {math.degrees(gamma):.4f} deg"
    )


def bigon_tangent_angle(gamma: float, w_over_t: float, *, segments: int = 4, steps: int = 8) -> float:
    """``alpha`` (rad, >= 0) of the isolated bigon at ``gamma`` (rad) and ``w/t``.

    ``0`` when ``gamma <= gamma(B1)`` (the planar bigon; also when no ``B1`` lies
    below 180 deg); otherwise ``|alpha|`` at the end point of the buckled branch
    born at ``B1``, traced to exactly ``gamma`` (its two halves are mirror images,
    ``alpha -> -alpha``); above ``w/t = 8`` that state at ``w/t = 8`` continued in ``w/t``.
    """
    gamma, w_over_t = float(gamma), float(w_over_t)
    if not 0.0 <= gamma <= math.pi:
        raise OptionError(f"gamma must lie in [0, pi] rad for the bigon's tangent angle, got {gamma!r}")
    scene, end = _buckled_end(gamma, min(w_over_t, REFERENCE_W_OVER_T), segments, steps)
    if end is None:
        return 0.0
    if w_over_t > REFERENCE_W_OVER_T:
        branch = C.trace(scene.problem, end.u, "w_over_t", params={"gamma": gamma, "w_over_t": REFERENCE_W_OVER_T},
                         bounds=(REFERENCE_W_OVER_T, w_over_t), name="buckled-w", **_opts(detect_bps=False))
        end = branch.point(len(branch) - 1)
        if abs(end.params["w_over_t"] - w_over_t) > 1e-9 * w_over_t:
            raise C.ContinuationError(
                f"the buckled bigon at {math.degrees(gamma):.4f} deg did not reach w/t = {w_over_t}"
            )
    return float(abs(end.measures["alpha"]))


def overcurvature(n_cells: int, gamma: float, w_over_t: float, **settings) -> float:
    """``N_b alpha / pi`` for a ring of ``n_cells`` bigons at ``gamma`` (rad) and ``w/t``."""
    return float(n_cells) * bigon_tangent_angle(gamma, w_over_t, **settings) / math.pi
