"""The Environment interface that the agent, the simulator and the adapters share."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..sim.motion import NAVIGATION

__all__ = ["Observation", "Environment", "Action", "Binding", "SimulatorEnv", "NAVIGATION", "parse_action"]

Action = dict[str, Any]
# base-domain action name -> the low-level action that carries it out on an object in view; the
# agent adds the object's screen point ("x", "y" in [0, 1]) and sends it as it is
Binding = Mapping[str, Action]


def parse_action(action: Action | str, known: tuple[str, ...], on_objects: Any) -> tuple[str, dict[str, Any]]:
    """(name, arguments) of an action given as a name or a dict; raises ConfigError when malformed.

    An unknown name, or an action on objects (``name in on_objects``) without an objectId or screen
    coordinates x and y, is malformed: the caller's mistake, not an outcome.
    """
    from ..errors import ConfigError

    a = {"action": action} if isinstance(action, str) else dict(action)
    name = a.pop("action", None)
    if name not in known:
        raise ConfigError(f"unknown action {name!r}; actions: {', '.join(known)}")
    if name in on_objects and "objectId" not in a and not ("x" in a and "y" in a):
        raise ConfigError(f"{name} needs an objectId or screen coordinates x and y")
    return str(name), a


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
    (unknown name, missing argument) raises :class:`palop.errors.ConfigError`. An action that fails
    because its effect already holds says so with the word "already" in its error ("is already
    open"): that tells the agent the property's value.

    Besides the moves in :data:`NAVIGATION`, an environment declares its ``binding``: for each
    base-domain action that acts on an object, the low-level action that does it. The agent reads
    what a base action does from the compiled domain and how to do it from the binding, so it runs
    unchanged on any environment and domain that agree on action names.
    """

    actions: tuple[str, ...] = ()
    binding: Binding = {}
    domain: str | None = None  # the shipped base domain this environment's binding is written for
    agent_settings: dict[str, Any] = {}  # AgentConfig values this environment recommends (used when unset)
    # words of an object action's error that mean "out of reach" (the agent goes nearer once and retries)
    reach_errors: tuple[str, ...] = ("too far",)

    @abstractmethod
    def reset(self, seed: int = 0, scene: str | None = None) -> Observation: ...

    @abstractmethod
    def step(self, action: Action | str) -> Observation: ...

    @abstractmethod
    def ground_truth(self) -> list[dict]:
        """Objects' metadata for ground-truth collection and tests only; the agent never reads it."""

    def close(self) -> None:
        """Release the renderer; safe to call twice."""


@runtime_checkable
class SimulatorEnv(Protocol):
    """Powers only a simulator has, for ground-truth sets, detector data and the label audit.

    A simulator whose objects cannot hold every combination of their properties (AI2-THOR's microwave
    is never open and on at once) says which it can with ``can_hold(object_type, props) -> bool``;
    ground-truth collection then draws only states the object can hold.

    The agent never uses them; :func:`palop.evaluate.groundtruth.collect_gt`, the detector's data
    collection and the audit of the agent's labels do.
    """

    camera_height: float

    def ground_truth(self) -> list[dict]:
        """Every object: objectId, objectType, position (x, y, z of its centre), properties, distance."""
        ...

    def object_properties(self, index: int) -> tuple[str, dict[str, bool]]:
        """The type and current property values of the object with instance index ``index``."""
        ...

    def set_properties(self, object_id: str, props: dict[str, bool]) -> None:
        """Set property values directly (raises ConfigError for a property the object has not)."""
        ...

    def is_free(self, x: float, y: float) -> bool:
        """True when the agent fits at (x, y)."""
        ...

    def bounds(self) -> tuple[float, float, float, float]:
        """The walkable area's box: x0, y0, x1, y1."""
        ...
