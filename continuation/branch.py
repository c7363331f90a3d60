"""Branches: the accepted points of one continuation run and their special points.

A :class:`Branch` is plain data (NumPy arrays on the host). It is built point by
point by :func:`continuation.trace`, written to HDF5 by :mod:`continuation.store`
as it grows, and read back by :func:`continuation.load`.

Shapes, for a branch of ``N`` points of a problem with ``n`` unknowns:

* ``u``: ``(N, n)`` float64, the unknowns;
* ``params[name]``: ``(N,)`` float64 for *every* parameter of the problem (the
  continued one varies, the others are constant; a two-parameter locus varies two);
* ``measures[name]``: ``(N,)`` float64;
* ``tangent``: ``(N, n + 1)`` float64, unit tangent in ``(u, lambda)``;
* ``step``: ``(N,)`` float64, the arclength step that reached the point (0 for the first);
* ``tests[name]``: ``(N,)`` float64, test-function values (written by :func:`continuation.trace`:
  ``fold`` = t_lam, ``det_sign``, ``log_abs_det``, ``eig_nearest``, ``eig_neg``, ``eig_pos``, ``next_ds``);
* ``stability``: ``(N,)`` int8, number of unstable directions, ``-1`` if unknown.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from .errors import LabelError
from .status import BranchStatus

__all__ = ["Point", "SpecialPoint", "Branch", "SPECIAL_KINDS"]

SPECIAL_KINDS = ("fold", "bp", "event", "end", "user")


@dataclasses.dataclass(frozen=True)
class Point:
    """One accepted point of a branch (host data)."""

    u: np.ndarray
    params: Mapping[str, float]
    measures: Mapping[str, float]
    tangent: np.ndarray
    step: float = 0.0
    tests: Mapping[str, float] = dataclasses.field(default_factory=dict)
    stability: int = -1


@dataclasses.dataclass(frozen=True)
class SpecialPoint:
    """A located special point, stored as row ``index`` of its branch.

    Attributes:
        kind: ``"fold"``, ``"bp"`` (branch point), ``"user"`` (a requested
            value of the continued parameter), ``"event"`` (zero of a
            measure) or ``"end"`` (branch end: a bound, the point limit or a failure).
        label: a short name unique on the branch, e.g. ``"F1"``, ``"B2"``.
        index: the row of the branch that holds the located point.
        params, measures: values at the point (radians for angles).
        multiplicity: for a branch point, the number of real eigenvalues of
            the bordered Jacobian that cross zero there (1: simple, 2: double, ...).
        info: free-form extra data (e.g. kernel symmetry, location accuracy).
    """

    kind: str
    label: str
    index: int
    params: Mapping[str, float]
    measures: Mapping[str, float]
    multiplicity: int = 1
    info: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.kind not in SPECIAL_KINDS:
            raise ValueError(f"special point kind must be one of {SPECIAL_KINDS}, got {self.kind!r}")


class Branch:
    """Points and special points of one branch.

    Built incrementally with :meth:`append` and :meth:`add_special`; arrays are
    exposed as read-only NumPy views.
    """

    def __init__(
        self,
        param: str,
        param_names: tuple[str, ...],
        measure_names: tuple[str, ...],
        n_unknowns: int,
        *,
        name: str | None = None,
        description: Mapping[str, Any] | None = None,
        units: Mapping[str, str] | None = None,
        options: Mapping[str, Any] | None = None,
        parent: str | None = None,
        parent_point: int = -1,
        status: str = "running",
        problem=None,
    ):
        self.name = name
        self.param = param
        self.param_names = tuple(param_names)
        self.measure_names = tuple(measure_names)
        self.test_names: tuple[str, ...] = ()
        self.n_unknowns = int(n_unknowns)
        self.description = dict(description or {})
        self.units = dict(units or {})
        self.options = dict(options or {})
        self.parent = parent
        self.parent_point = int(parent_point)
        self.status = status  # coerced to a BranchStatus (checked)
        self.problem = problem
        self.special: list[SpecialPoint] = []
        self._points: list[Point] = []

    @property
    def status(self) -> BranchStatus:
        """``running``, ``complete`` or ``failed: <reason>`` (a :class:`BranchStatus`)."""
        return self._status

    @status.setter
    def status(self, value) -> None:
        self._status = BranchStatus(value)

    # -- building ---------------------------------------------------------------------
    def append(self, point: Point) -> int:
        """Add an accepted point; returns its index."""
        if point.u.shape != (self.n_unknowns,):
            raise ValueError(f"point has {point.u.shape} unknowns, branch expects ({self.n_unknowns},)")
        if not self.test_names and point.tests:
            self.test_names = tuple(point.tests)
        self._points.append(point)
        return len(self._points) - 1

    def add_special(self, special: SpecialPoint) -> None:
        if any(s.label == special.label for s in self.special):
            raise ValueError(f"label {special.label!r} already used on this branch")
        self.special.append(special)

    def set_stability(self, index: int, value: int) -> None:
        p = self._points[index]
        self._points[index] = dataclasses.replace(p, stability=int(value))

    # -- reading ----------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._points)

    def point(self, index: int) -> Point:
        return self._points[index]

    @property
    def points(self) -> tuple[Point, ...]:
        return tuple(self._points)

    @property
    def u(self) -> np.ndarray:
        if not self._points:
            return np.zeros((0, self.n_unknowns))
        return np.stack([p.u for p in self._points])

    @property
    def params(self) -> dict[str, np.ndarray]:
        return {k: np.array([p.params[k] for p in self._points], dtype=np.float64) for k in self.param_names}

    @property
    def measures(self) -> dict[str, np.ndarray]:
        return {
            k: np.array([p.measures[k] for p in self._points], dtype=np.float64) for k in self.measure_names
        }

    @property
    def tangent(self) -> np.ndarray:
        if not self._points:
            return np.zeros((0, self.n_unknowns + 1))
        return np.stack([p.tangent for p in self._points])

    @property
    def step(self) -> np.ndarray:
        return np.array([p.step for p in self._points], dtype=np.float64)

    @property
    def tests(self) -> dict[str, np.ndarray]:
        return {
            k: np.array([p.tests.get(k, np.nan) for p in self._points], dtype=np.float64)
            for k in self.test_names
        }

    @property
    def stability(self) -> np.ndarray:
        return np.array([p.stability for p in self._points], dtype=np.int8)

    def values(self, name: str) -> np.ndarray:
        """Values of a parameter or measure along the branch."""
        if name in self.param_names:
            return self.params[name]
        if name in self.measure_names:
            return self.measures[name]
        raise LabelError(
            f"{name!r} is neither a parameter nor a measure of branch {self.name!r}; "
            f"parameters: {', '.join(self.param_names)}; measures: {', '.join(self.measure_names)}"
        )

    def find(self, label: str) -> SpecialPoint:
        for s in self.special:
            if s.label == label:
                return s
        labels = ", ".join(s.label for s in self.special) or "none"
        raise LabelError(f"branch {self.name!r} has no special point {label!r}; it has: {labels}")

    def specials(self, kind: str | None = None) -> list[SpecialPoint]:
        return [s for s in self.special if kind is None or s.kind == kind]

    def __repr__(self) -> str:
        sp = ", ".join(f"{s.label}@{s.params[self.param]:.6g}" for s in self.special)
        return f"Branch(name={self.name!r}, param={self.param!r}, points={len(self)}, status={self.status!r}, special=[{sp}])"
