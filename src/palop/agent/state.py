"""What the agent's parts (executor, refiner) see of the agent: its state and its few operations.

The loop (:class:`palop.agent.loop.Agent`) owns this state and runs Algorithm 1; the executor and the
refiner take it through this protocol, not through the loop's class, so neither imports the loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ..config import AgentConfig
from ..learn.datasets import Dataset

__all__ = ["AgentState", "Counters"]


@dataclass
class Counters:
    """The episode's counts: iterations spent, plans made and their time, actions and failures."""

    iteration: int = 0
    plans: int = 0
    plan_seconds: float = 0.0
    train_seconds: float = 0.0
    actions: dict[str, int] = field(default_factory=dict)
    failures: dict[str, int] = field(default_factory=dict)


class AgentState(Protocol):
    """The agent as its parts use it: the knowledge, anchors, map, counters, dataset and trace sink,
    and the operations that change them (one low-level step, a label, a count, a trace record)."""

    cfg: AgentConfig
    env: Any
    c: Any  # the compiled learning domain
    k: Any  # Knowledge: the symbolic state, objects, merges
    anchorer: Any
    nav: Any  # Navigator: map, lattice, frontiers
    n: Counters
    ds: Dataset
    x: Any  # the executor
    obs: Any
    pairs: list
    props_of: dict[str, list[str]]
    sufficient: int
    budget_end: int
    trainer: Any
    trained: dict[str, dict]
    last_crop: dict
    map_explored: bool
    progress: Any
    run_dir: Path
    planner: Any
    aux: set
    refined: Any
    # what sensing reads and keeps
    detector: Any
    types: set[str]
    sightings: list
    frames: Any
    last_label_pose: dict
    labelled_views: set
    audit: Any
    beliefs: dict[str, float]
    run: str
    scene: str | None
    segment: int

    @property
    def iteration(self) -> int: ...

    def op(self, action: dict | str) -> Any: ...

    def sensed(self, const: str) -> Any: ...

    def count(self, what: str) -> None: ...

    def label(self, s: Any, source: str, props: list[str] | None = None) -> int: ...

    def step_plan(self, r: Any) -> None: ...

    def save_checkpoint(self, force: bool = True) -> None: ...

    def _trace(self, rec: dict) -> None: ...
