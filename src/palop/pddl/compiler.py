"""The learning-domain compiler (the paper's "Extended Planning Domain for Learning").

Two encodings with the same meaning:

* ``paper``: the paper's schemas as written: constants named like the types and properties, a
  quantified precondition on ``explore_for`` and a disjunctive goal.
* ``fast``: planner-friendly. Prefixed constants (``t_cup``, ``p_dirty``, ``p_not_dirty``); the
  quantified precondition replaced by the fact ``(all_viewed ?t ?v)`` that the problem builder
  computes (exact: within a plan the quantifier can only become true through ``observe``, which
  also sets ``sufficient_obs`` and so blocks ``explore_for``); the disjunctive goal replaced by one
  auxiliary action a disjunct that adds ``(done ?t ?v)``; and an "exclusive" effect
  ``forall ?x when P(?x) not P(?x)`` (go_close_to) replaced by a flag ``free_P`` and a
  ``release_P`` (move-away) action.

:func:`compile_learning_domain` returns a :class:`CompiledDomain` that says what it added,
builds problems from a symbolic state, and maps plans back to base and learning actions.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from ..errors import ConfigError, LearnabilityError, NameClashError, PDDLError
from . import ast
from .normalize import base_action_name, expand_either
from .pairs import Pair

__all__ = [
    "CompiledDomain",
    "PlanStep",
    "BaseEffects",
    "compile_learning_domain",
    "check_learnability",
    "ENCODINGS",
    "EXPLORED_FOR_MODES",
    "LEARNING_ACTIONS",
]

ENCODINGS = ("fast", "paper")
EXPLORED_FOR_MODES = ("pair", "type")
TYPE_META, VALUE_META = "object_type", "property_value"
LEARNING_ACTIONS = ("observe", "explore_for", "train")


@dataclass(frozen=True)
class PlanStep:
    """One action of a plan mapped back: ``kind`` is 'base' or 'learning'.

    Arguments of learning actions use the names of the base domain: the type name for a type
    constant, ``p`` / ``not_p`` for a property value.
    """

    name: str
    args: tuple[str, ...]
    kind: str

    def __str__(self) -> str:
        return f"({' '.join((self.name, *self.args))})"


@dataclass(frozen=True)
class BaseEffects:
    """What a base action does to the object that is its first argument, read from its effects.

    ``sets`` lists the (property, value) pairs it makes hold for the pairs' properties; ``proximity``
    says it makes the proximity predicate (``close_to`` or the name the user gave) hold. The agent's
    executor needs nothing else to know how to use a base action: a proximity action is carried out
    by navigation, any other through the environment's binding.
    """

    name: str
    sets: tuple[tuple[str, bool], ...]
    proximity: bool


@dataclass
class CompiledDomain:
    """A learning domain and what it takes to use it."""

    domain: ast.Domain
    base: ast.Domain
    pairs: tuple[Pair, ...]
    encoding: str
    explored_for: str
    close_to: str
    type_const: dict[str, str]
    value_const: dict[tuple[str, bool], str]
    exclusive: tuple[str, ...]
    goal: ast.Condition
    added: dict[str, list[str]] = field(default_factory=dict)

    # names -------------------------------------------------------------------------------
    @property
    def properties(self) -> list[str]:
        """The pairs' properties, sorted."""
        return sorted({p.prop for p in self.pairs})

    def value_names(self) -> dict[str, str]:
        """Constant -> base name ('p_not_dirty' -> 'not_dirty')."""
        return {c: (p if pos else f"not_{p}") for (p, pos), c in self.value_const.items()}

    def base_name(self, const: str) -> str:
        """The base domain's name of a constant ('t_cup' -> 'cup', 'p_not_dirty' -> 'not_dirty')."""
        rev = {c: t for t, c in self.type_const.items()}
        return rev.get(const) or self.value_names().get(const) or const

    def value(self, prop: str, positive: bool) -> str:
        """The constant of a property's value (``p_dirty`` / ``p_not_dirty`` in the fast encoding)."""
        return self.value_const[(prop, positive)]

    def derived_predicates(self) -> set[str]:
        """Predicates the problem builder computes from the state; never part of the agent's state."""
        if self.encoding != "fast":
            return set()
        return {"all_viewed", "done"} | {f"free_{p}" for p in self.exclusive}

    def base_effects(self) -> dict[str, BaseEffects]:
        """Base action name -> what it does to its first argument (see :class:`BaseEffects`)."""
        props = set(self.properties)
        out = {}
        for a in self.base.actions.values():
            first = a.params[0].name if a.params else None
            sets: list[tuple[str, bool]] = []
            prox = False
            for lit in ast.effect_literals(a.effect):
                if first is None or lit.atom.args != (first,):
                    continue
                if lit.atom.pred == self.close_to and lit.positive:
                    prox = True
                elif lit.atom.pred in props and (lit.atom.pred, lit.positive) not in sets:
                    sets.append((lit.atom.pred, lit.positive))
            out[a.name] = BaseEffects(a.name, tuple(sets), prox)
        return out

    # problems ----------------------------------------------------------------------------
    def derived_facts(self, facts: Iterable[ast.Fact]) -> set[ast.Fact]:
        """Facts the fast encoding computes from the state (``all_viewed``, ``free_P``)."""
        if self.encoding != "fast":
            return set()
        facts = set(facts)
        out: set[ast.Fact] = set()
        for p in self.exclusive:
            if not any(f[0] == p for f in facts):
                out.add((f"free_{p}",))
        members: dict[str, list[str]] = {}
        for f in facts:
            if f[0] == "has_type":
                members.setdefault(f[2], []).append(f[1])
        for pair in self.pairs:
            tc = self.type_const[pair.type]
            for pos in (True, False):
                v = self.value(pair.prop, pos)
                if all(("viewed", o, tc, v) in facts for o in members.get(tc, [])):
                    out.add(("all_viewed", tc, v))
        return out

    def strict_domain(self) -> ast.Domain:
        """The domain as strict planners read it: no (either ...) parameter (one copy a type, named
        ``ACTION__TYPE``; :meth:`map_plan` maps copies back)."""
        return expand_either(self.domain)

    def problem(
        self, objects: dict[str, str] | Iterable[ast.TypedName], facts: Iterable[ast.Fact], name: str = "learn"
    ) -> ast.Problem:
        """The learning problem for a symbolic state: objects (name -> type) and true facts."""
        if isinstance(objects, dict):
            objs = tuple(ast.TypedName(o, t) for o, t in sorted(objects.items()))
        else:
            objs = tuple(objects)
        facts = frozenset(facts)
        return ast.Problem(name, self.domain.name, objs, facts | self.derived_facts(facts), self.goal)

    # plans -------------------------------------------------------------------------------
    def map_plan(self, plan: Iterable[tuple[str, tuple[str, ...]]]) -> list[PlanStep]:
        """Drop auxiliary actions; name learning-action arguments as in the base domain."""
        aux = set(self.added.get("auxiliary_actions", []))
        out = []
        for name, args in plan:
            if name in aux:
                continue
            if name not in self.domain.actions:  # a copy made by expand_either for a strict planner
                name = base_action_name(name)
            if name in LEARNING_ACTIONS:
                out.append(PlanStep(name, tuple(self.base_name(a) for a in args), "learning"))
            else:
                out.append(PlanStep(name, tuple(args), "base"))
        return out


