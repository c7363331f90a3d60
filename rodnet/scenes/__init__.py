"""Scene builders, each returning a :class:`rodnet.scenes.scene.Scene`, and the one registry of them.

``SCENES`` maps a scene name to its builder; :func:`build_scene` builds one by name from
keyword options (cached per process), :func:`scene_from_description` (also
``from_description``) rebuilds one from ``Problem.description``, the JSON stored with each
branch (:mod:`rodnet.scenes.registry`).
"""

from __future__ import annotations

from rodnet.errors import SceneError
from rodnet.scenes.bigon import bigon
from rodnet.scenes.column import column
from rodnet.scenes.registry import SCENES, build_scene, from_description, scene_from_description
from rodnet.scenes.scene import Scene

__all__ = ["Scene", "bigon", "column", "SCENES", "build_scene", "scene_from_description", "from_description",
           "SceneError"]
