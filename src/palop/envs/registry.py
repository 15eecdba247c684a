"""Registered environments, imported only when made (``palop envs`` lists them)."""

from __future__ import annotations

from typing import Any

from ..registry import Registry
from .base import Environment

__all__ = ["ENVIRONMENTS", "register", "make", "registered"]

ENVIRONMENTS: Registry[Environment] = Registry("environment", "--env")


def register(name: str, entry_point: Any, doc: str = "", replace: bool = False, extra: str | None = None) -> None:
    """Register an Environment class (or factory) as ``name``: ``"module:Class"`` or the object."""
    ENVIRONMENTS.register(name, entry_point, doc, replace=replace, extra=extra)


def registered() -> list[str]:
    """The registered environment names."""
    return ENVIRONMENTS.names()


def make(name: str, **kwargs: Any) -> Environment:
    """Build the environment ``name`` with its settings (an unknown name gets "did you mean")."""
    return ENVIRONMENTS.make(name, **kwargs)


register(
    "household",
    "palop.envs.household:HouseholdEnv",
    "the embedded MuJoCo household (120 scenes; needs the 'sim' extra)",
    extra="sim",
)
register("grid", "palop.envs.grid:GridEnv", "a room of lamps, crates and vases drawn with numpy (scenes grid_K)")
register(
    "ai2thor",
    "palop.envs.ai2thor:AI2ThorEnv",
    "AI2-THOR's Controller (needs the 'ai2thor' extra and a display or GPU)",
    extra="ai2thor",
)
register(
    "camera",
    "palop.envs.camera:CameraEnv",
    "a camera moved by a person who answers the agent's requests",
    extra="camera",
)
