"""The embedded simulator behind the Environment interface."""

from __future__ import annotations

from ..sim.house import NAV_ACTIONS, OBJECT_ACTIONS, HouseSim, SimConfig
from .bindings import HOUSEHOLD_BINDING
from .world import WorldEnv

__all__ = ["HouseholdEnv"]


class HouseholdEnv(WorldEnv):
    """The embedded MuJoCo household behind the Environment interface, with simulator powers."""

    actions = tuple(NAV_ACTIONS) + tuple(OBJECT_ACTIONS)
    object_actions = OBJECT_ACTIONS
    binding = HOUSEHOLD_BINDING
    domain = "household"

    def __init__(self, scene: str = "kitchen_25", **settings) -> None:
        super().__init__(scene, self.settings(SimConfig, settings, "household"))

    def open_world(self, scene: str) -> HouseSim:
        return HouseSim(scene, self.config)

    @property
    def sim(self) -> HouseSim | None:
        """The MuJoCo world of the current scene (None before ``reset``)."""
        return self.world

    @classmethod
    def scene_names(cls, split: str | None = None) -> list[str]:
        """The scenes of a split (train, val, test, heldout) or all 120 of the paper's split;
        ``development`` is val and test together (indices 20-29, 40 scenes: where methods are chosen
        now that the held-out layouts 30-34 are the test)."""
        from ..sim import heldout_names, scene_names, scene_split

        if split == "heldout":
            return heldout_names(5)
        if split == "development":
            return [n for n in scene_names() if scene_split(n) in ("val", "test")]
        return [n for n in scene_names() if split is None or scene_split(n) == split]

    @classmethod
    def check_scene(cls, name: str) -> None:
        """Raise ConfigError (with "did you mean") for a name that is no scene."""
        from ..sim import scene_split

        scene_split(name)
