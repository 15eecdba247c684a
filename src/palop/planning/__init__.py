"""Planners behind one interface, and plan validation."""

from .base import Plan, Planner, PlanResult, Timeout, Unsolvable, collector_frozen, make_planner, planner_names
from .validate import simulate, validate_plan

__all__ = [
    "Plan",
    "PlanResult",
    "Planner",
    "Timeout",
    "Unsolvable",
    "collector_frozen",
    "make_planner",
    "planner_names",
    "simulate",
    "validate_plan",
]