# --------------------------------------------------------------------------------------------


def _param_admits(dom: ast.Domain, param_type: str | tuple[str, ...], t: str) -> bool:
    return dom.is_subtype(t, param_type)


def _literal_types(action: ast.Action, lit: ast.Literal) -> str | tuple[str, ...] | None:
    """The type of the (single) argument of a unary literal, from the action's variables."""
    arg = lit.atom.args[0]
    scopes = list(action.params)

    def walk(e: ast.Effect, bound: list[ast.TypedName]) -> Iterable[tuple[ast.Literal, list[ast.TypedName]]]:
        if isinstance(e, ast.Literal):
            yield e, bound
        elif isinstance(e, ast.AndEffect):
            for p in e.parts:
                yield from walk(p, bound)
        elif isinstance(e, ast.When):
            yield from walk(e.effect, bound)
        elif isinstance(e, ast.ForallEffect):
            yield from walk(e.effect, bound + list(e.params))

    for l, bound in walk(action.effect, scopes):
        if l is lit:
            for v in reversed(bound):
                if v.name == arg:
                    return v.type
    return None


def check_learnability(dom: ast.Domain, pairs: Iterable[Pair]) -> None:
    """Each pair needs an operator that makes p true and one that makes it false for type t."""
    problems: list[tuple[str, str, str]] = []
    types = dom.all_types()
    for pair in pairs:
        t, p = pair.type, pair.prop
        if t not in types:
            problems.append((t, p, f"type {t!r} is not declared in domain {dom.name!r}"))
            continue
        pd = dom.predicates.get(p)
        if pd is None or pd.arity != 1:
            problems.append((t, p, f"property {p!r} is not a unary predicate of domain {dom.name!r}"))
            continue
        if not _param_admits(dom, pd.params[0].type, t):
            problems.append((t, p, f"predicate {p!r} takes {pd.params[0].type}, not {t}"))
            continue
        makes: dict[bool, list[str]] = {True: [], False: []}
        for a in dom.actions.values():
            for lit in ast.effect_literals(a.effect):
                if lit.atom.pred != p:
                    continue
                lt = _literal_types(a, lit)
                if lt is not None and _param_admits(dom, lt, t):
                    makes[lit.positive].append(a.name)
        missing = [word for word, ok in (("true", makes[True]), ("false", makes[False])) if not ok]
        if missing:
            why = f"no operator makes {p} {' or '.join(missing)} for every object of type {t}"
            below = _subtype_makers(dom, p, t, [w == "true" for w in missing])
            if below:
                why += "; " + "; ".join(below) + f": give the pair for the subtype, or an operator for all of {t}"
            problems.append((t, p, why))
    if problems:
        raise LearnabilityError(problems)


