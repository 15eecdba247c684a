"""What PDDL means: evaluating conditions and applying actions on a set of facts.

Used by plan validation and by the agent to apply an action's schema effects to its state.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from itertools import product

from . import ast

__all__ = ["Universe", "holds", "effect_delta", "apply_action", "ground_name"]


class Universe:
    """The objects of a task (domain constants and problem objects) indexed by type."""

    def __init__(self, domain: ast.Domain, objects: Iterable[ast.TypedName]) -> None:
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

    def bindings(self, params: tuple[ast.TypedName, ...]) -> Iterable[dict[str, str]]:
        """Every binding of the typed parameters to objects."""
        pools = [self.of_type(p.type) for p in params]
        for combo in product(*pools):
            yield {p.name: o for p, o in zip(params, combo)}


def holds(c: ast.Condition, state: frozenset[ast.Fact] | set[ast.Fact], b: Mapping[str, str], u: Universe) -> bool:
    """Whether condition ``c`` holds in ``state`` under binding ``b`` (closed world)."""
    if isinstance(c, ast.Atom):
        if c.pred == "=":
            x, y = (b.get(a, a) for a in c.args)
            return x == y
        return c.ground(dict(b)) in state
    if isinstance(c, ast.Not):
        return not holds(c.cond, state, b, u)
    if isinstance(c, ast.And):
        return all(holds(p, state, b, u) for p in c.parts)
    if isinstance(c, ast.Or):
        return any(holds(p, state, b, u) for p in c.parts)
    if isinstance(c, ast.Imply):
        return (not holds(c.left, state, b, u)) or holds(c.right, state, b, u)
    if isinstance(c, ast.Forall):
        return all(holds(c.cond, state, {**b, **nb}, u) for nb in u.bindings(c.params))
    if isinstance(c, ast.Exists):
        return any(holds(c.cond, state, {**b, **nb}, u) for nb in u.bindings(c.params))
    raise TypeError(f"not a condition: {c!r}")


def effect_delta(
    e: ast.Effect,
    state: frozenset[ast.Fact] | set[ast.Fact],
    b: Mapping[str, str],
    u: Universe,
    adds: set[ast.Fact] | None = None,
    dels: set[ast.Fact] | None = None,
) -> tuple[set[ast.Fact], set[ast.Fact]]:
    """The facts an effect adds and deletes, conditions evaluated in the state before it."""
    adds = set() if adds is None else adds
    dels = set() if dels is None else dels
    if isinstance(e, ast.Literal):
        (adds if e.positive else dels).add(e.atom.ground(dict(b)))
    elif isinstance(e, ast.AndEffect):
        for p in e.parts:
            effect_delta(p, state, b, u, adds, dels)
    elif isinstance(e, ast.When):
        if holds(e.cond, state, b, u):
            effect_delta(e.effect, state, b, u, adds, dels)
    elif isinstance(e, ast.ForallEffect):
        for nb in u.bindings(e.params):
            effect_delta(e.effect, state, {**b, **nb}, u, adds, dels)
    return adds, dels


def apply_action(
    action: ast.Action, args: tuple[str, ...], state: frozenset[ast.Fact] | set[ast.Fact], u: Universe
) -> frozenset[ast.Fact]:
    """The state after ``action(args)``; deletes first, then adds (PDDL semantics)."""
    b = {p.name: a for p, a in zip(action.params, args)}
    adds, dels = effect_delta(action.effect, state, b, u)
    return frozenset((set(state) - dels) | adds)


def ground_name(name: str, args: Iterable[str]) -> str:
    """A ground action's name as planners print it: (name arg ...)."""
    return f"({' '.join((name, *args))})"
