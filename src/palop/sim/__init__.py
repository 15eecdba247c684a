"""The embedded household simulator on MuJoCo (rendering offscreen through EGL or OSMesa)."""

from .catalog import PROPERTIES, ROOM_KINDS, TYPE_PROPERTIES, TYPES
from .scene import generate_scene, heldout_names, scene_names, scene_split

__all__ = [
    "PROPERTIES",
    "ROOM_KINDS",
    "TYPE_PROPERTIES",
    "TYPES",
    "generate_scene",
    "heldout_names",
    "scene_names",
    "scene_split",
]
