"""Write :mod:`palop.pddl.ast` objects as PDDL text that Fast Downward reads."""

from __future__ import annotations

from collections import defaultdict

from . import ast

__all__ = ["write_domain", "write_problem", "condition_text", "effect_text"]


def _type_text(t: str | tuple[str, ...]) -> str:
    return f"(either {' '.join(t)})" if isinstance(t, tuple) else t


def typed_text(names: tuple[ast.TypedName, ...] | list[ast.TypedName]) -> str:
    """``?a ?b - t ?c - u``, grouping consecutive names of one type."""
    parts: list[str] = []
    group: list[str] = []
    cur: str | tuple[str, ...] | None = None
    for n in names:
        if cur is not None and n.type != cur:
            parts.append(f"{' '.join(group)} - {_type_text(cur)}")
            group = []
        cur = n.type
        group.append(n.name)
    if group:
        parts.append(f"{' '.join(group)} - {_type_text(cur)}")  # type: ignore[arg-type]
    return " ".join(parts)


def _atom(a: ast.Atom) -> str:
    return f"({' '.join((a.pred, *a.args))})"


def condition_text(c: ast.Condition) -> str:
    """A condition as PDDL text."""
    if isinstance(c, ast.Atom):
        return _atom(c)
    if isinstance(c, ast.Not):
        return f"(not {condition_text(c.cond)})"
    if isinstance(c, ast.And):
        return "(and " + " ".join(condition_text(p) for p in c.parts) + ")" if c.parts else "(and)"
    if isinstance(c, ast.Or):
        return "(or " + " ".join(condition_text(p) for p in c.parts) + ")"
    if isinstance(c, ast.Imply):
        return f"(imply {condition_text(c.left)} {condition_text(c.right)})"
    if isinstance(c, ast.Forall):
        return f"(forall ({typed_text(c.params)}) {condition_text(c.cond)})"
    if isinstance(c, ast.Exists):
        return f"(exists ({typed_text(c.params)}) {condition_text(c.cond)})"
    raise TypeError(f"not a condition: {c!r}")


def effect_text(e: ast.Effect) -> str:
    """An effect as PDDL text."""
    if isinstance(e, ast.Literal):
        return _atom(e.atom) if e.positive else f"(not {_atom(e.atom)})"
    if isinstance(e, ast.AndEffect):
        return "(and " + " ".join(effect_text(p) for p in e.parts) + ")" if e.parts else "(and)"
    if isinstance(e, ast.When):
        return f"(when {condition_text(e.cond)} {effect_text(e.effect)})"
    if isinstance(e, ast.ForallEffect):
        return f"(forall ({typed_text(e.params)}) {effect_text(e.effect)})"
    raise TypeError(f"not an effect: {e!r}")


def _action_text(a: ast.Action) -> str:
    return (
        f"  (:action {a.name}\n"
        f"    :parameters ({typed_text(a.params)})\n"
        f"    :precondition {condition_text(a.precondition)}\n"
        f"    :effect {effect_text(a.effect)})"
    )


def write_domain(d: ast.Domain) -> str:
    """A domain as PDDL text that reads back to the same domain."""
    children: dict[str, list[str]] = defaultdict(list)
    for t, parent in d.types.items():
        children[parent].append(t)
    type_lines = [f"{' '.join(ch)} - {parent}" for parent, ch in children.items()]
    out = [f"(define (domain {d.name})"]
    if d.requirements:
        out.append(f"  (:requirements {' '.join(d.requirements)})")
    if type_lines:
        out.append("  (:types " + "\n    ".join(type_lines) + ")")
    if d.constants:
        out.append(f"  (:constants {typed_text(d.constants)})")
    preds = [f"({p.name}{' ' + typed_text(p.params) if p.params else ''})" for p in d.predicates.values()]
    out.append("  (:predicates\n    " + "\n    ".join(preds) + ")")
    out.extend(_action_text(a) for a in d.actions.values())
    out.append(")")
    return "\n".join(out) + "\n"


def write_problem(p: ast.Problem) -> str:
    """A problem as PDDL text."""
    init = "\n    ".join(f"({' '.join(f)})" for f in sorted(p.init))
    objs = typed_text(p.objects)
    return (
        f"(define (problem {p.name}) (:domain {p.domain_name})\n"
        f"  (:objects {objs})\n"
        f"  (:init\n    {init})\n"
        f"  (:goal {condition_text(p.goal)}))\n"
    )
