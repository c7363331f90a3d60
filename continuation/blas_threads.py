"""How many threads the host's BLAS and LAPACK may use: one, unless ``RODNET_BLAS_THREADS`` says.

The engine's host-side linear algebra (NumPy's SVDs of ``F_u`` and ``F_z`` at special points,
the eigen-solves of the stability index) works on matrices of tens to a few hundred rows.
For these, OpenBLAS's worker threads cost more than they give, and on a machine whose cores
are busy (another process, a second test worker, XLA's own threads) they can make one small
SVD hundreds of times slower. :func:`limit_blas_threads` caps the BLAS thread pools of the
running process (through ``threadpoolctl``, so it works after NumPy is loaded); importing
:mod:`continuation` calls it once.

``RODNET_BLAS_THREADS=N`` sets another cap; ``RODNET_BLAS_THREADS=default`` leaves the
libraries' own choice.
"""

from __future__ import annotations

import os

from threadpoolctl import threadpool_limits

from .errors import ProblemError

__all__ = ["limit_blas_threads"]

ENV = "RODNET_BLAS_THREADS"


def limit_blas_threads(setting: str | None = None) -> int | None:
    """Cap the BLAS thread pools at ``setting`` (default: ``$RODNET_BLAS_THREADS``, else 1).

    Returns the cap applied, or ``None`` for ``"default"`` (nothing changed). Raises
    :class:`continuation.errors.ProblemError` for a value that is neither a positive integer
    nor ``"default"``.
    """
    value = (os.environ.get(ENV, "1") if setting is None else str(setting)).strip()
    if value.lower() == "default":
        return None
    try:
        n = int(value)
    except ValueError:
        n = 0
    if n < 1:
        raise ProblemError(f"{ENV}={value!r}: give a positive number of threads or 'default'")
    threadpool_limits(limits=n, user_api="blas")
    return n
