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

__all__ = ["diagram", "display_values", "axis_label", "branch_colors"]


def display_values(branch, name: str) -> np.ndarray:
    """Values of a parameter or measure of ``branch``, in degrees if it is an angle."""
    v = branch.values(name)
    return np.degrees(v) if branch.units.get(name, "") == "rad" else v


def axis_label(branch, name: str) -> str:
    pretty = {"gamma": "γ", "alpha": "α", "epsilon": "ε: elastic energy / (GJ/ℓ)", "theta": "θ", "psi": "ψ",
              "phi": "φ", "w_over_t": "w/t"}.get(name, name)
    return f"{pretty} (deg)" if branch.units.get(name, "") == "rad" else pretty


def branch_colors(n: int, colors=None) -> list:
    """``n`` distinct colours: ``colors`` if given (cycled), the default cycle while it lasts,
    ``tab20`` up to 20 branches, then evenly spaced hues."""
    import matplotlib.pyplot as plt  # on first use: importing rodnet must not choose a backend before a notebook does

    if colors:
        return [colors[i % len(colors)] for i in range(n)]
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    if n <= len(cycle):
        return cycle[:n]
    if n <= 20:
        return [plt.get_cmap("tab20")(i) for i in range(n)]
    return [plt.get_cmap("hsv")(i / n) for i in range(n)]


def _place_labels(ax, marks, fontsize=8, min_px=12.0):
    """Annotate ``marks`` ``[(x, y, text)]`` so that no two labels overlap: a label that would
    sit within ``min_px`` pixels of one already placed is moved up in steps of ``min_px``."""
    ax.autoscale_view()
    # marks that fall on one spot (branches meeting at a point) share one label "B1/B4"
    groups: list[list] = []
    for x, y, text in marks:
        px, py = ax.transData.transform((x, y))
        for g in groups:
            if abs(g[2] - px) < 3.0 and abs(g[3] - py) < 3.0:
                if text not in g[4]:
                    g[4].append(text)
                break
        else:
            groups.append([x, y, px, py, [text]])
    placed = []
    out = []
    for x, y, _, _, texts in groups:
        text = "/".join(texts)
        px, py = ax.transData.transform((x, y))
        dy = 4.0
        while any(abs(px - qx) < 3.2 * min_px and abs(py + dy - qy) < min_px for qx, qy in placed):
            dy += min_px
        placed.append((px, py + dy))
        out.append(ax.annotate(text, (x, y), textcoords="offset points", xytext=(4, dy), fontsize=fontsize,
                               arrowprops=dict(arrowstyle="-", lw=0.5, color="0.4") if dy > 4.0 else None))
    return out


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
    import matplotlib.pyplot as plt  # on first use: importing rodnet must not choose a backend before a notebook does

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 4))
    branches = list(branches)
    palette = branch_colors(len(branches), colors)
    marks = []
    with_stability = False
    for i, br in enumerate(branches):
        if len(br) == 0:
            continue
        xs, ys = display_values(br, x), display_values(br, y)
        color = palette[i]
        stab = br.stability.copy()
        for sp in br.special:  # a special point starts the run of the index just after it
            sides = sp.info.get("stability_sides") if hasattr(sp, "info") else None
            if sides and len(sides) == 2 and sides[1] >= 0:
                stab[sp.index] = sides[1]
        with_stability = with_stability or bool(np.any(stab >= 0))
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
                marks.append((px, py, sp.label))
    if marks:
        _place_labels(ax, sorted(marks, key=lambda m: (m[0], m[1])))
    ref = branches[0]
    ax.set_xlabel(axis_label(ref, x))
    ax.set_ylabel(axis_label(ref, y))
    if legend and (len(branches) > 1 or with_stability):
        handles, names = ax.get_legend_handles_labels()
        if with_stability:
            from matplotlib.lines import Line2D  # with pyplot, on first use

            handles += [Line2D([], [], color="k", ls="-", lw=1.6), Line2D([], [], color="k", ls="--", lw=1.6)]
            names += ["stable", "unstable"]
        ax.legend(handles, names, fontsize=7, loc="best", ncol=2 if len(handles) > 8 else 1)
    ax.grid(alpha=0.3)
    return ax
