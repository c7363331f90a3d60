"""Scenes by name: build one from command-line options or from a stored description.

A branch file stores, with each branch, the JSON description of the problem
(``{"scene": "bigon", "w_over_t": 2.0, "segments": 4, ...}``); the scene is
rebuilt from it to render, resume or continue a locus, so a file is
self-contained.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

__all__ = ["SCENES", "build_scene", "scene_from_description", "SceneError"]


class SceneError(ValueError):
    """An unknown scene or a scene option that cannot be used."""


def _bigon(**options):
    from rodnet.scenes.bigon import bigon

    return bigon(**options)


def _ring(cells=None, **options):
    """The ring; with ``cells``, the ring whose start is that named state."""
    if cells is None:
        from rodnet.scenes.ring import ring

        return ring(**options)
    from rodnet.scenes.ring_states import ring_state

    return ring_state(cells=cells, **options)


def _column(**options):
    from rodnet.scenes.column import column

    return column(**options)


def _hinged_arm(**options):
    from rodnet.scenes.hinged_arm import hinged_arm

    return hinged_arm(**options)


def _network(**options):
    from rodnet.scenes.from_file import network_scene

    return network_scene(**options)


def _chain(**options):
    from rodnet.scenes.chain import chain

    return chain(**options)


SCENES = {"bigon": _bigon, "chain": _chain, "column": _column, "ring": _ring, "hinged-arm": _hinged_arm,
          "network": _network}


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
    try:
        scene = SCENES[name](**options)  # cheap: nothing is compiled until a kernel runs
    except TypeError as error:
        raise SceneError(f"scene {name!r} does not take these options: {error}") from None
    # identical descriptions are the same scene, however the options were spelled (a ring's
    # named state only changes its start, so it is part of the key)
    key = json.dumps([scene.problem.description, options.get("cells")], sort_keys=True)
    return _BUILT.setdefault(key, scene)


def scene_from_description(description: Mapping[str, Any]):
    """Rebuild the scene that produced a branch from its stored description."""
    desc = dict(description)
    if "locus" in desc:
        desc = dict(desc["base"])
    name = desc.pop("scene", None)
    if name is None:
        raise SceneError("the branch's problem description names no scene; it was not made by rodnet")
    return build_scene(name, **desc)
