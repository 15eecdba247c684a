"""The plumbing palop's own simulated worlds share (the MuJoCo household and the grid): reset and
step over a world object, observations from its frames, and the simulator powers (SimulatorEnv).

A world has ``reset(seed)``, ``render() -> frame`` (rgb, depth, instance, K, cam_to_world), ``act(name,
frame, **args) -> (ok, error)``, ``pose`` (x, y, yaw, horizon), ``objects`` (each with ``id``, ``type``,
``props``), ``by_id``, ``size`` (width, depth in metres), ``free(x, y)``, ``metadata(frame)`` and
``set_properties(index, props)``; a subclass says how its world is made (:meth:`WorldEnv.open_world`).
"""

from __future__ import annotations

from abc import abstractmethod
from typing import Any

from ..errors import ConfigError
from .base import Action, Environment, Observation, parse_action

__all__ = ["WorldEnv"]


class WorldEnv(Environment):
    """An Environment over one of palop's simulated worlds, with simulator powers."""

    object_actions: Any = ()  # the world's object actions (the rest of ``actions`` moves the agent)

    def __init__(self, scene: str, config: Any) -> None:
        self.config = config
        self.scene = scene
        self.world: Any = None
        self._frame: Any = None
        self._step = 0

    @staticmethod
    def settings(cls: type, settings: dict[str, Any], env: str) -> Any:
        """The world's settings dataclass from ``--env-option`` / ``env.settings``, checked: an unknown
        name or a bad value is one ConfigError naming it and the names there are."""
        try:
            config = cls(**settings)
        except TypeError as e:
            names = ", ".join(f for f in cls.__dataclass_fields__)  # type: ignore[attr-defined]
            raise ConfigError(f"{env} environment: {e} (settings: {names})") from None
        config.validate()
        return config

    @abstractmethod
    def open_world(self, scene: str) -> Any:
        """The world of ``scene`` (built once a scene; ``reset`` reuses it)."""

    def _world(self) -> Any:
        if self.world is None:
            raise ConfigError("call reset() before step()")
        return self.world

    def reset(self, seed: int = 0, scene: str | None = None) -> Observation:
        if scene is not None and scene != self.scene:
            self.close()
            self.scene = scene
        if self.world is None:
            self.world = self.open_world(self.scene)
        self.world.reset(seed)
        self._step = 0
        return self._observe("Reset", True, "")

    def _observe(self, action: str, ok: bool, err: str) -> Observation:
        w = self._world()
        f = w.render()
        self._frame = f
        return Observation(
            f.rgb,
            f.depth,
            f.instance,
            f.K,
            f.cam_to_world,
            (float(w.pose[0]), float(w.pose[1]), float(w.pose[2]), float(w.pose[3])),
            action,
            ok,
            err,
            self._step,
            [o.id for o in w.objects],
            [o.type for o in w.objects],
        )

    def step(self, action: Action | str) -> Observation:
        w = self._world()
        name, a = parse_action(action, self.actions, self.object_actions)
        ok, err = w.act(name, self._frame, **a)
        self._step += 1
        return self._observe(name, ok, err)

    def ground_truth(self) -> list[dict]:
        """Objects' metadata (ground-truth collection and tests only; the agent never reads it)."""
        return self._world().metadata(self._frame)

    # --- simulator powers (SimulatorEnv) -------------------------------------------------------
    def get_state(self) -> dict:
        """The world's state (the agent's pose, every object's property values), JSON-able."""
        w = self._world()
        return {"pose": [float(v) for v in w.pose], "props": {o.id: dict(o.props) for o in w.objects}}

    def set_state(self, state: dict) -> Observation:
        """Put the world back in a state from :meth:`get_state` (after ``reset``); returns the view."""
        for oid, props in state["props"].items():
            self.set_properties(oid, props)
        self._world().pose[:] = state["pose"]
        return self._observe("Restore", True, "")

    @property
    def camera_height(self) -> float:
        return float(self.config.cameraHeight)

    def object_properties(self, index: int) -> tuple[str, dict[str, bool]]:
        """Type and property values of instance ``index`` (the label audit)."""
        o = self._world().objects[index]
        return o.type, dict(o.props)

    def set_properties(self, object_id: str, props: dict[str, bool]) -> None:
        """Set an object's property values directly (ground truth and tests, not the agent)."""
        w = self._world()
        if object_id not in w.by_id:
            raise ConfigError(f"no object {object_id!r} in scene {self.scene}")
        w.set_properties(w.by_id[object_id], props)

    def is_free(self, x: float, y: float) -> bool:
        return bool(self._world().free(x, y))

    def bounds(self) -> tuple[float, float, float, float]:
        w, d = self._world().size
        return -w / 2, -d / 2, w / 2, d / 2

    def close(self) -> None:
        if self.world is not None and hasattr(self.world, "close"):
            self.world.close()
        self.world = None
