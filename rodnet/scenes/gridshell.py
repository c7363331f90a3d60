r"""An elastic gridshell as *data*: the description of a 2x2 grid of strips pinned at their
crossings, ends clamped on a shrinking square boundary (bending-active form finding).

:func:`gridshell_description` writes only a network description (the format of
:mod:`rodnet.scenes.from_file`); the scene is then built from that data alone,
``rodnet trace network --file gridshell_2x2.json --param shrink ...`` or
``network_scene(description)``. Nothing here is compiled or solved.

Geometry (flat reference, lengths in units of the crossing spacing ``h``):

* strips ``x0, x1`` run along ``x`` at ``y = -h/2, +h/2``; strips ``y0, y1`` along ``y`` at
  ``x = -h/2, +h/2``; each has total length ``L = h + 2 e`` and is cut at the two
  crossings into pieces ``<strip>_0, _1, _2`` of lengths ``e, h, e``;
* every strip lies flat: its thickness normal ``d2`` is ``+z`` (the grid's normal, the
  pins' axis) and its width ``d1`` lies in the grid; an ``x`` strip's frame is
  ``q_x = axis_angle(e_x, -pi/2)`` (``d1 = y, d2 = z, d3 = x``) and a ``y`` strip's is
  ``q_x`` turned by ``pi/2`` about ``d2``;
* crossings ``c00, c01, c10, c11`` (at ``x = -+h/2``, ``y = -+h/2``) are
  :class:`rodnet.network.Pin` joints, groups ``(x pieces, y pieces)``, 32 unknowns and
  conditions each; the joint angle ``delta1`` is the change of the crossing angle from
  90 degrees (the grid's shear);
* the eight ends are clamped with the flat frames at ``(-+L/2, y_j, 0)`` and
  ``(x_i, -+L/2, 0)``, each moved inward by ``shrink / 2`` (parameter ``shrink``: the
  boundary square's side shrinks by ``shrink``).

Inextensible strips can only take up the shrinking by bending out of the plane (the easy
way, about ``d1``, rigidity ``a``; in-plane bending costs ``b = a (w/t)^2``), so the grid
rises into a shell. At ``shrink = 0`` the flat grid is singular (its axial forces are
indeterminate, the Euler family of the clamped strips), so the description carries node
guesses for a small ``shrink_guess > 0``: every strip in the clamped-clamped buckling
mode ``z = (A/2)(1 - cos(2 pi t / L'))`` over its chord ``L' = L - shrink`` with the
amplitude ``A = (2/pi) sqrt(shrink L')`` that makes its arc length ``L`` to leading order
(up, a dome), the crossings at ``x, y = -+(h/2) L'/L`` and heights ``z(t)``, their
normals ``t_x x t_y`` of the two strips' tangents there. The pins have to twist the
strips to share a normal, so this is a guess that Newton corrects.
"""

from __future__ import annotations

import math

import numpy as np

from rodnet.errors import SceneError

__all__ = ["gridshell_description"]

Q_X = (math.sqrt(0.5), -math.sqrt(0.5), 0.0, 0.0)
"""Frame of a flat ``x`` strip: ``d1 = y``, ``d2 = z``, ``d3 = x``."""

_P = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])  # D = R P (rodnet.rotations.directors)


def _quat_from_directors(d1, d2, d3) -> list[float]:
    """Unit quaternion whose directors are ``d1, d2, d3`` (orthonormal, right-handed)."""
    R = np.stack([d1, d2, d3], axis=1) @ _P  # R = D P^-1, P^-1 = P
    tr = np.trace(R)
    if tr > 0:  # Shepperd's method, the branch with the largest pivot
        w = math.sqrt(1.0 + tr) / 2
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        r = math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / (2 * r)
        q[1 + i] = r / 2
        q[1 + j] = (R[j, i] + R[i, j]) / (2 * r)
        q[1 + k] = (R[k, i] + R[i, k]) / (2 * r)
    q = np.asarray(q)
    q = q / np.linalg.norm(q)
    return [float(v) for v in (q if q[0] >= 0 else -q)]


