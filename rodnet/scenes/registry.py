"""The scene registry: scenes by name, built from command-line options or from a stored description.

A branch file stores, with each branch, the JSON description of the problem
(``{"scene": "bigon", "w_over_t": 2.0, "segments": 4, ...}``); the scene is
rebuilt from it to render, resume or continue a locus, so a file is
self-contained.
"""

from __future__ import annotations

import inspect
import json
from collections.abc import Mapping
from typing import Any

from rodnet.errors import SceneError
from rodnet.scenes.bigon import bigon
from rodnet.scenes.chain import chain
from rodnet.scenes.column import column
from rodnet.scenes.from_file import network_scene
from rodnet.scenes.hinged_arm import hinged_arm
from rodnet.scenes.ring import ring
from rodnet.scenes.ring_states import ring_state

__all__ = ["SCENES", "build_scene", "scene_from_description", "from_description", "SceneError"]


def _ring(cells=None, **options):
    """The ring; with ``cells``, the ring whose start is that named state."""
    if cells is None:
        return ring(**options)
    return ring_state(cells=cells, **options)


SCENES = {"bigon": bigon, "chain": chain, "column": column, "ring": _ring, "hinged-arm": hinged_arm,
          "network": network_scene}


_BUILT: dict = {}


def build_scene(name: str, **options: Any):
    """Build the scene ``name`` with keyword ``options`` (``None`` values dropped).

    Scenes are cached per process by name and options: a scene's compiled
    kernels live on its problem, so asking again for the same scene (another
    command in a notebook, a locus after a trace) reuses them.
    """
    if name not in SCENES:
        raise SceneError(f"unknown scene {name!r}; available scenes: {', '.join(sorted(SCENES))}")
    options = {k: v for k, v in options.items() if v is not None}
    _check_options(name, options)
    scene = SCENES[name](**options)  # cheap: nothing is compiled until a kernel runs
    # identical descriptions are the same scene, however the options were spelled (a ring's
    # named state only changes its start, so it is part of the key)
    key = json.dumps([scene.problem.description, options.get("cells")], sort_keys=True)
    return _BUILT.setdefault(key, scene)


def _check_options(name: str, options: Mapping[str, Any]) -> None:
    """:class:`SceneError` unless the builder of scene ``name`` takes these keyword options.

    Checked against the builder's signature before it runs, so that a ``TypeError`` raised
    inside a builder is shown as the bug it is. The ring's named state (``cells``,
    :func:`rodnet.scenes.ring_states.ring_state`) takes the ring's options and ``cells``.
    """
    builder = ring if name == "ring" else SCENES[name]  # the ring's entry dispatches on cells
    rest = {k: v for k, v in options.items() if not (name == "ring" and k == "cells")}
    try:
        inspect.signature(builder).bind(**rest)
    except TypeError as error:
        raise SceneError(f"scene {name!r} does not take these options: {error}") from None


def scene_from_description(description: Mapping[str, Any]):
    """Rebuild the scene that produced a branch from its stored description
    (``Problem.description``: ``{"scene": name, **builder options}``, or a locus's
    ``{"locus": ..., "base": description}``)."""
    desc = dict(description)
    if "locus" in desc:
        desc = dict(desc["base"])
    name = desc.pop("scene", None)
    if name is None:
        raise SceneError("the branch's problem description names no scene; it was not made by rodnet")
    return build_scene(name, **desc)


from_description = scene_from_description
"""The name :mod:`rodnet.scenes` has always given :func:`scene_from_description`."""
