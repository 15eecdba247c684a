"""Registered environments, imported only when made."""

from __future__ import annotations

import importlib

from ..errors import UnknownNameError
from .base import Environment

__all__ = ["register", "make", "registered"]

_ENVS: dict[str, str] = {}


def register(name: str, entry_point: str) -> None:
    _ENVS[name] = entry_point


def registered() -> list[str]:
    return sorted(_ENVS)


def make(name: str, **kwargs) -> Environment:
    if name not in _ENVS:
        raise UnknownNameError("environment", name, list(_ENVS))
    mod, cls = _ENVS[name].split(":")
    return getattr(importlib.import_module(mod), cls)(**kwargs)


register("household", "palop.envs.household:HouseholdEnv")
register("ai2thor", "palop.envs.ai2thor:AI2ThorEnv")
register("camera", "palop.envs.camera:CameraEnv")
