"""The PDDL data model: domains, problems, conditions and effects.

Names are lower case (PDDL is case-insensitive). A term is a string; variables start with '?'.
A ground fact is a tuple ``(predicate, arg, ...)``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

__all__ = [
    "Loc",
    "TypedName",
    "Predicate",
    "Atom",
    "Not",
    "And",
    "Or",
    "Imply",
    "Forall",
    "Exists",
    "Condition",
    "Literal",
    "When",
    "ForallEffect",
    "AndEffect",
    "Effect",
    "Action",
    "Domain",
    "Problem",
    "Fact",
    "TRUE",
    "atoms_of",
    "effect_literals",
    "is_variable",
    "type_set",
]

Fact = tuple[str, ...]


@dataclass(frozen=True)
class Loc:
    """Where a construct starts in its source text."""

    file: str | None
    line: int
    column: int


@dataclass(frozen=True)
class TypedName:
    """A parameter, constant or object with its type.

    ``type`` is a type name, or ``either`` types joined as a tuple.
    """

    name: str
    type: str | tuple[str, ...] = "object"
    loc: Loc | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Predicate:
    """A predicate's name and typed parameters."""

    name: str
    params: tuple[TypedName, ...]

    @property
    def arity(self) -> int:
        """The number of parameters."""
        return len(self.params)


@dataclass(frozen=True)
class Atom:
    """An atom; ``pred == '='`` is equality."""

    pred: str
    args: tuple[str, ...]
    loc: Loc | None = field(default=None, compare=False, repr=False)

    def ground(self, binding: dict[str, str]) -> Fact:
        """The fact this atom stands for under a binding of its variables."""
        return (self.pred, *(binding.get(a, a) for a in self.args))


@dataclass(frozen=True)
class Not:
    """A negated condition."""

    cond: Condition


@dataclass(frozen=True)
class And:
    """A conjunction (the empty one is TRUE)."""

    parts: tuple[Condition, ...]


@dataclass(frozen=True)
class Or:
    """A disjunction."""

    parts: tuple[Condition, ...]


@dataclass(frozen=True)
class Imply:
    """An implication, as in (imply A B)."""

    left: Condition
    right: Condition


@dataclass(frozen=True)
class Forall:
    """A universally quantified condition over typed variables."""

    params: tuple[TypedName, ...]
    cond: Condition


@dataclass(frozen=True)
class Exists:
    """An existentially quantified condition over typed variables."""

    params: tuple[TypedName, ...]
    cond: Condition


Condition = Atom | Not | And | Or | Imply | Forall | Exists
TRUE = And(())


@dataclass(frozen=True)
class Literal:
    """An effect that adds (``positive``) or deletes an atom."""

    atom: Atom
    positive: bool = True


@dataclass(frozen=True)
class When:
    """A conditional effect: the effect holds when the condition does."""

    cond: Condition
    effect: Effect


@dataclass(frozen=True)
class ForallEffect:
    """An effect for every binding of its typed variables."""

    params: tuple[TypedName, ...]
    effect: Effect


@dataclass(frozen=True)
class AndEffect:
    """Several effects at once."""

    parts: tuple[Effect, ...]


Effect = Literal | When | ForallEffect | AndEffect


@dataclass(frozen=True)
class Action:
    """An action schema: name, typed parameters, precondition, effect, where it was read."""

    name: str
    params: tuple[TypedName, ...]
    precondition: Condition = TRUE
    effect: Effect = AndEffect(())
    loc: Loc | None = field(default=None, compare=False)


@dataclass
class Domain:
    """A typed PDDL domain.

    ``types`` maps each type to its parent ('object' is the root and maps to nothing).
    """

    name: str
    requirements: tuple[str, ...] = ()
    types: dict[str, str] = field(default_factory=dict)
    constants: tuple[TypedName, ...] = ()
    predicates: dict[str, Predicate] = field(default_factory=dict)
    actions: dict[str, Action] = field(default_factory=dict)
    source: str | None = None

    def ancestors(self, t: str) -> list[str]:
        """``t`` and its ancestors, nearest first, ending with 'object'."""
        out = [t]
        seen = {t}
        while t in self.types and self.types[t] not in seen:
            t = self.types[t]
            out.append(t)
            seen.add(t)
        if out[-1] != "object":
            out.append("object")
        return out

    def is_subtype(self, t: str, of: str | tuple[str, ...]) -> bool:
        """True when type ``t`` is ``parent`` or below it (a tuple: any of them, as in either)."""
        targets = type_set(of)
        return any(a in targets for a in self.ancestors(t))

    def all_types(self) -> set[str]:
        """Every declared type, object included."""
        return {"object", *self.types, *self.types.values()}


@dataclass
class Problem:
    """A problem: objects, the initial facts, the goal."""

    name: str
    domain_name: str
    objects: tuple[TypedName, ...] = ()
    init: frozenset[Fact] = frozenset()
    goal: Condition = TRUE
    source: str | None = None


def is_variable(term: str) -> bool:
    """True for a variable (a name starting with '?')."""
    return term.startswith("?")


def type_set(t: str | tuple[str, ...]) -> tuple[str, ...]:
    """A type or an either-tuple as a tuple of type names."""
    return t if isinstance(t, tuple) else (t,)


def atoms_of(cond: Condition) -> Iterator[tuple[Atom, bool]]:
    """Every atom of a condition with its polarity (True when not under an odd number of nots)."""
    stack: list[tuple[Condition, bool]] = [(cond, True)]
    while stack:
        c, pol = stack.pop()
        if isinstance(c, Atom):
            yield c, pol
        elif isinstance(c, Not):
            stack.append((c.cond, not pol))
        elif isinstance(c, (And, Or)):
            stack.extend((p, pol) for p in c.parts)
        elif isinstance(c, Imply):
            stack.append((c.left, not pol))
            stack.append((c.right, pol))
        elif isinstance(c, (Forall, Exists)):
            stack.append((c.cond, pol))


def effect_literals(effect: Effect) -> Iterator[Literal]:
    """Every literal of an effect, conditional or quantified ones included."""
    if isinstance(effect, Literal):
        yield effect
    elif isinstance(effect, AndEffect):
        for p in effect.parts:
            yield from effect_literals(p)
    elif isinstance(effect, (When, ForallEffect)):
        yield from effect_literals(effect.effect)
