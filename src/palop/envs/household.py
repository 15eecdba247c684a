"""The embedded simulator behind the Environment interface."""

from __future__ import annotations

from ..errors import ConfigError
from ..sim.house import NAV_ACTIONS, OBJECT_ACTIONS, HouseSim, SimConfig
from .base import Action, Environment, Observation

__all__ = ["HouseholdEnv"]


class HouseholdEnv(Environment):
    actions = tuple(NAV_ACTIONS) + tuple(OBJECT_ACTIONS)

    def __init__(self, scene: str = "kitchen_25", **settings) -> None:
        self.config = SimConfig(**settings)
        self.scene = scene
        self.sim: HouseSim | None = None
        self._frame = None
        self._step = 0

    def reset(self, seed: int = 0, scene: str | None = None) -> Observation:
        if scene is not None and scene != self.scene:
            self.close()
            self.scene = scene
        if self.sim is None:
            self.sim = HouseSim(self.scene, self.config)
        self.sim.reset(seed)
        self._step = 0
        return self._observe("Reset", True, "")

    def _observe(self, action: str, ok: bool, err: str) -> Observation:
        assert self.sim is not None
        f = self.sim.render()
        self._frame = f
        return Observation(f.rgb, f.depth, f.instance, f.K, f.cam_to_world, tuple(float(x) for x in self.sim.pose),
                           action, ok, err, self._step, [o.id for o in self.sim.objects],
                           [o.type for o in self.sim.objects])

    def step(self, action: Action | str) -> Observation:
        if self.sim is None:
            raise ConfigError("call reset() before step()")
        a = {"action": action} if isinstance(action, str) else dict(action)
        name = a.pop("action", None)
        if name not in self.actions:
            raise ConfigError(f"unknown action {name!r}; actions: {', '.join(self.actions)}")
        if name in OBJECT_ACTIONS and "objectId" not in a and not ("x" in a and "y" in a):
            raise ConfigError(f"{name} needs an objectId or screen coordinates x and y")
        ok, err = self.sim.act(name, self._frame, **a)
        self._step += 1
        return self._observe(name, ok, err)

    def ground_truth(self) -> list[dict]:
        assert self.sim is not None
        return self.sim.metadata(self._frame)

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None
