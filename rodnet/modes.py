"""Classify a branch point of a planar strip network by the symmetry of its mode.

At a branch point the kernel direction ``(du, dlam)`` (see
:func:`continuation.nullspace.kernel_at`) is turned into the displacement field of
the centerlines, ``dX_k(s) = d/de X_k(s; u + e du)`` (a forward JVP of the
sampled solution). For a network that lies in a plane with unit normal ``n``:

* **out-of-plane** modes have ``dX`` along ``n`` only (odd under the mirror
  through the network's plane), **in-plane** modes have ``dX . n = 0``;
* for a mirror ``S`` of the planar state that maps strip ``i`` onto strip
  ``j`` (the bigon's mirror between its two strips), the mode is
  **symmetric** if ``dX_j = S dX_i`` and **antisymmetric** if ``dX_j = -S dX_i``.

Each parity is reported with the relative residual of the better of the two
alternatives, so a mixed (non-symmetric) mode is recognisable.
"""

from __future__ import annotations

import jax
import numpy as np

__all__ = ["mode_displacements", "planar_mode_class"]


def mode_displacements(sample_positions, u, p, du, s):
    """``dX`` of shape ``(K, n_s, 3)`` along ``du``: a JVP of ``sample_positions(u, p, s)``."""
    return jax.jvp(lambda v: sample_positions(v, p, s), (u,), (du,))[1]


def planar_mode_class(dX: np.ndarray, normal, mirror: np.ndarray, pairs) -> dict:
    """Parities of a mode of a planar network.

    Args:
        dX: ``(K, n_s, 3)`` displacement of every strip's centerline.
        normal: unit normal of the network's plane.
        mirror: ``(3, 3)`` mirror of the planar state.
        pairs: strip index pairs ``(i, j)`` that the mirror exchanges.
    """
    dX = np.asarray(dX)
    normal = np.asarray(normal, dtype=np.float64)
    scale = float(np.linalg.norm(dX)) or 1.0
    out = np.abs(dX @ normal)
    inplane = np.linalg.norm(dX - (dX @ normal)[..., None] * normal, axis=-1)
    oop = float(np.linalg.norm(out)) / scale
    inp = float(np.linalg.norm(inplane)) / scale
    plane = "out-of-plane" if oop > 0.99 else ("in-plane" if inp > 0.99 else "mixed")
    sym = sum(np.linalg.norm(dX[j] - dX[i] @ mirror.T) for i, j in pairs) / scale
    anti = sum(np.linalg.norm(dX[j] + dX[i] @ mirror.T) for i, j in pairs) / scale
    parity = "symmetric" if sym < 1e-3 else ("antisymmetric" if anti < 1e-3 else "none")
    return {
        "mode": f"{plane}, {parity} under the mirror between the strips",
        "plane": plane,
        "mirror_parity": parity,
        "parity_residual": float(min(sym, anti)),
    }
