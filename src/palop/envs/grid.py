"""The grid world behind the Environment interface (``make("grid")``), with simulator powers."""

from __future__ import annotations

import re
from typing import Any

from ..errors import ConfigError
from .base import NAVIGATION
from .gridworld import OBJECT_ACTIONS, GridConfig, GridWorld
from .world import WorldEnv

__all__ = ["GridEnv"]


class GridEnv(WorldEnv):
    """A room of lamps, crates and vases (see :mod:`palop.envs.gridworld`); scenes ``grid_K``."""

    actions = NAVIGATION + ("Teleport", "Pass") + tuple(OBJECT_ACTIONS)
    object_actions = OBJECT_ACTIONS
    # the grid base domain's object actions (domains/grid.pddl) are the world's own, in snake case
    binding = {re.sub(r"(?<!^)(?=[A-Z])", "_", a).lower(): {"action": a} for a in OBJECT_ACTIONS}
    domain = "grid"
    # colours and shapes this plain are learned from a few crops: 20 a value keeps a run to a few hundred steps
    agent_settings = {"sufficient": 20}

    def __init__(self, scene: str = "grid_0", **settings: Any) -> None:
        super().__init__(scene, self.settings(GridConfig, settings, "grid"))

    def open_world(self, scene: str) -> GridWorld:
        return GridWorld(scene, self.config)

    @classmethod
    def scene_names(cls, split: str | None = None) -> list[str]:
        """Grid scenes have no splits: any ``grid_K`` is a layout; ``grid_0`` .. ``grid_9`` are listed."""
        return [f"grid_{k}" for k in range(10)]

    @classmethod
    def check_scene(cls, name: str) -> None:
        """Raise ConfigError for a name that is not ``grid_K``."""
        import re

        if not re.fullmatch(r"grid_\d{1,6}", name):
            raise ConfigError(f"unknown scene {name!r}: grid scenes are grid_K (K a number, e.g. grid_1)")