def _subtype_makers(dom: ast.Domain, p: str, t: str, values: list[bool]) -> list[str]:
    """Operators that make ``p`` take a value for some strict subtypes of ``t`` (said in the error)."""
    out = []
    subs = [s for s in sorted(dom.all_types()) if s != t and dom.is_subtype(s, t)]
    for value in values:
        for a in dom.actions.values():
            for lit in ast.effect_literals(a.effect):
                if lit.atom.pred != p or lit.positive != value:
                    continue
                lt = _literal_types(a, lit)
                held = [s for s in subs if lt is not None and _param_admits(dom, lt, s)]
                if held:
                    out.append(f"{a.name} makes it {'true' if value else 'false'} for {', '.join(held)}")
    return out


def _add_known(e: ast.Effect, props: set[str], value: dict[tuple[str, bool], str]) -> ast.Effect:
    if isinstance(e, ast.Literal):
        if e.atom.pred in props and len(e.atom.args) == 1:
            x = e.atom.args[0]
            p = e.atom.pred
            yes, no = value[(p, e.positive)], value[(p, not e.positive)]
            return ast.AndEffect(
                (e, ast.Literal(ast.Atom("known", (x, yes)), True), ast.Literal(ast.Atom("known", (x, no)), False))
            )
        return e
    if isinstance(e, ast.AndEffect):
        return ast.AndEffect(tuple(_add_known(p, props, value) for p in e.parts))
    if isinstance(e, ast.When):
        return ast.When(e.cond, _add_known(e.effect, props, value))
    if isinstance(e, ast.ForallEffect):
        return ast.ForallEffect(e.params, _add_known(e.effect, props, value))
    raise TypeError(e)


