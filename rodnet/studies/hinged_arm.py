"""Studies of the hinged bigon arm: the intersection-angle table of the paper's Figure
HingedBigonArmConfigSet and the approach of its ratios to the linear beam model.

:func:`arm_angles` traces the arm in ``gamma_1`` (pseudo-arclength, branch points
detected: an out-of-plane bifurcation would show up) and solves exactly at the requested
angles from the nearest traced point; :func:`linear_convergence` solves at small
``gamma_1`` and returns the ratio errors against :mod:`rodnet.beam_model`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

import continuation as C
from rodnet.beam_model import angle_ratios
from rodnet.study import trace_tree

__all__ = ["arm_angles", "linear_convergence", "joint_angles"]


def joint_angles(scene, u, gamma_1: float) -> np.ndarray:
    """``gamma_1 .. gamma_{N_b+1}`` (rad, float64) of the arm ``scene`` at the solution ``u``."""
    p = scene.params(gamma_1=gamma_1)
    n = scene.problem.description["n"]
    return np.array([gamma_1] + [float(scene.problem.measures[f"gamma_{i}"](u, p)) for i in range(2, n + 2)])


def arm_angles(scene, targets_deg: Sequence[float] = (45.0, 90.0, 135.0), *, start_deg: float = 5.0,
               path=None, name: str = "arm", force: bool = False) -> dict:
    """Trace ``scene`` (a hinged arm) in ``gamma_1`` from ``start_deg`` to ``max(targets_deg)``
    and solve at each target. Returns ``{"branch", "rows": [{"gamma_1", "angles_deg", "ratios",
    "linear", "y_max", "residual"}]}`` (angles in degrees, ratios ``gamma_i / gamma_{i-1}``)."""
    n = scene.problem.description["n"]
    br = trace_tree(scene, "gamma_1", math.radians(start_deg), math.radians(max(targets_deg)), path=path,
                    name=name, force=force, progress=False)[0]
    g = br.params["gamma_1"]
    rows = []
    for target in targets_deg:
        t = math.radians(target)
        i = int(np.argmin(np.abs(g - t)))
        res = C.newton(scene.problem, br.u[i], {"gamma_1": t}, tol=1e-12)
        if not bool(res.converged):
            raise C.ContinuationError(f"no arm solution at gamma_1 = {target} deg from the traced branch")
        gam = joint_angles(scene, res.u, t)
        p = scene.params(gamma_1=t)
        rows.append({
            "gamma_1": float(target),
            "angles_deg": np.degrees(gam).tolist(),
            "ratios": (gam[1:] / gam[:-1]).tolist(),
            "linear": [float(r) for r in angle_ratios(n)],
            "y_max": float(scene.problem.measures["y_max"](res.u, p)),
            "residual": float(res.residual_norm),
        })
    return {"branch": br, "rows": rows}


def linear_convergence(scene, gammas_deg: Sequence[float] = (2.0, 4.0, 8.0, 16.0)) -> dict:
    """Ratio errors ``|r_i - r_i^lin|`` (``(len(gammas), N_b)``) at small ``gamma_1`` and the
    observed orders ``log2(e(2g)/e(g))`` of their maxima (2 for ``O(gamma_1^2)``)."""
    n = scene.problem.description["n"]
    lin = np.array([float(r) for r in angle_ratios(n)])
    errs = []
    for gdeg in gammas_deg:
        g = math.radians(gdeg)
        res = C.newton(scene.problem, scene.start(g), {"gamma_1": g}, tol=1e-13)
        if not bool(res.converged):
            raise C.ContinuationError(f"no arm solution at gamma_1 = {gdeg} deg from the linear-beam start")
        gam = joint_angles(scene, res.u, g)
        errs.append(np.abs(gam[1:] / gam[:-1] - lin))
    errs = np.array(errs)
    emax = errs.max(axis=1)
    steps = np.log(np.asarray(gammas_deg[1:]) / np.asarray(gammas_deg[:-1]))
    return {"gammas_deg": list(gammas_deg), "errors": errs, "orders": (np.log(emax[1:] / emax[:-1]) / steps).tolist()}
