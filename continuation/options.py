"""Options of pseudo-arclength continuation (a frozen dataclass, validated on creation)."""

from __future__ import annotations

import dataclasses
import math

from .problem import ProblemError

__all__ = ["ContinuationOptions"]


@dataclasses.dataclass(frozen=True)
class ContinuationOptions:
    """Settings of :func:`continuation.trace`.

    Step control:
        ds: first arclength step (in the Euclidean norm of ``(u, lam)``).
        ds_min, ds_max: bounds on the step. The branch fails when the corrector
            does not converge even at ``ds_min``.
        growth, shrink: factors applied after an easy step (at most
            ``easy_iterations`` Newton iterations) and after a rejected one.
        max_turn: largest accepted angle (radians) between consecutive tangents;
            a sharper turn is retried with a smaller step.
        max_points: point limit (the branch then ends with status ``complete``).
        max_folds: ``k > 0`` ends the branch (``complete``) a point or two past
            its ``k``-th fold (past it, so its stability is known on both sides) -- e.g. a state traced towards the fold where it is born,
            without the way back along the other half; ``0``: no limit.
        max_bps: the same for branch points: ``k > 0`` ends the branch a point or two
            past its ``k``-th branch point -- e.g. a bifurcated branch traced to the
            pitchfork where it rejoins its parent, without the mirror half beyond it
            (there a symmetric pitchfork is also a turning point in the parameter).
    Corrector:
        tol: convergence threshold on ``max|F|``; max_iterations per correction.
        chord_max: chord updates (the LU of a nearby point's bordered matrix, one
            residual each) tried before the Newton iterations of a correction; ``0``: none.
    Detection:
        detect_folds: sign of the parameter component of the tangent.
        detect_bps: sign of ``det B`` and the eigenvalue count of ``B``.
        eigen_test: use the eigenvalue count (catches even numbers of
            simultaneous crossings that leave ``det B`` unchanged).
        n_eigs: size of the shift-invert block (eigenvalues nearest zero).
        eig_iters: block inverse iterations per point (warm-started).
        locate_tol: special points are located to
            ``locate_tol * max(1, |lam|)`` in the parameter.
        events: measure names whose zeros are located as ``event`` points.
        user_values: values of the continued parameter where a point is located
            exactly (``user`` points ``U1, U2, ...``, AUTO's UZR), each time the
            branch passes one.
        det_dip: a step across which ``log|det B|`` changes by more than this
            is searched inside for pairs of branch points (see ``scan_bps``).
        det_refine_points, det_refine_depth: interior samples per refinement
            and levels of refinement.
    """

    ds: float = 0.02
    ds_min: float = 1e-7
    ds_max: float = 0.1
    growth: float = 1.5
    shrink: float = 0.5
    easy_iterations: int = 3
    max_turn: float = 0.6
    max_points: int = 2000
    max_folds: int = 0
    max_bps: int = 0
    tol: float = 1e-10
    max_iterations: int = 10
    chord_max: int = 8
    detect_folds: bool = True
    detect_bps: bool = True
    eigen_test: bool = True
    n_eigs: int = 8
    eig_iters: int = 8
    locate_tol: float = 1e-8
    events: tuple[str, ...] = ()
    user_values: tuple[float, ...] = ()
    det_dip: float = 1.0
    det_refine_points: int = 4
    det_refine_depth: int = 3

    def __post_init__(self):
        for name in ("ds", "ds_min", "ds_max", "growth", "shrink", "max_turn", "tol", "locate_tol", "det_dip"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ProblemError(f"option {name} must be a positive finite number, got {v!r}")
        if not self.ds_min <= self.ds <= self.ds_max:
            raise ProblemError(
                f"options need ds_min <= ds <= ds_max, got ds_min={self.ds_min}, ds={self.ds}, ds_max={self.ds_max}"
            )
        if not 0 < self.shrink < 1 or self.growth < 1:
            raise ProblemError(f"options need 0 < shrink < 1 <= growth, got shrink={self.shrink}, growth={self.growth}")
        for name in ("max_points", "max_iterations", "n_eigs", "eig_iters", "easy_iterations", "det_refine_points",
                     "det_refine_depth"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ProblemError(f"option {name} must be a positive integer, got {v!r}")
        for name in ("max_folds", "max_bps", "chord_max"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 0:
                raise ProblemError(f"option {name} must be a non-negative integer (0: no limit), got {v!r}")
        object.__setattr__(self, "events", tuple(self.events))
        try:
            values = tuple(float(v) for v in self.user_values)
        except (TypeError, ValueError):
            raise ProblemError(f"option user_values must be a sequence of numbers, got {self.user_values!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise ProblemError(f"option user_values must be finite, got {self.user_values!r}")
        object.__setattr__(self, "user_values", values)

    def replace(self, **changes) -> "ContinuationOptions":
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            valid = ", ".join(f.name for f in dataclasses.fields(self))
            raise ProblemError(f"unknown continuation option(s) {sorted(unknown)}; valid options: {valid}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["events"] = list(self.events)
        d["user_values"] = list(self.user_values)
        return d
