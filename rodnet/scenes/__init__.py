"""Scene builders: each returns a :class:`rodnet.scenes.scene.Scene`.

``SCENES`` maps a scene name to its builder; :func:`from_description` rebuilds a
scene from ``Problem.description`` (the JSON stored with each branch).
"""

from __future__ import annotations

from collections.abc import Mapping

from rodnet.errors import SceneError
from rodnet.scenes.bigon import bigon
from rodnet.scenes.column import column
from rodnet.scenes.scene import Scene

__all__ = ["Scene", "bigon", "column", "SCENES", "from_description"]

SCENES = {"bigon": bigon, "column": column}


def from_description(description: Mapping) -> Scene:
    """The scene described by ``description`` (``{"scene": name, **builder settings}``)."""
    settings = dict(description)
    name = settings.pop("scene", None)
    if name not in SCENES:
        raise SceneError(f"unknown scene {name!r}; known: {', '.join(sorted(SCENES))}")
    return SCENES[name](**settings)
