"""One planner interface: ``plan(domain, problem, timeout) -> Plan | Unsolvable | Timeout``."""

from __future__ import annotations

import gc
from abc import ABC, abstractmethod
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from ..pddl.ast import Domain, Problem
from ..registry import PLANNERS

__all__ = [
    "Plan",
    "Unsolvable",
    "Timeout",
    "PlanResult",
    "Planner",
    "register",
    "make_planner",
    "planner_names",
    "Step",
    "PLANNERS",
    "collector_frozen",
]

Step = tuple[str, tuple[str, ...]]


@contextmanager
def collector_frozen() -> Iterator[None]:
    """The objects that exist now kept out of the garbage collector while the block runs.

    A planner keeps its time limit by looking at the clock between steps; a full collection of a
    big process (torch loaded, a test session's objects) cannot be interrupted and, triggered by
    the many objects grounding makes, has taken over a second. Frozen, a collection walks only
    what the block made. A caller's own freeze is left alone.
    """
    frozen = gc.isenabled() and gc.get_freeze_count() == 0
    if frozen:
        gc.freeze()
    try:
        yield
    finally:
        if frozen:
            gc.unfreeze()


@dataclass(frozen=True)
class Plan:
    """A plan in the domain's own action names (``either`` copies mapped back)."""

    steps: tuple[Step, ...]
    planner: str
    seconds: float
    stats: dict = field(default_factory=dict, compare=False)

    def __len__(self) -> int:
        return len(self.steps)

    def lines(self) -> list[str]:
        """The plan's steps as PDDL lines."""
        return [f"({' '.join((n, *a))})" for n, a in self.steps]


@dataclass(frozen=True)
class Unsolvable:
    """The planner proved there is no plan (or the fast path cannot solve it), with the reason."""

    reason: str
    planner: str
    seconds: float


@dataclass(frozen=True)
class Timeout:
    """No plan within the time limit."""

    after_s: float
    planner: str


PlanResult = Plan | Unsolvable | Timeout


class Planner(ABC):
    """A classical planner backend. Subclasses set ``name``."""

    name = "planner"

    @abstractmethod
    def plan(self, domain: Domain, problem: Problem, timeout: float = 60.0) -> PlanResult:
        """Plan for ``problem``; never runs longer than ``timeout`` seconds (plus clean-up)."""

    def close(self) -> None:
        """Release resources (caches, processes)."""


def register(name: str, entry_point: str, doc: str, replace: bool = False) -> None:
    """Register a backend by ``"module:Class"``; imported only when chosen."""
    PLANNERS.register(name, entry_point, doc, replace=replace)


def planner_names() -> dict[str, str]:
    """Planner backends and what each is."""
    return PLANNERS.docs()


def make_planner(name: str, **kwargs) -> Planner:
    """A planner backend by name (an unknown name gets "did you mean")."""
    return PLANNERS.make(name, **kwargs)
