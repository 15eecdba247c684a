"""The grid world behind the Environment interface (``make("grid")``), with simulator powers."""

from __future__ import annotations

from typing import Any

from ..errors import ConfigError
from .base import NAVIGATION, Action, Environment, Observation, parse_action
from .gridworld import OBJECT_ACTIONS, GridConfig, GridFrame, GridWorld

__all__ = ["GridEnv"]


class GridEnv(Environment):
    """A room of lamps, crates and vases (see :mod:`palop.envs.gridworld`); scenes ``grid_K``."""

    actions = NAVIGATION + ("Teleport", "Pass") + tuple(OBJECT_ACTIONS)
    # the grid base domain's object actions (domains/grid.pddl) -> the world's own
    binding = {
        "switch_on": {"action": "SwitchOn"},
        "switch_off": {"action": "SwitchOff"},
        "unlatch": {"action": "Unlatch"},
        "latch": {"action": "Latch"},
        "paint": {"action": "Paint"},
        "scrub": {"action": "Scrub"},
    }
    domain = "grid"
    # colours and shapes this plain are learned from a few crops: 20 a value keeps a run to a few hundred steps
    agent_settings = {"sufficient": 20}

    def __init__(self, scene: str = "grid_0", **settings: Any) -> None:
        try:
            self.config = GridConfig(**settings)
        except TypeError as e:
            raise ConfigError(f"grid environment: {e} (settings: {', '.join(GridConfig.__dataclass_fields__)})") from e
        self.config.validate()
        self.scene = scene
        self.world: GridWorld | None = None
        self._frame: GridFrame | None = None
        self._step = 0

    def reset(self, seed: int = 0, scene: str | None = None) -> Observation:
        if scene is not None and scene != self.scene:
            self.world = None
            self.scene = scene
        if self.world is None:
            self.world = GridWorld(self.scene, self.config)
        self.world.reset(seed)
        self._step = 0
        return self._observe("Reset", True, "")

    def _observe(self, action: str, ok: bool, err: str) -> Observation:
        assert self.world is not None
        f = self.world.render()
        self._frame = f
        objs = self.world.objects
        return Observation(
            f.rgb,
            f.depth,
            f.instance,
            f.K,
            f.cam_to_world,
            (
                float(self.world.pose[0]),
                float(self.world.pose[1]),
                float(self.world.pose[2]),
                float(self.world.pose[3]),
            ),
            action,
            ok,
            err,
            self._step,
            [o.id for o in objs],
            [o.type for o in objs],
        )

    def step(self, action: Action | str) -> Observation:
        if self.world is None:
            raise ConfigError("call reset() before step()")
        name, a = parse_action(action, self.actions, OBJECT_ACTIONS)
        ok, err = self.world.act(name, self._frame, **a)
        self._step += 1
        return self._observe(name, ok, err)

    def ground_truth(self) -> list[dict]:
        """Objects' metadata (ground-truth collection and tests only; the agent never reads it)."""
        assert self.world is not None
        return self.world.metadata(self._frame)

    # --- simulator powers (SimulatorEnv) -------------------------------------------------------
    def get_state(self) -> dict:
        """The world's state (the agent's pose, every object's property values), JSON-able."""
        assert self.world is not None
        return {"pose": [float(v) for v in self.world.pose], "props": {o.id: dict(o.props) for o in self.world.objects}}

    def set_state(self, state: dict) -> Observation:
        """Put the world back in a state from :meth:`get_state` (after ``reset``); returns the view."""
        assert self.world is not None
        for oid, props in state["props"].items():
            self.set_properties(oid, props)
        self.world.pose[:] = state["pose"]
        return self._observe("Restore", True, "")

    @property
    def camera_height(self) -> float:
        return self.config.cameraHeight

    def object_properties(self, index: int) -> tuple[str, dict[str, bool]]:
        assert self.world is not None
        o = self.world.objects[index]
        return o.type, dict(o.props)

    def set_properties(self, object_id: str, props: dict[str, bool]) -> None:
        assert self.world is not None
        i = self.world.by_id.get(object_id)
        if i is None:
            raise ConfigError(f"no object {object_id!r} in scene {self.scene}")
        o = self.world.objects[i]
        for k, v in props.items():
            if k not in o.props:
                raise ConfigError(f"{object_id} ({o.type}) has no property {k!r}")
            o.props[k] = bool(v)

    def is_free(self, x: float, y: float) -> bool:
        assert self.world is not None
        return self.world.free(x, y)

    def bounds(self) -> tuple[float, float, float, float]:
        assert self.world is not None
        w, d = self.world.layout.size
        return -w / 2, -d / 2, w / 2, d / 2

    def close(self) -> None:
        self.world = None
