"""palop's environments as Gymnasium environments: ``gymnasium.make("palop/Grid-v0")``.

Observations are dicts of the frame's ``rgb`` (uint8, H x W x 3), ``depth`` (float32 metres, H x W)
and ``instance`` (int32 object index a pixel, -1 for none). Actions are discrete: the navigation
moves, then each bound object action aimed at the centre of the frame; ``action_names`` lists them.
There is no reward (palop's agent plans for its own learning goal) and episodes never terminate;
``info`` carries the pose, the action's success and its error message.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from .base import NAVIGATION
from .registry import make

__all__ = ["PalopGymEnv", "register_gym_envs", "GYM_IDS"]

GYM_IDS = {"palop/Household-v0": "household", "palop/Grid-v0": "grid"}


class PalopGymEnv(gymnasium.Env):
    """A registered palop Environment behind Gymnasium's API."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self, env: str = "grid", scene: str | None = None, render_mode: str | None = None, **settings: Any
    ) -> None:
        kw = dict(settings)
        if scene is not None:
            kw["scene"] = scene
        self.env = make(env, **kw)
        self.render_mode = render_mode
        self.action_names = list(NAVIGATION) + sorted(b["action"] for b in self.env.binding.values())
        self.action_space = spaces.Discrete(len(self.action_names))
        cfg = getattr(self.env, "config", None)
        h, w = int(getattr(cfg, "height", 224)), int(getattr(cfg, "width", 224))
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (h, w, 3), np.uint8),
                "depth": spaces.Box(0.0, 100.0, (h, w), np.float32),  # metres; 0 where nothing was hit
                "instance": spaces.Box(-1, np.iinfo(np.int32).max, (h, w), np.int32),
            }
        )
        self._last: Any = None

    def _convert(self, o) -> dict[str, np.ndarray]:
        h, w = o.rgb.shape[:2]
        depth = (
            np.zeros((h, w), np.float32) if o.depth is None else np.nan_to_num(o.depth, posinf=0.0).astype(np.float32)
        )
        inst = np.full((h, w), -1, np.int32) if o.instance is None else o.instance.astype(np.int32)
        return {"rgb": np.ascontiguousarray(o.rgb, np.uint8), "depth": np.clip(depth, 0.0, 100.0), "instance": inst}

    def _info(self, o) -> dict[str, Any]:
        return {"pose": tuple(o.pose), "success": bool(o.success), "error": o.error, "action": o.action}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        o = self.env.reset(seed=int(self.np_random.integers(2**31 - 1)), scene=(options or {}).get("scene"))
        self._last = o
        return self._convert(o), self._info(o)

    def step(self, action):
        name = self.action_names[int(action)]
        a: dict[str, Any] = {"action": name}
        if name not in NAVIGATION:
            a.update({"x": 0.5, "y": 0.5})
        o = self.env.step(a)
        self._last = o
        return self._convert(o), 0.0, False, False, self._info(o)

    def render(self):
        return None if self._last is None else np.ascontiguousarray(self._last.rgb)

    def close(self) -> None:
        self.env.close()


def register_gym_envs() -> None:
    """Register palop's environments with Gymnasium (done by ``import palop.envs``)."""
    for gid, name in GYM_IDS.items():
        if gid not in gymnasium.registry:
            gymnasium.register(gid, entry_point="palop.envs.gym:PalopGymEnv", kwargs={"env": name})
