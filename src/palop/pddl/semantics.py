"""What PDDL means: evaluating conditions and applying actions on a set of facts.

Used by plan validation and by the agent to apply an action's schema effects to its state.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from itertools import product

from .ast import (
    Action,
    And,
    AndEffect,
    Atom,
    Condition,
    Domain,
    Effect,
    Exists,
    Fact,
    Forall,
    ForallEffect,
    Imply,
    Literal,
    Not,
    Or,
    TypedName,
    When,
)

__all__ = ["Universe", "holds", "effect_delta", "apply_action", "ground_name"]


class Universe:
    """The objects of a task (domain constants and problem objects) indexed by type."""

    def __init__(self, domain: Domain, objects: Iterable[TypedName]) -> None:
        self.domain = domain
        self.type_of: dict[str, tuple[str, ...]] = {}
        for o in [*domain.constants, *objects]:
            t = o.type if isinstance(o.type, tuple) else (o.type,)
            self.type_of[o.name] = t
        self._by_type: dict[str, list[str]] = {}

    def of_type(self, t: str | tuple[str, ...]) -> list[str]:
        """Objects and constants of a type (or of any type of an either-tuple), subtypes included."""
        key = t if isinstance(t, str) else "|".join(t)
        got = self._by_type.get(key)
        if got is None:
            ok: dict[tuple[str, ...], bool] = {}  # objects share few declared types: decide each once
            got = []
            for o, ts in self.type_of.items():
                hit = ok.get(ts)
                if hit is None:
                    hit = ok[ts] = any(self.domain.is_subtype(x, t) for x in ts)
                if hit:
                    got.append(o)
            self._by_type[key] = got
        return got

    def has_type(self, obj: str, t: str | tuple[str, ...]) -> bool:
        """True when the object is of the type or below it."""
        ts = self.type_of.get(obj)
        return ts is not None and any(self.domain.is_subtype(x, t) for x in ts)

    def bindings(self, params: tuple[TypedName, ...]) -> Iterable[dict[str, str]]:
        """Every binding of the typed parameters to objects."""
        pools = [self.of_type(p.type) for p in params]
        for combo in product(*pools):
            yield {p.name: o for p, o in zip(params, combo)}


def holds(c: Condition, state: frozenset[Fact] | set[Fact], b: Mapping[str, str], u: Universe) -> bool:
    """Whether condition ``c`` holds in ``state`` under binding ``b`` (closed world)."""
    if isinstance(c, Atom):
        if c.pred == "=":
            x, y = (b.get(a, a) for a in c.args)
            return x == y
        return c.ground(dict(b)) in state
    if isinstance(c, Not):
        return not holds(c.cond, state, b, u)
    if isinstance(c, And):
        return all(holds(p, state, b, u) for p in c.parts)
    if isinstance(c, Or):
        return any(holds(p, state, b, u) for p in c.parts)
    if isinstance(c, Imply):
        return (not holds(c.left, state, b, u)) or holds(c.right, state, b, u)
    if isinstance(c, Forall):
        return all(holds(c.cond, state, {**b, **nb}, u) for nb in u.bindings(c.params))
    if isinstance(c, Exists):
        return any(holds(c.cond, state, {**b, **nb}, u) for nb in u.bindings(c.params))
    raise TypeError(f"not a condition: {c!r}")


def effect_delta(
    e: Effect,
    state: frozenset[Fact] | set[Fact],
    b: Mapping[str, str],
    u: Universe,
    adds: set[Fact] | None = None,
    dels: set[Fact] | None = None,
) -> tuple[set[Fact], set[Fact]]:
    """The facts an effect adds and deletes, conditions evaluated in the state before it."""
    adds = set() if adds is None else adds
    dels = set() if dels is None else dels
    if isinstance(e, Literal):
        (adds if e.positive else dels).add(e.atom.ground(dict(b)))
    elif isinstance(e, AndEffect):
        for p in e.parts:
            effect_delta(p, state, b, u, adds, dels)
    elif isinstance(e, When):
        if holds(e.cond, state, b, u):
            effect_delta(e.effect, state, b, u, adds, dels)
    elif isinstance(e, ForallEffect):
        for nb in u.bindings(e.params):
            effect_delta(e.effect, state, {**b, **nb}, u, adds, dels)
    return adds, dels


def apply_action(
    action: Action, args: tuple[str, ...], state: frozenset[Fact] | set[Fact], u: Universe
) -> frozenset[Fact]:
    """The state after ``action(args)``; deletes first, then adds (PDDL semantics)."""
    b = {p.name: a for p, a in zip(action.params, args)}
    adds, dels = effect_delta(action.effect, state, b, u)
    return frozenset((set(state) - dels) | adds)


def ground_name(name: str, args: Iterable[str]) -> str:
    """A ground action's name as planners print it: (name arg ...)."""
    return f"({' '.join((name, *args))})"
