"""Errors of input: the one family that the command line reports in one line.

:class:`RodnetError` is raised for what a person can fix by changing the input: an
ill-posed or malformed network, a scene option that cannot be used, a file that is not
a rodnet file, a command-line value out of range. ``rodnet`` (:func:`rodnet.cli.main`)
prints such an error as ``rodnet <command>: error: <message>`` and exits with status 2;
every other exception is a bug in rodnet and is shown with its traceback.

The subclasses that describe a bad value also subclass :class:`ValueError` (and
:class:`MissingFileError` :class:`FileNotFoundError`), so code that catches the built-in
exception keeps working. The engine (:mod:`continuation`, which knows nothing of rodnet)
has its own family of errors of input, :class:`continuation.errors.EngineError`
(:class:`~continuation.errors.ProblemError`, :class:`~continuation.errors.StoreError`,
:class:`~continuation.errors.ContinuationError`, ...), which the command line reports in the
same way. This module imports nothing, so that every
module of rodnet, the light ones included, can raise these.
"""

from __future__ import annotations

__all__ = [
    "RodnetError",
    "NetworkError",
    "SceneError",
    "StabilityError",
    "MissingFileError",
    "ParameterError",
    "ParameterTypeError",
    "MissingParameterError",
    "MaterialError",
    "OptionError",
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


class ParameterError(RodnetError, ValueError):
    """A parameter expression or value that cannot be used (a non-finite number, a bad name)."""


class ParameterTypeError(ParameterError, TypeError):
    """A value of a type that is no parameter expression (a boolean, a list)."""


class MissingParameterError(RodnetError, KeyError):
    """A parameter that an expression reads but the parameter values do not give."""

    def __str__(self) -> str:  # the message itself, not the repr KeyError would show
        return str(self.args[0]) if self.args else ""


class MaterialError(RodnetError, ValueError):
    """A material that cannot be used (``w/t <= 0``, a rigidity ratio that is not finite)."""


class OptionError(RodnetError, ValueError):
    """An option of a function that cannot be used, with what would be valid."""
