"""Grounding of STRIPS tasks (typed, negative preconditions, equality) for the fast path.

A :class:`GroundTask` holds the ground actions of a domain over a set of objects and static facts,
pruned by static preconditions and by backward relevance to the goal. It does not depend on the
fluent part of the initial state, so one grounding serves every replanning call that only
changes the state.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import UnsupportedFeatureError
from ..pddl import ast
from ..pddl.semantics import Universe

__all__ = [
    "GroundAction",
    "GroundTask",
    "GroundingTimeout",
    "ground",
    "static_predicates",
    "strips_goal",
    "binding_estimate",
]


@dataclass(frozen=True)
class GroundAction:
    """A ground STRIPS action: its preconditions, adds and deletes."""

    name: str
    args: tuple[str, ...]
    pre_pos: tuple[ast.Fact, ...]
    pre_neg: tuple[ast.Fact, ...]
    add: tuple[ast.Fact, ...]
    delete: tuple[ast.Fact, ...]


def _literals(c: ast.Condition, where: str) -> list[tuple[ast.Atom, bool]]:
    if isinstance(c, ast.Atom):
        return [(c, True)]
    if isinstance(c, ast.Not) and isinstance(c.cond, ast.Atom):
        return [(c.cond, False)]
    if isinstance(c, ast.And):
        return [x for p in c.parts for x in _literals(p, where)]
    raise UnsupportedFeatureError(f"{where}: the fast path takes conjunctions of literals, not {type(c).__name__}")


def _effects(e: ast.Effect, where: str) -> list[ast.Literal]:
    if isinstance(e, ast.Literal):
        return [e]
    if isinstance(e, ast.AndEffect):
        return [x for p in e.parts for x in _effects(p, where)]
    raise UnsupportedFeatureError(f"{where}: the fast path takes unconditional effects, not {type(e).__name__}")


def static_predicates(d: ast.Domain) -> set[str]:
    """Predicates no action changes (pruned once in grounding)."""
    changed = {l.atom.pred for a in d.actions.values() for l in _effects(a.effect, a.name)}
    return set(d.predicates) - changed


def strips_goal(goal: ast.Condition) -> list[ast.Fact]:
    """A conjunctive positive goal as facts (the fast path's goal form)."""
    lits = _literals(goal, "goal")
    if any(not pos for _, pos in lits) or any(a.pred == "=" for a, _ in lits):
        raise UnsupportedFeatureError("goal: the fast path takes a conjunction of positive atoms")
    return [a.ground({}) for a, _ in lits]


class GroundTask:
    """Ground actions relevant to ``goal`` over ``universe`` given ``static`` facts."""

    def __init__(
        self, domain: ast.Domain, universe: Universe, static: frozenset[ast.Fact], goal: list[ast.Fact]
    ) -> None:
        self.static_preds = static_predicates(domain)
        self.goal = goal
        acts: list[GroundAction] = []
        for a in domain.actions.values():
            acts.extend(_ground_action(a, universe, static, self.static_preds))
        self.actions = _relevant(acts, goal)
        self.non_addable_pre = sorted(
            {f for a in self.actions for f in a.pre_pos} - {f for a in self.actions for f in a.add}
        )

    def possible_actions(self, init: frozenset[ast.Fact]) -> list[GroundAction]:
        """Actions whose positive preconditions can ever hold from ``init`` (one-step check)."""
        missing = {f for f in self.non_addable_pre if f not in init}
        if not missing:
            return self.actions
        return [a for a in self.actions if not any(f in missing for f in a.pre_pos)]


class GroundingTimeout(Exception):
    """Grounding passed its deadline (the planner answers Timeout)."""


class _StaticIndex:
    """Static facts indexed by (predicate, bound positions) -> bound values -> values at a position."""

    def __init__(self, static: frozenset[ast.Fact]) -> None:
        self.by_pred: dict[str, list[ast.Fact]] = {}
        for f in static:
            self.by_pred.setdefault(f[0], []).append(f)
        self._memo: dict[tuple, dict[tuple, set[str]]] = {}

    def values(self, pred: str, bound: tuple[int, ...], at: int, key: tuple[str, ...]) -> set[str]:
        """Values at argument ``at`` of the static facts of ``pred`` whose ``bound`` arguments are ``key``."""
        mk = (pred, bound, at)
        table = self._memo.get(mk)
        if table is None:
            table = {}
            for f in self.by_pred.get(pred, ()):
                table.setdefault(tuple(f[1 + k] for k in bound), set()).add(f[1 + at])
            self._memo[mk] = table
        return table.get(key, set())


def _ground_action(
    a: ast.Action, u: Universe, static: frozenset[ast.Fact], static_preds: set[str], deadline: float = float("inf")
) -> list[GroundAction]:
    """Every binding of ``a`` whose static preconditions hold, as ground actions.

    Static literals prune as early as they can: a positive one restricts each parameter to the values
    the static facts allow given the parameters bound before it (a semi-join), and every static
    literal is checked as soon as all its variables are bound. Raises GroundingTimeout after ``deadline``.
    """
    import time

    pre = _literals(a.precondition, f"action {a.name}")
    eff = _effects(a.effect, f"action {a.name}")
    params = list(a.params)
    names = [p.name for p in params]
    # check each literal as soon as its variables are bound
    checks: list[list[tuple[ast.Atom, bool]]] = [[] for _ in params]
    always: list[tuple[ast.Atom, bool]] = []
    # for each parameter: positive static literals that mention it (joins narrow its candidates)
    joins: list[list[tuple[str, tuple[str, ...], int]]] = [[] for _ in params]
    for at, pos in pre:
        idx = [names.index(x) for x in at.args if x.startswith("?")]
        if at.pred == "=" or at.pred in static_preds:
            (checks[max(idx)] if idx else always).append((at, pos))
        if pos and at.pred in static_preds:
            for k, x in enumerate(at.args):
                if x.startswith("?"):
                    joins[names.index(x)].append((at.pred, at.args, k))
    b: dict[str, str] = {}
    for at, pos in always:
        if _check(at, pos, b, static) is False:
            return []
    out: list[GroundAction] = []
    pools = [u.of_type(p.type) for p in params]
    index = _StaticIndex(static)
    count = [0]

    def candidates(i: int) -> list[str]:
        cands: set[str] | None = None
        for pred, args, k in joins[i]:
            bound = tuple(j for j, x in enumerate(args) if j != k and (not x.startswith("?") or x in b))
            vals = index.values(pred, bound, k, tuple(b.get(args[j], args[j]) for j in bound))
            cands = set(vals) if cands is None else cands & vals
            if not cands:
                return []
        return pools[i] if cands is None else [o for o in pools[i] if o in cands]

    def rec(i: int) -> None:
        if i == len(params):
            pp: list = []
            pn: list = []
            for at, pos in pre:
                if at.pred == "=" or at.pred in static_preds:
                    continue
                (pp if pos else pn).append(at.ground(b))
            add = [l.atom.ground(b) for l in eff if l.positive]
            dl = [l.atom.ground(b) for l in eff if not l.positive]
            adds = set(add)
            out.append(
                GroundAction(
                    a.name,
                    tuple(b[n] for n in names),
                    tuple(pp),
                    tuple(pn),
                    tuple(dict.fromkeys(add)),
                    tuple(f for f in dict.fromkeys(dl) if f not in adds),
                )
            )
            return
        for o in candidates(i):
            count[0] += 1
            if count[0] % 256 == 0 and time.perf_counter() > deadline:
                raise GroundingTimeout(a.name)
            b[names[i]] = o
            if all(_check(at, pos, b, static) for at, pos in checks[i]):
                rec(i + 1)
        b.pop(names[i], None)

    rec(0)
    return out


def binding_estimate(a: ast.Action, u: Universe) -> int:
    """The bindings a naive grounding of ``a`` would try: the product of its parameter pools."""
    n = 1
    for p in a.params:
        n *= max(len(u.of_type(p.type)), 1)
    return n


def _check(at: ast.Atom, pos: bool, b: dict[str, str], static: frozenset[ast.Fact]) -> bool:
    if at.pred == "=":
        x, y = (b.get(t, t) for t in at.args)
        return (x == y) == pos
    return (at.ground(b) in static) == pos


def _relevant(acts: list[GroundAction], goal: list[ast.Fact], deadline: float = float("inf")) -> list[GroundAction]:
    """Backward relevance: keep actions that add a needed atom or delete a must-be-false one.

    Raises GroundingTimeout after ``deadline`` (checked every 1024 actions indexed or kept).
    """
    import time

    need_true, need_false = set(goal), set()
    by_add: dict[ast.Fact, list[int]] = {}
    by_del: dict[ast.Fact, list[int]] = {}
    for i, a in enumerate(acts):
        if i % 1024 == 1023 and time.perf_counter() > deadline:
            raise GroundingTimeout("relevance")
        for f in a.add:
            by_add.setdefault(f, []).append(i)
        for f in a.delete:
            by_del.setdefault(f, []).append(i)
    keep: set[int] = set()
    frontier = [(f, True) for f in goal]
    while frontier:
        f, pos = frontier.pop()
        for i in (by_add if pos else by_del).get(f, ()):
            if i in keep:
                continue
            keep.add(i)
            if len(keep) % 1024 == 0 and time.perf_counter() > deadline:
                raise GroundingTimeout("relevance")
            a = acts[i]
            for g in a.pre_pos:
                if g not in need_true:
                    need_true.add(g)
                    frontier.append((g, True))
            for g in a.pre_neg:
                if g not in need_false:
                    need_false.add(g)
                    frontier.append((g, False))
    return [acts[i] for i in sorted(keep)]


def ground(domain: ast.Domain, problem: ast.Problem) -> GroundTask:
    """The grounding task of a problem (objects, static facts, goal), grounded lazily."""
    u = Universe(domain, problem.objects)
    sp = static_predicates(domain)
    static = frozenset(f for f in problem.init if f[0] in sp)
    return GroundTask(domain, u, static, strips_goal(problem.goal))
