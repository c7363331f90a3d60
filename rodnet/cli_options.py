"""Argument types and the scene options shared by the ``rodnet`` commands (:mod:`rodnet.cli`,
:mod:`rodnet.cli_sweep`).

Values are as typed on the command line (degrees for angles); a value that cannot be used
raises ``argparse.ArgumentTypeError`` (argparse reports it) or :class:`CliError` (the command
reports it in one line).
"""

from __future__ import annotations

import argparse
import math

from rodnet.errors import RodnetError
from rodnet.scenes.from_file import read_network_file

__all__ = ["CliError", "finite", "positive", "value_list", "positive_int", "add_scene_options", "scene_kwargs",
           "check_rigidity_options"]


class CliError(RodnetError):
    """An error to report in one line."""


def finite(text: str) -> float:
    """An argparse type: a finite float."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def positive(text: str) -> float:
    """An argparse type: a finite float > 0."""
    v = finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return v


def value_list(text: str) -> list[float]:
    """An argparse type: a comma-separated, non-empty list of finite floats."""
    values = [finite(t) for t in text.split(",") if t.strip()]
    if not values:
        raise argparse.ArgumentTypeError(f"{text!r} holds no values (give e.g. 60,90,120)")
    return values


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return v


def add_scene_options(p, *, cells: bool = True):
    """Add the options that build a scene (material, shooting, ``--n``, and ``--cells`` unless
    ``cells`` is false: a command that finds the states itself) to the parser ``p``."""
    p.add_argument("--w-over-t", type=positive, default=None, help="aspect ratio w/t of the strips' cross section")
    p.add_argument("--a", type=positive, default=None, help="rigidity ratio EI1/GJ (with --b, instead of --w-over-t)")
    p.add_argument("--b", type=positive, default=None, help="rigidity ratio EI2/GJ")
    p.add_argument("--segments", type=positive_int, default=None, help="shooting segments per strip")
    p.add_argument("--steps", type=positive_int, default=None, help="Runge-Kutta steps per segment")
    p.add_argument("--n", type=positive_int, default=None, help="ring: number of bigon cells (default 6); hinged-arm: number of cells N_b (default 3)")
    if not cells:
        return
    p.add_argument("--cells", default=None,
                   help="ring: the state, a pattern of I, O, S (e.g. IIIIIO), three-loop or IIIIIO_1, IIIIIO_2 (default all I)")


def scene_kwargs(args) -> dict:
    """The keyword options of :func:`rodnet.scenes.build_scene` from parsed ``args``, checked
    against the scene (``--ends`` only for the column, ``--n``/``--cells`` for the ring and the
    hinged arm, ``--file`` for the network); :class:`CliError` for a combination that cannot be used."""
    kw = {"w_over_t": args.w_over_t, "a": args.a, "b": args.b, "segments": args.segments, "steps": args.steps}
    if getattr(args, "ends", None) is not None:
        if args.scene != "column":
            raise CliError("--ends is an option of the column scene")
        kw["ends"] = args.ends
    if getattr(args, "file", None) is not None and getattr(args, "scene", None) != "network":
        raise CliError("--file is an option of the network scene")
    if getattr(args, "scene", None) == "ring":
        kw["n"] = args.n if args.n is not None else 6
        kw["cells"] = args.cells if args.cells is not None else "I" * kw["n"]
    elif getattr(args, "scene", None) == "hinged-arm" and args.cells is None:
        kw["n"] = args.n if args.n is not None else 3
    elif getattr(args, "n", None) is not None or getattr(args, "cells", None) is not None:
        raise CliError(f"--n and --cells are options of the ring scene (and --n of hinged-arm), not of {args.scene}")
    if getattr(args, "scene", None) == "network":
        if args.file is None:
            raise CliError("the network scene needs --file NET.json (or .toml): nodes, strips, ends, materials")
        if args.w_over_t is not None or args.a is not None:
            raise CliError("the network scene takes its materials from --file, not --w-over-t/--a/--b")
        kw = {"description": read_network_file(args.file), "segments": args.segments, "steps": args.steps}
    check_rigidity_options(args)
    return kw


def check_rigidity_options(args) -> None:
    """:class:`CliError` unless the rigidities are given as ``--w-over-t`` or as the pair
    ``--a``/``--b`` (or not at all), never both ways."""
    if (args.a is None) != (args.b is None):
        raise CliError("give both --a and --b, or neither")
    if args.a is not None and args.w_over_t is not None:
        raise CliError("give either --w-over-t or --a/--b, not both")
