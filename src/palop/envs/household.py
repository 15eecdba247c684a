"""The embedded simulator behind the Environment interface."""

from __future__ import annotations

from ..errors import ConfigError
from ..sim.house import NAV_ACTIONS, OBJECT_ACTIONS, Frame, HouseSim, SimConfig
from .base import Action, Environment, Observation, parse_action
from .bindings import HOUSEHOLD_BINDING

__all__ = ["HouseholdEnv"]


class HouseholdEnv(Environment):
    """The embedded MuJoCo household behind the Environment interface, with simulator powers."""

    actions = tuple(NAV_ACTIONS) + tuple(OBJECT_ACTIONS)
    binding = HOUSEHOLD_BINDING
    domain = "household"

    def __init__(self, scene: str = "kitchen_25", **settings) -> None:
        self.config = SimConfig(**settings)
        self.scene = scene
        self.sim: HouseSim | None = None
        self._frame: Frame | None = None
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
        return Observation(
            f.rgb,
            f.depth,
            f.instance,
            f.K,
            f.cam_to_world,
            (float(self.sim.pose[0]), float(self.sim.pose[1]), float(self.sim.pose[2]), float(self.sim.pose[3])),
            action,
            ok,
            err,
            self._step,
            [o.id for o in self.sim.objects],
            [o.type for o in self.sim.objects],
        )

    def step(self, action: Action | str) -> Observation:
        if self.sim is None:
            raise ConfigError("call reset() before step()")
        name, a = parse_action(action, self.actions, OBJECT_ACTIONS)
        ok, err = self.sim.act(name, self._frame, **a)
        self._step += 1
        return self._observe(name, ok, err)

    def ground_truth(self) -> list[dict]:
        """Objects' metadata (ground-truth collection and tests only; the agent never reads it)."""
        assert self.sim is not None
        return self.sim.metadata(self._frame)

    # --- simulator powers (SimulatorEnv) -------------------------------------------------------
    def get_state(self) -> dict:
        """The world's state (the agent's pose, every object's property values), JSON-able."""
        assert self.sim is not None
        return {"pose": [float(v) for v in self.sim.pose], "props": {o.id: dict(o.props) for o in self.sim.objects}}

    def set_state(self, state: dict) -> Observation:
        """Put the world back in a state from :meth:`get_state` (after ``reset``); returns the view."""
        assert self.sim is not None
        for oid, props in state["props"].items():
            self.set_properties(oid, props)
        self.sim.pose[:] = state["pose"]
        return self._observe("Restore", True, "")

    @property
    def camera_height(self) -> float:
        return self.config.cameraHeight

    def object_properties(self, index: int) -> tuple[str, dict[str, bool]]:
        """Type and property values of instance ``index`` (the label audit)."""
        assert self.sim is not None
        o = self.sim.objects[index]
        return o.type, dict(o.props)

    def set_properties(self, object_id: str, props: dict[str, bool]) -> None:
        """Set an object's property values directly."""
        assert self.sim is not None
        if object_id not in self.sim.by_id:
            raise ConfigError(f"no object {object_id!r} in scene {self.scene}")
        self.sim.set_properties(self.sim.by_id[object_id], props)

    def is_free(self, x: float, y: float) -> bool:
        assert self.sim is not None
        return self.sim.free(x, y)

    def bounds(self) -> tuple[float, float, float, float]:
        assert self.sim is not None
        w, d = self.sim.spec.size
        return -w / 2, -d / 2, w / 2, d / 2

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None