def _exclusive_pred(e: ast.Effect) -> str | None:
    """P when ``e`` is ``forall (?x) (when (P ?x) (not (P ?x)))``."""
    if (
        isinstance(e, ast.ForallEffect)
        and len(e.params) == 1
        and isinstance(e.effect, ast.When)
        and isinstance(e.effect.cond, ast.Atom)
        and isinstance(e.effect.effect, ast.Literal)
    ):
        v = e.params[0].name
        c, l = e.effect.cond, e.effect.effect
        if c.args == (v,) and l.atom.pred == c.pred and l.atom.args == (v,) and not l.positive:
            return c.pred
    return None


def _flatten(e: ast.Effect) -> list[ast.Effect]:
    if isinstance(e, ast.AndEffect):
        return [x for p in e.parts for x in _flatten(p)]
    return [e]


def _conj(*cs: ast.Condition) -> ast.Condition:
    parts: list[ast.Condition] = []
    for c in cs:
        parts.extend(c.parts if isinstance(c, ast.And) else [c])
    return ast.And(tuple(parts))


def _make_exclusive(dom: ast.Domain) -> tuple[dict[str, ast.Action], list[str], list[str]]:
    """Replace exclusive forall/when effects by a free flag and a release action."""
    excl: set[str] = set()
    for a in dom.actions.values():
        for part in _flatten(a.effect):
            p = _exclusive_pred(part)
            if p is not None:
                excl.add(p)
    actions: dict[str, ast.Action] = {}
    for a in dom.actions.values():
        parts = _flatten(a.effect)
        kept = [x for x in parts if _exclusive_pred(x) not in excl]
        pre, extra = a.precondition, []
        touched = {
            l.atom.pred: l.positive for l in ast.effect_literals(ast.AndEffect(tuple(kept))) if l.atom.pred in excl
        }
        for p in excl:
            cleared = any(_exclusive_pred(x) == p for x in parts)
            if touched.get(p) is True:
                pre = _conj(pre, ast.Atom(f"free_{p}", ()))
                extra.append(ast.Literal(ast.Atom(f"free_{p}", ()), False))
            elif cleared:
                pre = _conj(pre, ast.Atom(f"free_{p}", ()))
            elif touched.get(p) is False:
                extra.append(ast.Literal(ast.Atom(f"free_{p}", ()), True))
        actions[a.name] = ast.Action(a.name, a.params, pre, ast.AndEffect(tuple([*kept, *extra])), a.loc)
    release = []
    for p in sorted(excl):
        pt = dom.predicates[p].params[0].type
        name = f"release_{p}"
        actions[name] = ast.Action(
            name,
            (ast.TypedName("?x", pt),),
            ast.Atom(p, ("?x",)),
            ast.AndEffect((ast.Literal(ast.Atom(p, ("?x",)), False), ast.Literal(ast.Atom(f"free_{p}", ()), True))),
        )
        release.append(name)
    return actions, sorted(excl), release


