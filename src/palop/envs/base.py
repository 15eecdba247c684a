"""The Environment interface that the agent, the simulator and the adapters share."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Observation", "Environment", "Action"]

Action = dict[str, Any]


@dataclass
class Observation:
    """What the agent senses after an action. Ground truth is not here: see ``Environment.ground_truth``."""

    rgb: np.ndarray
    depth: np.ndarray | None
    instance: np.ndarray | None
    K: np.ndarray
    cam_to_world: np.ndarray
    pose: tuple[float, float, float, float]  # x, y, yaw (deg), horizon (deg)
    action: str
    success: bool
    error: str = ""
    step: int = 0
    instance_ids: list[str] = field(default_factory=list)  # instance index -> object id
    # instance index -> object type: the segmentation's class labels, which only the ground-truth
    # detector (the paper's GTD variant) reads
    instance_types: list[str] = field(default_factory=list)


class Environment(ABC):
    """``reset(seed, scene) -> Observation``; ``step(action) -> Observation``.

    A failed action is an observation with ``success=False`` and an ``error``; a malformed action
    (unknown name, missing argument) raises :class:`palop.errors.ConfigError`.
    """

    actions: tuple[str, ...] = ()

    @abstractmethod
    def reset(self, seed: int = 0, scene: str | None = None) -> Observation: ...

    @abstractmethod
    def step(self, action: Action | str) -> Observation: ...

    @abstractmethod
    def ground_truth(self) -> list[dict]:
        """Objects' metadata for ground-truth collection and tests only; the agent never reads it."""

    def close(self) -> None:
        """Release the renderer; safe to call twice."""
