"""Errors of input: the one family that the command line reports in one line.

:class:`RodnetError` is raised for what a person can fix by changing the input: an
ill-posed or malformed network, a scene option that cannot be used, a file that is not
a rodnet file, a command-line value out of range. ``rodnet`` (:func:`rodnet.cli.main`)
prints such an error as ``rodnet <command>: error: <message>`` and exits with status 2;
every other exception is a bug in rodnet and is shown with its traceback.

The subclasses that describe a bad value also subclass :class:`ValueError` (and
:class:`MissingFileError` :class:`FileNotFoundError`), so code that catches the built-in
exception keeps working. The engine (:mod:`continuation`, which knows nothing of rodnet)
has its own errors of input, :class:`continuation.problem.ProblemError`,
:class:`continuation.store.StoreError` and :class:`continuation.trace.ContinuationError`;
:data:`INPUT_ERRORS` is the family with them, the tuple the command line catches.
"""

from __future__ import annotations

from continuation import ContinuationError, ProblemError
from continuation.store import StoreError

__all__ = [
    "RodnetError",
    "NetworkError",
    "SceneError",
    "StabilityError",
    "MissingFileError",
    "INPUT_ERRORS",
]


class RodnetError(Exception):
    """An error of input: the message names the thing at fault and what would be valid."""


class NetworkError(RodnetError, ValueError):
    """An ill-posed or malformed network, with the node or strip named."""


class SceneError(RodnetError, ValueError):
    """An unknown scene or a scene option that cannot be used."""


class StabilityError(RodnetError, ValueError):
    """A network the stability test cannot handle (a node kind without a rule, an applied moment)."""


class MissingFileError(RodnetError, FileNotFoundError):
    """An input file that does not exist."""


INPUT_ERRORS: tuple[type[Exception], ...] = (RodnetError, ProblemError, StoreError, ContinuationError)
"""Every error of input, rodnet's and the engine's: what the command line reports in one line."""
