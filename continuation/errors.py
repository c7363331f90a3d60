"""The errors the engine raises for what its caller can fix.

Every one subclasses :class:`EngineError`, so a front end (``rodnet``'s command line)
reports them in one line and shows any other exception as the bug it is. Each also
subclasses the built-in exception code would expect (``ValueError`` for a bad value,
``KeyError`` for a missing name), so ``except ValueError`` keeps working.

- :class:`ProblemError`: a problem, parameter or option that cannot be used.
- :class:`StatusError`: a value that is not a branch status.
- :class:`LabelError`: a special-point label or a parameter/measure name a branch does not have.
- :class:`StoreError`: a branch file or branch that cannot be read or written.
- :class:`ContinuationError`: a continuation that cannot start or go on (the start
  does not converge, a checkpoint that does not fit).

This module imports nothing, so that every module of the engine can raise these.
"""

from __future__ import annotations

__all__ = ["EngineError", "ProblemError", "StatusError", "LabelError", "StoreError", "ContinuationError"]


class EngineError(Exception):
    """An error of input: the message names the thing at fault and what would be valid."""


class ProblemError(EngineError, ValueError):
    """A problem, parameter or option that cannot be used, with the reason."""


class StatusError(EngineError, ValueError):
    """A value that is not a branch status (``running``, ``complete``, ``failed: <reason>``)."""


class LabelError(EngineError, KeyError):
    """A special-point label, parameter or measure that a branch does not have."""

    def __str__(self) -> str:  # the message itself, not the repr KeyError would show
        return str(self.args[0]) if self.args else ""


class StoreError(EngineError):
    """A branch file or branch that cannot be read or written, with the reason."""


class ContinuationError(EngineError, RuntimeError):
    """A continuation that cannot start (e.g. the start point does not converge) or go on."""
