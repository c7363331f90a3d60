"""continuation: problem-agnostic numerical continuation in JAX.

Solve and follow ``F(u, p) = 0`` for any smooth residual written in JAX:
Newton's method, pseudo-arclength continuation with fold / branch-point
detection (determinant and eigenvalue test functions), branch switching,
two-parameter continuation of folds and pitchforks, and an HDF5 store.
"""

import jax

jax.config.update("jax_enable_x64", True)

from .branch import Branch, Point, SpecialPoint  # noqa: E402
from .newton import NewtonResult, newton  # noqa: E402
from .options import ContinuationOptions  # noqa: E402
from .problem import Problem, ProblemError  # noqa: E402
from .trace import BranchStart, ContinuationError, continue_branch, trace  # noqa: E402
from .switch import switch  # noqa: E402
from .join import trace_both  # noqa: E402
from .locus import locus, locus_values  # noqa: E402
from .batch import BatchResult, batch_newton  # noqa: E402
from .store import load  # noqa: E402
from .store import save_branch as save  # noqa: E402  (continuation.save(branch, path, name))
from .deflation import (  # noqa: E402
    DeflatedContinuation,
    DeflatedSolve,
    DeflationOptions,
    SearchResult,
    SymmetricProblem,
    deflated_continuation,
    deflated_newton,
    deflated_search,
    trace_found,
)

__all__ = [
    "BatchResult",
    "Branch",
    "BranchStart",
    "ContinuationError",
    "ContinuationOptions",
    "NewtonResult",
    "Point",
    "Problem",
    "ProblemError",
    "SpecialPoint",
    "continue_branch",
    "newton",
    "trace",
    "trace_both",
    "switch",
    "locus",
    "locus_values",
    "load",
    "save",
    "batch_newton",
    "DeflatedContinuation",
    "DeflatedSolve",
    "DeflationOptions",
    "SearchResult",
    "SymmetricProblem",
    "deflated_continuation",
    "deflated_newton",
    "deflated_search",
    "trace_found",
]

__version__ = "0.1.0"
