r"""The linear continuous-beam model of the hinged bigon arm (paper appendix, eq. continuousbeam).

For small ``gamma_1`` the arm stays in its plane and, by the mirror symmetry that
swaps its two strips, half of it is a continuous beam of ``N_b`` equal spans ``l``
over ``N_b + 1`` supports (the joints: no transverse displacement, free rotation).
The rotation of the beam at support ``i`` is ``eta_i = (-1)^(i+1) gamma_i / 2``.

Derivation (displacement method). A span between supports ``i`` and ``i+1`` with end
rotations ``eta_i, eta_{i+1}`` and no transverse end displacement carries the end
moments ``(EI/l)(4 eta_i + 2 eta_{i+1})`` and ``(EI/l)(2 eta_i + 4 eta_{i+1})``. Moment
equilibrium of every joint (no moment is applied at a pin about its axis) gives, with
``eta_1 = gamma_1 / 2`` prescribed at the clamp,

.. math::

    4\eta_1 + 2\eta_2 = M_{21} l / EI,\qquad
    \eta_{i-1} + 4\eta_i + \eta_{i+1} = 0\ (2 \le i \le N_b),\qquad
    2\eta_{N_b} + 4\eta_{N_b+1} = 0 .

The last row gives ``r_{N_b+1} = -eta_{N_b+1}/eta_{N_b} = 1/2`` (the propped
cantilever); eliminating ``eta_{N_b+1}`` from row ``N_b`` gives
``eta_{N_b-1} + (7/2) eta_{N_b} = 0``, ``r_{N_b} = 2/7``; the interior rows give, with
``r_i = -eta_i / eta_{i-1} = gamma_i / gamma_{i-1}``,

.. math::  1 - 4 r_i + r_i r_{i+1} = 0 \iff r_i = \frac{1}{4 - r_{i+1}},

applied from ``i = N_b - 1`` down to ``i = 2``: ``1/2, 2/7, 7/26, 26/97, ...``, tending
to the root ``2 - sqrt(3) = 0.26795`` of ``r^2 - 4 r + 1 = 0`` (the other root
``2 + sqrt(3)`` grows away from the clamp). For ``N_b = 1`` the only ratio is ``1/2``.
The ratios are rational and independent of ``EI``, ``l`` and ``gamma_1``; the end
stiffness is ``M_21 / gamma_1 = (2 - r_2) EI / l``.

:func:`angle_ratios` returns them exactly (``fractions.Fraction``) by that backward
recurrence; :func:`angle_sequence` solves the tridiagonal system itself (an
independent computation of the same numbers) and returns ``gamma_1 .. gamma_{N_b+1}``.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from rodnet.errors import OptionError

__all__ = ["angle_ratios", "angle_sequence", "end_stiffness", "ASYMPTOTIC_RATIO"]

ASYMPTOTIC_RATIO = 2.0 - math.sqrt(3.0)
"""``2 - sqrt(3)``: the ratio ``gamma_i / gamma_{i-1}`` far from the free end."""


def _check_cells(n_cells) -> int:
    if not isinstance(n_cells, (int, np.integer)) or isinstance(n_cells, bool) or n_cells < 1:
        raise OptionError(f"the number of bigon cells N_b is a positive integer, got {n_cells!r}")
    return int(n_cells)


def angle_ratios(n_cells: int) -> list[Fraction]:
    """The exact ratios ``[r_2, ..., r_{N_b+1}]``, ``r_i = gamma_i / gamma_{i-1}``, of an arm of
    ``n_cells`` cells: ``r_{N_b+1} = 1/2``, ``r_{N_b} = 2/7`` (``N_b >= 2``) and
    ``r_i = 1/(4 - r_{i+1})`` below."""
    n = _check_cells(n_cells)
    if n == 1:
        return [Fraction(1, 2)]
    r = [Fraction(2, 7), Fraction(1, 2)]  # r_{N_b}, r_{N_b+1}
    for _ in range(n - 2):
        r.insert(0, 1 / (4 - r[0]))
    return r


def angle_sequence(n_cells: int, gamma_1: float = 1.0) -> np.ndarray:
    """``gamma_1 .. gamma_{N_b+1}`` (float64 ``(N_b+1,)``, units of ``gamma_1``) from the
    joint equilibrium equations of the module docstring, solved as one linear system."""
    n = _check_cells(n_cells)
    size = n + 1  # eta_1 .. eta_{N_b+1}
    A = np.zeros((size, size))
    rhs = np.zeros(size)
    A[0, 0], rhs[0] = 1.0, 0.5 * gamma_1  # eta_1 prescribed
    for i in range(1, n):  # interior joints: 2 eta_{i-1} + 8 eta_i + 2 eta_{i+1} = 0
        A[i, i - 1], A[i, i], A[i, i + 1] = 2.0, 8.0, 2.0
    A[n, n - 1], A[n, n] = 2.0, 4.0  # the free end: one span only
    eta = np.linalg.solve(A, rhs)
    signs = (-1.0) ** np.arange(size)  # eta_i = (-1)^(i+1) gamma_i / 2, i from 1
    return 2.0 * signs * eta


def end_stiffness(n_cells: int) -> Fraction:
    """``M_21 / gamma_1`` in units of ``EI / l``: ``2 - r_2`` (``3/2`` for ``N_b = 1``)."""
    return 2 - angle_ratios(n_cells)[0]
