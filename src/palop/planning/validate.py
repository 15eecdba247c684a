"""Plan validation: apply the plan under the domain's semantics, check every step and the goal."""

from __future__ import annotations

from collections.abc import Iterable

from ..errors import PlanValidationError
from ..pddl.ast import Domain, Fact, Problem
from ..pddl.semantics import Universe, apply_action, holds
from .base import Step

__all__ = ["validate_plan", "simulate"]


def simulate(domain: Domain, problem: Problem, steps: Iterable[Step]) -> frozenset[Fact]:
    """The final state of ``steps`` from ``problem.init``; raises on an inapplicable step."""
    u = Universe(domain, problem.objects)
    state = frozenset(problem.init)
    for i, (name, args) in enumerate(steps, 1):
        act = domain.actions.get(name)
        if act is None:
            raise PlanValidationError(f"unknown action {name!r}", i)
        if len(args) != len(act.params):
            raise PlanValidationError(f"({name}) takes {len(act.params)} arguments, given {len(args)}", i)
        for p, a in zip(act.params, args):
            if not u.has_type(a, p.type):
                raise PlanValidationError(f"({name} {' '.join(args)}): {a!r} is not of type {p.type}", i)
        b = {p.name: a for p, a in zip(act.params, args)}
        if not holds(act.precondition, state, b, u):
            raise PlanValidationError(f"precondition of ({name} {' '.join(args)}) does not hold", i)
        state = apply_action(act, tuple(args), state, u)
    return state


def validate_plan(domain: Domain, problem: Problem, steps: Iterable[Step]) -> frozenset[Fact]:
    """Raise :class:`PlanValidationError` unless ``steps`` is applicable and reaches the goal."""
    steps = list(steps)
    state = simulate(domain, problem, steps)
    if not holds(problem.goal, state, {}, Universe(domain, problem.objects)):
        raise PlanValidationError(f"the goal does not hold after the plan's {len(steps)} steps")
    return state
