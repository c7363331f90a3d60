"""The scene registry under the name older code imports it by: the same objects as
:mod:`rodnet.scenes.registry` (``SCENES``, :func:`build_scene`, :func:`scene_from_description`)."""

from rodnet.scenes.registry import SCENES, SceneError, build_scene, scene_from_description

__all__ = ["SCENES", "build_scene", "scene_from_description", "SceneError"]