def compile_learning_domain(
    base: ast.Domain,
    pairs: Iterable[Pair],
    encoding: str = "fast",
    explored_for: str = "pair",
    close_to: str = "close_to",
) -> CompiledDomain:
    """Extend ``base`` with the learning predicates, actions and goal for ``pairs``.

    Raises:
        LearnabilityError: a pair has no operator making its property true, or false.
        NameClashError: an added name is already used by the base domain.
        ConfigError: an unknown encoding or explored_for mode.
    """
    given = list(pairs)
    pairs = tuple(sorted(set(given)))
    if len(pairs) != len(given):
        dup = next(p for p in given if given.count(p) > 1)
        raise ConfigError(f"pair {dup} is given twice (--pairs)")
    if encoding not in ENCODINGS:
        raise ConfigError(f"unknown encoding {encoding!r}: use one of {', '.join(ENCODINGS)} (--encoding)")
    if explored_for not in EXPLORED_FOR_MODES:
        raise ConfigError(f"unknown explored_for mode {explored_for!r}: use 'pair' or 'type' (--explored-for)")
    if not pairs:
        raise ConfigError("no (type, property) pairs given (--pairs)")
    cp = base.predicates.get(close_to)
    if cp is None or cp.arity != 1:
        unary = sorted(n for n, pd in base.predicates.items() if pd.arity == 1)
        raise PDDLError(
            f"the base domain needs a unary proximity predicate {close_to!r} for observe's "
            f"precondition; name yours with --close-to (close_to= in Python, [domain].close_to "
            f"in a config); its unary predicates: {', '.join(unary) or 'none'}",
            base.source,
        )
    check_learnability(base, pairs)

    fast = encoding == "fast"
    tpre, ppre = ("t_", "p_") if fast else ("", "")
    types = sorted({p.type for p in pairs})
    props = sorted({p.prop for p in pairs})
    type_const = {t: f"{tpre}{t}" for t in types}
    value_const = {}
    for p in props:
        value_const[(p, True)] = f"{ppre}{p}"
        value_const[(p, False)] = f"{ppre}not_{p}"

    new_preds = {
        "has_type": ast.Predicate("has_type", (ast.TypedName("?o", "object"), ast.TypedName("?t", TYPE_META))),
        "known": ast.Predicate("known", (ast.TypedName("?o", "object"), ast.TypedName("?v", VALUE_META))),
        "viewed": ast.Predicate(
            "viewed", (ast.TypedName("?o", "object"), ast.TypedName("?t", TYPE_META), ast.TypedName("?v", VALUE_META))
        ),
        "sufficient_obs": ast.Predicate(
            "sufficient_obs", (ast.TypedName("?t", TYPE_META), ast.TypedName("?v", VALUE_META))
        ),
        "learned": ast.Predicate(
            "learned",
            (ast.TypedName("?t", TYPE_META), ast.TypedName("?v", VALUE_META), ast.TypedName("?w", VALUE_META)),
        ),
        "explored_for": ast.Predicate(
            "explored_for",
            (ast.TypedName("?t", TYPE_META),) + ((ast.TypedName("?v", VALUE_META),) if explored_for == "pair" else ()),
        ),
    }
    if fast:
        new_preds["all_viewed"] = ast.Predicate(
            "all_viewed", (ast.TypedName("?t", TYPE_META), ast.TypedName("?v", VALUE_META))
        )
        new_preds["done"] = ast.Predicate("done", (ast.TypedName("?t", TYPE_META), ast.TypedName("?v", VALUE_META)))

    base_actions = dict(base.actions)
    exclusive: list[str] = []
    aux: list[str] = []
    if fast:
        base_actions, exclusive, aux = _make_exclusive(base)
        for p in exclusive:
            new_preds[f"free_{p}"] = ast.Predicate(f"free_{p}", ())

    new_consts = [ast.TypedName(c, TYPE_META) for c in type_const.values()] + [
        ast.TypedName(c, VALUE_META) for c in value_const.values()
    ]

    # clash check
    clashes: list[tuple[str, str]] = []
    for t in (TYPE_META, VALUE_META):
        if t in base.all_types():
            clashes.append(("type", t))
    base_consts = {c.name for c in base.constants}
    seen_consts: set[str] = set()
    for c in new_consts:
        if c.name in base_consts or c.name in seen_consts:
            clashes.append(("constant", c.name))
        seen_consts.add(c.name)
    for p in new_preds:
        if p in base.predicates:
            clashes.append(("predicate", p))
    for a in (*LEARNING_ACTIONS, *aux):
        if a in base.actions:
            clashes.append(("action", a))
    if clashes:
        raise NameClashError(clashes)

    # observe's object is typed as the proximity predicate's argument, so that every atom is well typed
    # (FF refuses (close_to ?o) for an ?o of type object when close_to takes item)
    par_o, par_t, par_v, par_w = (
        ast.TypedName("?o", cp.params[0].type),
        ast.TypedName("?t", TYPE_META),
        ast.TypedName("?v", VALUE_META),
        ast.TypedName("?w", VALUE_META),
    )
    actions: dict[str, ast.Action] = {
        n: ast.Action(a.name, a.params, a.precondition, _add_known(a.effect, set(props), value_const), a.loc)
        for n, a in base_actions.items()
    }
    actions["observe"] = ast.Action(
        "observe",
        (par_o, par_t, par_v),
        ast.And(
            (
                ast.Not(ast.Atom("viewed", ("?o", "?t", "?v"))),
                ast.Atom(close_to, ("?o",)),
                ast.Atom("known", ("?o", "?v")),
                ast.Atom("has_type", ("?o", "?t")),
            )
        ),
        ast.AndEffect(
            (ast.Literal(ast.Atom("viewed", ("?o", "?t", "?v"))), ast.Literal(ast.Atom("sufficient_obs", ("?t", "?v"))))
        ),
    )
    if fast:
        explore_pre: ast.Condition = ast.And(
            (ast.Atom("all_viewed", ("?t", "?v")), ast.Not(ast.Atom("sufficient_obs", ("?t", "?v"))))
        )
    else:
        x = ast.TypedName("?x", "object")
        explore_pre = ast.And(
            (
                ast.Forall((x,), ast.Imply(ast.Atom("has_type", ("?x", "?t")), ast.Atom("viewed", ("?x", "?t", "?v")))),
                ast.Not(ast.Atom("sufficient_obs", ("?t", "?v"))),
            )
        )
    eargs = ("?t", "?v") if explored_for == "pair" else ("?t",)
    actions["explore_for"] = ast.Action(
        "explore_for", (par_t, par_v), explore_pre, ast.AndEffect((ast.Literal(ast.Atom("explored_for", eargs)),))
    )
    actions["train"] = ast.Action(
        "train",
        (par_t, par_v, par_w),
        ast.And((ast.Atom("sufficient_obs", ("?t", "?v")), ast.Atom("sufficient_obs", ("?t", "?w")))),
        ast.AndEffect((ast.Literal(ast.Atom("learned", ("?t", "?v", "?w"))),)),
    )

    # goal
    goal_parts: list[ast.Condition] = []
    for pair in pairs:
        tc, yes, no = type_const[pair.type], value_const[(pair.prop, True)], value_const[(pair.prop, False)]
        disjuncts: list[ast.Condition] = [ast.Atom("learned", (tc, yes, no))]
        if explored_for == "pair":
            disjuncts += [ast.Atom("explored_for", (tc, yes)), ast.Atom("explored_for", (tc, no))]
        else:
            disjuncts.append(ast.Atom("explored_for", (tc,)))
        if fast:
            for i, d in enumerate(disjuncts):
                name = f"reach_{pair.type}_{pair.prop}_{i}"
                if name in base.actions:
                    raise NameClashError([("action", name)])
                actions[name] = ast.Action(name, (), d, ast.AndEffect((ast.Literal(ast.Atom("done", (tc, yes))),)))
                aux.append(name)
            goal_parts.append(ast.Atom("done", (tc, yes)))
        else:
            goal_parts.append(ast.Or(tuple(disjuncts)))
    goal = ast.And(tuple(goal_parts))

    reqs = set(base.requirements) | {":strips", ":typing", ":negative-preconditions"}
    if not fast:
        reqs |= {":universal-preconditions", ":disjunctive-preconditions"}
    elif not any(isinstance(x, (ast.When, ast.ForallEffect)) for a in actions.values() for x in _flatten(a.effect)):
        reqs.discard(":conditional-effects")
    types_map = dict(base.types)
    types_map[TYPE_META] = "object"
    types_map[VALUE_META] = "object"
    dom = ast.Domain(
        name=f"{base.name}_learning",
        requirements=tuple(sorted(reqs)),
        types=types_map,
        constants=tuple(base.constants) + tuple(new_consts),
        predicates={**base.predicates, **new_preds},
        actions=actions,
        source=base.source,
    )
    added = {
        "types": [TYPE_META, VALUE_META],
        "constants": [c.name for c in new_consts],
        "predicates": list(new_preds),
        "actions": list(LEARNING_ACTIONS),
        "auxiliary_actions": aux,
        "known_effects_on": sorted(
            a.name for a in base.actions.values() if any(l.atom.pred in props for l in ast.effect_literals(a.effect))
        ),
    }
    return CompiledDomain(
        dom, base, pairs, encoding, explored_for, close_to, type_const, value_const, tuple(exclusive), goal, added
    )
