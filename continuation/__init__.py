"""continuation: problem-agnostic numerical continuation in JAX.

Solve and follow ``F(u, p) = 0`` for any smooth residual written in JAX:
Newton's method, pseudo-arclength continuation with fold / branch-point
detection (determinant and eigenvalue test functions), branch switching,
a phase condition for branches of non-isolated solutions, two-parameter
continuation of folds and pitchforks, and an HDF5 store.
"""

import jax

jax.config.update("jax_enable_x64", True)

from .blas_threads import limit_blas_threads  # noqa: E402

limit_blas_threads()  # small host linear algebra: one BLAS thread unless RODNET_BLAS_THREADS says

from .errors import ContinuationError, EngineError, LabelError, ProblemError, StatusError, StoreError  # noqa: E402
from .branch import Branch, Point, SpecialPoint  # noqa: E402
from .status import BranchStatus  # noqa: E402
from .newton import NewtonResult, newton  # noqa: E402
from .options import ContinuationOptions  # noqa: E402
from .problem import Problem, as_param_dict  # noqa: E402
from .stepper import Stepper  # noqa: E402
from .trace import BranchStart, continue_branch, stepper, trace  # noqa: E402
from .nullspace import kernel_at  # noqa: E402
from .switch import branch_tangent, switch  # noqa: E402
from .phase import phase_data, phase_fixed  # noqa: E402
from .join import trace_both  # noqa: E402
from .tree import TreePlan, resume_tree, trace_tree  # noqa: E402
from .locus import augmented_problem, locus, locus_values  # noqa: E402
from .implicit import Equilibrium, equilibrium, special_point, special_point_inputs  # noqa: E402
from .batch import BatchResult, batch_newton  # noqa: E402
from .store import BranchWriter, list_branches, load, open_for_resume  # noqa: E402
from .store import save_branch as save  # noqa: E402  (continuation.save(branch, path, name))
from .deflation import (  # noqa: E402
    DeflatedContinuation,
    DeflatedSolve,
    DeflationOptions,
    SearchResult,
    SymmetricProblem,
    Symmetry,
    deflated_continuation,
    deflated_newton,
    deflated_search,
    trace_found,
)

__all__ = [
    # errors of input
    "EngineError",
    "ProblemError",
    "StatusError",
    "LabelError",
    "StoreError",
    "ContinuationError",
    # host threads
    "limit_blas_threads",
    # problems and results
    "Problem",
    "as_param_dict",
    "Branch",
    "BranchStatus",
    "Point",
    "SpecialPoint",
    "ContinuationOptions",
    # equilibria and special points
    "NewtonResult",
    "newton",
    "Equilibrium",
    "equilibrium",
    "special_point",
    "special_point_inputs",
    "kernel_at",
    "BatchResult",
    "batch_newton",
    # continuation
    "BranchStart",
    "Stepper",
    "stepper",
    "trace",
    "trace_both",
    "continue_branch",
    "switch",
    "branch_tangent",
    "phase_fixed",
    "phase_data",
    "TreePlan",
    "trace_tree",
    "resume_tree",
    # two-parameter loci
    "augmented_problem",
    "locus",
    "locus_values",
    # files
    "BranchWriter",
    "list_branches",
    "load",
    "open_for_resume",
    "save",
    # deflation
    "DeflatedContinuation",
    "DeflatedSolve",
    "DeflationOptions",
    "SearchResult",
    "SymmetricProblem",
    "Symmetry",
    "deflated_continuation",
    "deflated_newton",
    "deflated_search",
    "trace_found",
]

__version__ = "0.1.0"