def gridshell_description(*, spacing: float = 1.0, end_length: float = 1.0, w_over_t: float = 5.0,
                          shrink_guess: float = 0.05, gravity: bool = False) -> dict:
    """The 2x2 gridshell's network description (JSON-able dict) with node guesses at
    ``shrink = shrink_guess`` (see the module docstring). ``gravity``: the strips' self-weight
    ``-g z_hat`` per unit length, parameter ``g`` (default 0), compiled in."""
    h, e = float(spacing), float(end_length)
    if not (h > 0 and e > 0 and w_over_t > 0 and 0 < shrink_guess < h + 2 * e):
        raise SceneError("gridshell needs spacing, end_length, w_over_t > 0 and 0 < shrink_guess < the strip length")
    L = h + 2 * e
    Lc = L - shrink_guess
    A = (2 / math.pi) * math.sqrt(shrink_guess * Lc)
    c = 0.5 * h * Lc / L  # crossing coordinate in the shrunk grid

    def height(x):  # the buckling mode over the chord, x in [-Lc/2, Lc/2]
        return 0.5 * A * (1 - math.cos(2 * math.pi * (x + Lc / 2) / Lc))

    def slope(x):
        return 0.5 * A * (2 * math.pi / Lc) * math.sin(2 * math.pi * (x + Lc / 2) / Lc)

    material = {"kind": "aspect_ratio", "w_over_t": "w_over_t"}
    strips, nodes = [], []
    lengths = (e, h, e)
    for line in ("x", "y"):
        for j in range(2):
            for k in range(3):
                strips.append({"name": f"{line}{j}_{k}", "material": material, "length": lengths[k]})
    half = {"offset": 0.0, "coef": 0.5, "param": "shrink"}
    mhalf = {"offset": 0.0, "coef": -0.5, "param": "shrink"}
    coords = (-0.5 * h, 0.5 * h)
    for j, yj in enumerate(coords):  # x strips: clamps W (west, 0 end) and E (east, 1 end)
        nodes.append({"name": f"W{j}", "kind": {"kind": "clamped", "position": [-L / 2, yj, 0.0], "frame": list(Q_X),
                                                "motion": [half, 0.0, 0.0]},
                      "ends": [{"strip": f"x{j}_0", "end": 0, "angle": 0.0}]})
        nodes.append({"name": f"E{j}", "kind": {"kind": "clamped", "position": [L / 2, yj, 0.0], "frame": list(Q_X),
                                                "motion": [mhalf, 0.0, 0.0]},
                      "ends": [{"strip": f"x{j}_2", "end": 1, "angle": 0.0}]})
    for i, xi in enumerate(coords):  # y strips: clamps S (south, 0 end) and N (north, 1 end), turned by pi/2
        nodes.append({"name": f"S{i}", "kind": {"kind": "clamped", "position": [xi, -L / 2, 0.0], "frame": list(Q_X),
                                                "motion": [0.0, half, 0.0]},
                      "ends": [{"strip": f"y{i}_0", "end": 0, "angle": math.pi / 2}]})
        nodes.append({"name": f"N{i}", "kind": {"kind": "clamped", "position": [xi, L / 2, 0.0], "frame": list(Q_X),
                                                "motion": [0.0, mhalf, 0.0]},
                      "ends": [{"strip": f"y{i}_2", "end": 1, "angle": math.pi / 2}]})
    for i in range(2):
        for j in range(2):
            x, y = (2 * i - 1) * c, (2 * j - 1) * c
            tx = np.array([1.0, 0.0, slope(x)])
            ty = np.array([0.0, 1.0, slope(y)])
            n = np.cross(tx, ty)
            d2 = n / np.linalg.norm(n)
            d3 = tx / np.linalg.norm(tx)
            d1 = np.cross(d2, d3)
            nodes.append({
                "name": f"c{i}{j}",
                "kind": {"kind": "pin", "groups": [0, 0, 1, 1]},
                "ends": [{"strip": f"x{j}_{i}", "end": 1, "angle": 0.0},
                         {"strip": f"x{j}_{i + 1}", "end": 0, "angle": 0.0},
                         {"strip": f"y{i}_{j}", "end": 1, "angle": math.pi / 2},
                         {"strip": f"y{i}_{j + 1}", "end": 0, "angle": math.pi / 2}],
                "guess": {"position": [x, y, 0.5 * (height(x) + height(y))], "frame": _quat_from_directors(d1, d2, d3),
                          "deltas": [0.0]},
            })
    out = {
        "name": "gridshell-2x2",
        "comment": "2x2 grid of strips pinned at the crossings, ends clamped on a square boundary shrinking by "
                   "'shrink'; node guesses are the buckled dome at shrink = %g (rodnet.scenes.gridshell)" % shrink_guess,
        "params": {"shrink": float(shrink_guess), "w_over_t": float(w_over_t)},
        "strips": strips,
        "nodes": nodes,
    }
    if gravity:
        out["gravity"] = "g"
        out["params"]["g"] = 0.0
        out["name"] = "gridshell-2x2-weight"
    return out
