"""Kernel directions of the extended Jacobian at a singular point of a branch.

At a branch point ``z0`` of multiplicity ``m`` the extended Jacobian
``F_z = [F_u, F_lam]`` (shape ``(n, n+1)``) has a kernel of dimension ``m + 1``: the
branch tangent ``t0`` and ``m`` bifurcating directions. :func:`kernel_at` returns those
``m`` directions, orthonormal and orthogonal to the tangent, from the SVD of ``F_z``.
Branch switching (:mod:`continuation.switch`) starts from them and the tracer passes
them to a problem's ``describe_kernel`` (the symmetry of a mode).
"""

from __future__ import annotations

import numpy as np

from .kernels import kernels_for

__all__ = ["kernel_at"]


def kernel_at(problem, param: str, z0, t0, pfixed: dict, multiplicity: int, fz=None) -> np.ndarray:
    """Kernel directions of ``F_z(z0)`` orthogonal to the branch tangent ``t0``: ``(n+1, m)``.

    ``fz``: ``F_z`` at ``z0`` if the caller has it (e.g. from the corrector), else it is computed.
    """
    if fz is None:
        fz = kernels_for(problem, param).jacobian(z0, pfixed)
    fz = np.asarray(fz)
    n = problem.n_unknowns
    m = max(1, int(multiplicity))
    _, _, vt = np.linalg.svd(fz, full_matrices=True)
    null = vt[n - m:].T
    t = null @ (null.T @ np.asarray(t0, dtype=np.float64))
    t /= np.linalg.norm(t)
    q, _ = np.linalg.qr(np.column_stack([t, null]))
    return q[:, 1 : m + 1]
