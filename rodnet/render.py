"""3-D renderings of strip networks: each centerline swept by the width along ``d1``.

The strip surface is ``X(s) + r d1(s)`` for ``r in [-w/2, w/2]`` (the paper's
renderings; thickness not shown). Strips are coloured per strip (or per cell
when the scene provides a colouring); axes are equal so shapes are not distorted.
"""

from __future__ import annotations

import numpy as np

from rodnet.stability import mode_shape

__all__ = ["render_shape", "render_mode", "strip_surfaces"]


def strip_surfaces(centerlines: np.ndarray, d1: np.ndarray, width: float):
    """Surface grids ``(K, n_samples, 2, 3)``: the two long edges of every strip."""
    half = 0.5 * width
    return np.stack([centerlines - half * d1, centerlines + half * d1], axis=2)


def _equal_axes(ax, pts: np.ndarray, elev: float, azim: float) -> None:
    """Cube limits around the points ``(m, 3)`` (equal scale on x, y, z) and the view angles."""
    centre = 0.5 * (pts.max(axis=0) + pts.min(axis=0))
    radius = 0.5 * float(np.max(pts.max(axis=0) - pts.min(axis=0))) or 1.0
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - radius, c + radius)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=elev, azim=azim)


def render_shape(scene, u, p, *, ax=None, width: float = 0.06, n_samples: int = 65, colors=None,
                 title: str | None = None, elev: float = 25.0, azim: float = -60.0):
    """Draw the network of ``scene`` at the solution ``u`` and parameters ``p``; returns the 3-D axes."""
    import matplotlib.pyplot as plt  # on first use: importing rodnet must not choose a backend before a notebook does

    if ax is None:
        fig = plt.figure(figsize=(4, 4))
        ax = fig.add_subplot(projection="3d")
    X, d1 = scene.centerlines(u, p, n_samples)
    surf = strip_surfaces(X, d1, width)
    palette = colors or ["#2a7ab0", "#3a3a3a", "#4caf50", "#c0392b", "#8e44ad", "#e67e22"]
    for k in range(surf.shape[0]):
        grid = surf[k]  # (n, 2, 3)
        ax.plot_surface(grid[..., 0], grid[..., 1], grid[..., 2], color=palette[k % len(palette)],
                        shade=True, linewidth=0, antialiased=True, alpha=0.95)
        ax.plot(X[k, :, 0], X[k, :, 1], X[k, :, 2], color="k", lw=0.4)
    _equal_axes(ax, surf.reshape(-1, 3), elev, azim)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def render_mode(scene, point, result, k: int = 0, *, amplitude: float = 0.15, ax=None, width: float = 0.06,
                title: str | None = None, elev: float = 25.0, azim: float = -60.0):
    """Draw mode ``k`` of a :class:`rodnet.stability.StabilityResult`: the equilibrium ``point``
    (``(u, params)`` or a continuation ``Point``) in grey and the shape displaced along the mode
    (largest centreline displacement ``amplitude``) in colour; returns the 3-D axes."""
    import matplotlib.pyplot as plt  # on first use: importing rodnet must not choose a backend before a notebook does


    if ax is None:
        fig = plt.figure(figsize=(4, 4))
        ax = fig.add_subplot(projection="3d")
    X0, d10 = mode_shape(scene, point, result, k, amplitude=0.0)
    X, d1 = mode_shape(scene, point, result, k, amplitude=amplitude)
    palette = ["#2a7ab0", "#c0392b", "#4caf50", "#8e44ad", "#e67e22", "#3a3a3a"]
    for surf, colors, alpha in ((strip_surfaces(X0, d10, width), ["0.7"], 0.35), (strip_surfaces(X, d1, width), palette, 0.95)):
        for j in range(surf.shape[0]):
            grid = surf[j]
            ax.plot_surface(grid[..., 0], grid[..., 1], grid[..., 2], color=colors[j % len(colors)], shade=True,
                            linewidth=0, antialiased=True, alpha=alpha)
    _equal_axes(ax, np.concatenate([X0.reshape(-1, 3), X.reshape(-1, 3)]), elev, azim)
    lam = float(result.eigenvalues[k])
    ax.set_title(title or f"mode {k + 1}: eigenvalue {lam:.4g} ({'unstable' if lam < -result.zero_tol else 'stable'})",
                 fontsize=9)
    return ax
