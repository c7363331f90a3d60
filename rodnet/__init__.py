"""rodnet: the mechanics of elastic strip networks (Kirchhoff rods) in JAX.

Modules, one concept each:

* :mod:`rodnet.params`     -- ``Expr``: a constant or an affine function of one named parameter.
* :mod:`rodnet.material`   -- Timoshenko's torsion factor and the rigidity ratios ``a, b``.
* :mod:`rodnet.rotations`  -- quaternion conventions of the paper, directors, 3-1-2 Euler angles.
* :mod:`rodnet.strip`      -- the 13-state strip ODE (optional natural curvature, gravity).
* :mod:`rodnet.integrate`  -- fixed-step diffrax Runge--Kutta flow maps and their Jacobians.
* :mod:`rodnet.network`    -- nodes, node kinds, strips and the well-posedness count.
* :mod:`rodnet.shooting`   -- the multiple-shooting residual and its structured Jacobian.
* :mod:`rodnet.scenes`     -- builders for the paper's scenes (``bigon``, ``ring``, ``column``).
* :mod:`rodnet.stability`  -- the index of the second variation of the energy at an equilibrium;
  the module is callable: ``rodnet.stability(scene, point) -> StabilityResult``.
* :mod:`rodnet.sweeps`     -- ``sweep``: independent traces in parallel (processes, Dask) into one file.
* :mod:`rodnet.progress`   -- the one-line progress displays of a branch's points and a sweep's tasks.
* :mod:`rodnet.grid`       -- batched Newton solves of a scene over a grid of two parameters.
* :mod:`rodnet.design`     -- gradient-based design (optax) of equilibria and special points.

Everything is float64; angles are radians inside.
"""

import os

# One BLAS/LAPACK thread per process (a user's setting is kept). XLA's CPU linear algebra calls
# LAPACK, whose OpenBLAS threads spin while waiting: two rodnet processes on two cores (a sweep
# with 2 workers, or any two jobs) then ran each task 10-15x slower than one process alone;
# with one thread each they run side by side at full speed. The variables act only before NumPy/JAX
# load OpenBLAS (the command line, sweep workers, which inherit them); importing continuation caps
# the pools of a process that loaded them first (continuation.blas_threads, RODNET_BLAS_THREADS).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from continuation.exported import set_store  # noqa: E402


def _enable_compilation_cache() -> None:
    """JAX's persistent compilation cache in a user cache directory.

    A scene compiles its residual, Jacobian and continuation kernels once per
    problem structure (seconds); the cache lets a new process reuse them. The
    scenes' exported step kernels (:mod:`continuation.exported`) are kept in its
    subdirectory ``exported``, so that a new process need not trace them either.
    ``RODNET_JAX_CACHE=off`` disables both; ``RODNET_JAX_CACHE=DIR`` moves both.
    """
    setting = os.environ.get("RODNET_JAX_CACHE", "")
    if setting.lower() in ("off", "0", "no"):
        return
    path = setting or os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "rodnet", "jax")
    try:
        os.makedirs(path, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        # every kernel, the small eager ones too: reading one back is cheaper than compiling it
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        set_store(os.path.join(path, "exported"))
    except (OSError, AttributeError):  # a read-only home or an older JAX: run without the cache
        pass


_enable_compilation_cache()

from rodnet import stability  # noqa: E402
from rodnet.sweeps import Task, sweep  # noqa: E402

__all__ = ["__version__", "stability", "Task", "sweep"]
__version__ = "0.1.0"
