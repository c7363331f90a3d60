"""Bifurcation diagrams: a measure against a parameter for one or more branches.

Angle-valued quantities (units ``"rad"``) are drawn in degrees. Special points
are marked (branch points: filled black circles; folds: grey circles; ends:
small ticks) and labelled. Where a branch carries stability information
(``stability >= 0``), stable parts are solid and unstable parts dashed.
Usable inline in a notebook (pass ``ax``) and by the command line.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

__all__ = ["diagram", "display_values", "axis_label"]


def display_values(branch, name: str) -> np.ndarray:
    """Values of a parameter or measure of ``branch``, in degrees if it is an angle."""
    v = branch.values(name)
    return np.degrees(v) if branch.units.get(name, "") == "rad" else v


def axis_label(branch, name: str) -> str:
    pretty = {"gamma": "γ", "alpha": "α", "epsilon": "ε", "theta": "θ", "psi": "ψ", "phi": "φ",
              "w_over_t": "w/t"}.get(name, name)
    return f"{pretty} (deg)" if branch.units.get(name, "") == "rad" else pretty


def _segments_by_stability(stab: np.ndarray):
    """Runs of equal stability class: (start, stop, cls) with cls -1 unknown, 0 stable, 1 unstable.

    Unknown points between two known points of the same class take that class
    (stability evaluated every k points)."""
    cls = np.where(stab < 0, -1, np.where(stab == 0, 0, 1))
    known = np.flatnonzero(cls >= 0)
    for i0, i1 in zip(known[:-1], known[1:]):
        if i1 > i0 + 1 and cls[i0] == cls[i1]:
            cls[i0 + 1 : i1] = cls[i0]
    runs, start = [], 0
    for i in range(1, len(cls) + 1):
        if i == len(cls) or cls[i] != cls[start]:
            runs.append((start, i, int(cls[start])))
            start = i
    return runs


def diagram(branches: Iterable, x: str, y: str, *, ax=None, labels: bool = True, colors=None, legend: bool = True):
    """Draw ``y`` against ``x`` for each branch; returns the matplotlib axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 4))
    branches = list(branches)
    cycle = colors or plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, br in enumerate(branches):
        if len(br) == 0:
            continue
        xs, ys = display_values(br, x), display_values(br, y)
        color = cycle[i % len(cycle)]
        stab = br.stability
        first = True
        for a, b, cls in _segments_by_stability(stab):
            sl = slice(a, min(b + 1, len(xs)))
            ax.plot(xs[sl], ys[sl], color=color, ls="--" if cls == 1 else "-", lw=1.6,
                    label=(br.name or f"branch {i}") if first else None)
            first = False
        for sp in br.special:
            if sp.kind == "end":
                continue
            px, py = xs[sp.index], ys[sp.index]
            face = "k" if sp.kind == "bp" else ("0.6" if sp.kind == "fold" else "w")
            ax.plot([px], [py], "o", mfc=face, mec="k", ms=6, zorder=5)
            if labels:
                ax.annotate(sp.label, (px, py), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ref = branches[0]
    ax.set_xlabel(axis_label(ref, x))
    ax.set_ylabel(axis_label(ref, y))
    if legend and len(branches) > 1:
        ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    return ax
