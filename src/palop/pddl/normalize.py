"""Rewrites that keep a domain's meaning but suit more planners.

Fast Downward (and FF) do not accept ``(either ...)`` parameter types. :func:`expand_either`
splits such an action into one copy a type, named ``ACTION__TYPE``; :func:`base_action_name`
maps a copy's name back.
"""

from __future__ import annotations

from itertools import product

from .ast import Action, Domain, TypedName

__all__ = ["expand_either", "base_action_name", "SPLIT"]

SPLIT = "__"


def expand_either(d: Domain) -> Domain:
    """One copy of each action per type of an (either ...) parameter, for planners that take single types."""
    if not any(isinstance(p.type, tuple) for a in d.actions.values() for p in a.params):
        return d
    actions: dict[str, Action] = {}
    for a in d.actions.values():
        choices = [p.type if isinstance(p.type, tuple) else (p.type,) for p in a.params]
        if all(len(c) == 1 for c in choices):
            actions[a.name] = a
            continue
        for combo in product(*choices):
            suffix = SPLIT.join(t for t, c in zip(combo, choices) if len(c) > 1)
            name = f"{a.name}{SPLIT}{suffix}"
            params = tuple(TypedName(p.name, t) for p, t in zip(a.params, combo))
            actions[name] = Action(name, params, a.precondition, a.effect, a.loc)
    return Domain(d.name, d.requirements, d.types, d.constants, d.predicates, actions, d.source)


def base_action_name(name: str) -> str:
    """The original action of a copy made by :func:`expand_either`."""
    return name.split(SPLIT, 1)[0]
