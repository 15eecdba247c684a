"""Read typed PDDL domains and problems into :mod:`palop.pddl.ast`.

Supports STRIPS, typing (``either`` too), constants, negative and disjunctive conditions,
equality, ``imply``, ``forall``/``exists`` in conditions, and ``forall``/``when`` in effects.
Every error carries file, line and column.
"""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import ConfigError, PDDLError
from . import ast
from .sexpr import SAtom, SExpr, SList, parse_sexprs

__all__ = ["parse_domain", "parse_problem", "read_domain", "read_problem"]

# what :adl stands for (PDDL 2.1), and every requirement palop reads
_ADL = frozenset(
    {
        ":strips",
        ":typing",
        ":negative-preconditions",
        ":disjunctive-preconditions",
        ":equality",
        ":existential-preconditions",
        ":universal-preconditions",
        ":conditional-effects",
    }
)
_SUPPORTED_REQUIREMENTS = {*_ADL, ":quantified-preconditions", ":adl"}


# PDDL's names: a letter, then letters, digits, '-' and '_' (text is lower-cased by then). Names
# become file names later (models, crops), so nothing else gets through: no path, no non-ASCII.
_NAME = re.compile(r"[a-z][a-z0-9_-]*")


def _err(msg: str, node: SExpr | None, file: str | None) -> PDDLError:
    if node is None:
        return PDDLError(msg, file)
    return PDDLError(msg, node.loc.file or file, node.loc.line, node.loc.column)


class _Reader:
    def __init__(self, file: str | None) -> None:
        self.file = file

    def err(self, msg: str, node: SExpr | None) -> PDDLError:
        return _err(msg, node, self.file)

    def word(self, node: SExpr, what: str) -> str:
        if not isinstance(node, SAtom):
            raise self.err(f"expected {what}, found a parenthesised list", node)
        return node.text

    def name(self, node: SExpr, what: str, variable: bool = False) -> str:
        """A word that must be a PDDL name (a variable: '?' and a name)."""
        w = self.word(node, what)
        bare = w[1:] if variable and w.startswith("?") else w
        if not _NAME.fullmatch(bare):
            raise self.err(f"{w!r} is not a valid {what}: a name is a letter, then letters, digits, '-' or '_'", node)
        return w

    def lst(self, node: SExpr, what: str) -> SList:
        if not isinstance(node, SList):
            raise self.err(f"expected {what} in parentheses, found {node.text!r}", node)
        return node

    def head(self, node: SList) -> str:
        if not node.items:
            raise self.err("empty list '()' where an expression was expected", node)
        h = node.items[0]
        if not isinstance(h, SAtom):
            raise self.err("expected a keyword or name at the start of this list", h)
        return h.text

    # typed lists -------------------------------------------------------------------------
    def typed_list(self, items: list[SExpr], variables: bool, either_ok: bool = True) -> list[ast.TypedName]:
        out: list[ast.TypedName] = []
        pending: list[SAtom] = []
        i = 0
        while i < len(items):
            it = items[i]
            if isinstance(it, SAtom) and it.text == "-":
                if not pending:
                    raise self.err("'-' with no name before it", it)
                if i + 1 >= len(items):
                    raise self.err("'-' must be followed by a type", it)
                tnode = items[i + 1]
                if isinstance(tnode, SList):
                    if self.head(tnode) != "either" or not either_ok:
                        raise self.err("a type is a name or (either TYPE ...)", tnode)
                    types = tuple(self.name(x, "type name") for x in tnode.items[1:])
                    if not types:
                        raise self.err("(either) needs at least one type", tnode)
                    t: str | tuple[str, ...] = types if len(types) > 1 else types[0]
                else:
                    t = self.name(tnode, "type name")
                out.extend(ast.TypedName(p.text, t, p.loc) for p in pending)
                pending = []
                i += 2
                continue
            w = self.name(it, "variable" if variables else "name", variable=variables)
            if variables and not ast.is_variable(w):
                raise self.err(f"expected a variable starting with '?', found {w!r}", it)
            if not variables and ast.is_variable(w):
                raise self.err(f"expected a name, found the variable {w!r}", it)
            pending.append(it)  # type: ignore[arg-type]
            i += 1
        out.extend(ast.TypedName(p.text, "object", p.loc) for p in pending)
        seen: set[str] = set()
        for tn, node in zip(out, [x for x in items if isinstance(x, SAtom) and x.text != "-"]):
            if tn.name in seen:
                raise self.err(f"{tn.name!r} is declared twice in this list", node)
            seen.add(tn.name)
        return out

    # conditions ---------------------------------------------------------------------------
    def atom(self, node: SList, scope: set[str]) -> ast.Atom:
        pred = self.head(node)
        if pred != "=":
            self.name(node.items[0], "predicate name")
        args = []
        for a in node.items[1:]:
            w = self.name(a, "term", variable=True)
            if ast.is_variable(w) and w not in scope:
                raise self.err(f"variable {w!r} is not bound here", a)
            args.append(w)
        return ast.Atom(pred, tuple(args), node.loc)

    def condition(self, node: SExpr, scope: set[str]) -> ast.Condition:
        n = self.lst(node, "a condition")
        if not n.items:
            return ast.TRUE
        h = self.head(n)
        rest = n.items[1:]
        if h == "and":
            return ast.And(tuple(self.condition(x, scope) for x in rest))
        if h == "or":
            return ast.Or(tuple(self.condition(x, scope) for x in rest))
        if h == "not":
            if len(rest) != 1:
                raise self.err("(not ...) takes exactly one condition", n)
            return ast.Not(self.condition(rest[0], scope))
        if h == "imply":
            if len(rest) != 2:
                raise self.err("(imply A B) takes exactly two conditions", n)
            return ast.Imply(self.condition(rest[0], scope), self.condition(rest[1], scope))
        if h in ("forall", "exists"):
            if len(rest) != 2:
                raise self.err(f"({h} (VARS) CONDITION) takes a variable list and a condition", n)
            params = tuple(self.typed_list(self.lst(rest[0], "a variable list").items, True))
            inner = self.condition(rest[1], scope | {p.name for p in params})
            return ast.Forall(params, inner) if h == "forall" else ast.Exists(params, inner)
        if h in ("when", "increase", "decrease", "assign", "either"):
            raise self.err(f"{h!r} is not allowed in a condition", n)
        return self.atom(n, scope)

    # effects ------------------------------------------------------------------------------
    def effect(self, node: SExpr, scope: set[str]) -> ast.Effect:
        n = self.lst(node, "an effect")
        if not n.items:
            return ast.AndEffect(())
        h = self.head(n)
        rest = n.items[1:]
        if h == "and":
            return ast.AndEffect(tuple(self.effect(x, scope) for x in rest))
        if h == "not":
            if len(rest) != 1:
                raise self.err("(not ...) takes exactly one atom", n)
            inner = self.lst(rest[0], "an atom")
            return ast.Literal(self.atom(inner, scope), positive=False)
        if h == "when":
            if len(rest) != 2:
                raise self.err("(when CONDITION EFFECT) takes a condition and an effect", n)
            return ast.When(self.condition(rest[0], scope), self.effect(rest[1], scope))
        if h == "forall":
            if len(rest) != 2:
                raise self.err("(forall (VARS) EFFECT) takes a variable list and an effect", n)
            params = tuple(self.typed_list(self.lst(rest[0], "a variable list").items, True))
            return ast.ForallEffect(params, self.effect(rest[1], scope | {p.name for p in params}))
        if h in ("or", "imply", "exists"):
            raise self.err(f"{h!r} is not allowed in an effect", n)
        if h in ("increase", "decrease", "assign", "scale-up", "scale-down"):
            raise self.err(f"numeric effect {h!r} is not supported", n)
        return ast.Literal(self.atom(n, scope), positive=True)


def _check_define(r: _Reader, exprs: list[SExpr], kind: str) -> SList:
    if not exprs:
        raise PDDLError(f"no PDDL {kind} found: the text is empty", r.file, 1, 1)
    top = exprs[0]
    if len(exprs) > 1:
        raise r.err(f"text after the end of the {kind} definition", exprs[1])
    top = r.lst(top, "(define ...)")
    if r.head(top) != "define":
        raise r.err(f"a {kind} starts with (define ...)", top)
    if len(top.items) < 2:
        raise r.err(f"(define ...) needs ({kind} NAME)", top)
    header = r.lst(top.items[1], f"({kind} NAME)")
    if r.head(header) != kind or len(header.items) != 2:
        raise r.err(f"expected ({kind} NAME) here", header)
    return top


def parse_domain(text: str, file: str | None = None) -> ast.Domain:
    """Parse domain text. Raises :class:`PDDLError` with a location on malformed input."""
    r = _Reader(file)
    top = _check_define(r, parse_sexprs(text, file), "domain")
    name = r.name(r.lst(top.items[1], "").items[1], "domain name")
    dom = ast.Domain(name=name, source=file)
    seen_sections: set[str] = set()
    for sec in top.items[2:]:
        s = r.lst(sec, "a domain section such as (:predicates ...)")
        key = r.head(s)
        if key in seen_sections and key != ":action":
            raise r.err(f"section {key} appears twice", s)
        seen_sections.add(key)
        body = s.items[1:]
        if key == ":requirements":
            reqs = tuple(r.word(x, "a requirement") for x in body)
            for x, q in zip(body, reqs):
                if q not in _SUPPORTED_REQUIREMENTS:
                    raise r.err(
                        f"requirement {q} is not supported (supported: {' '.join(sorted(_SUPPORTED_REQUIREMENTS))})", x
                    )
            dom.requirements = reqs
        elif key == ":types":
            for tn in r.typed_list(body, variables=False, either_ok=False):
                if tn.name == "object":
                    continue
                dom.types[tn.name] = tn.type  # type: ignore[assignment]
            for _t, parent in list(dom.types.items()):
                if parent != "object" and parent not in dom.types:
                    dom.types.setdefault(parent, "object")
            for t in dom.types:
                seen, cur = [t], t
                while cur in dom.types and dom.types[cur] != "object":
                    cur = dom.types[cur]
                    if cur in seen:
                        decl = next((x for x in body if isinstance(x, SAtom) and x.text == t), s)
                        chain = " - ".join([*seen[seen.index(cur) :], cur])
                        raise r.err(f"the type hierarchy has a cycle: {chain}", decl)
                    seen.append(cur)
        elif key == ":constants":
            dom.constants = tuple(r.typed_list(body, variables=False))
        elif key == ":predicates":
            for p in body:
                pl = r.lst(p, "a predicate declaration (NAME ?x - TYPE ...)")
                pname = r.head(pl)
                r.name(pl.items[0], "predicate name")
                if pname in dom.predicates:
                    raise r.err(f"predicate {pname!r} is declared twice", pl)
                dom.predicates[pname] = ast.Predicate(pname, tuple(r.typed_list(pl.items[1:], True)))
        elif key == ":action":
            act = _parse_action(r, s)
            if act.name in dom.actions:
                raise r.err(f"action {act.name!r} is declared twice", s)
            dom.actions[act.name] = act
        elif key in (":functions", ":derived", ":durative-action"):
            raise r.err(f"section {key} is not supported", s)
        else:
            raise r.err(f"unknown domain section {key!r}", s)
    _check_domain(r, dom, top)
    _warn_requirements(r, dom, top)
    return dom


def _parse_action(r: _Reader, s: SList) -> ast.Action:
    if len(s.items) < 2:
        raise r.err("(:action NAME ...) needs a name", s)
    name = r.name(s.items[1], "action name")
    params: tuple[ast.TypedName, ...] = ()
    pre: ast.Condition = ast.TRUE
    eff: ast.Effect = ast.AndEffect(())
    items = s.items[2:]
    if len(items) % 2:
        raise r.err(f"action {name!r}: keywords and values must come in pairs", s)
    for k, v in zip(items[0::2], items[1::2]):
        kw = r.word(k, ":parameters, :precondition or :effect")
        if kw == ":parameters":
            params = tuple(r.typed_list(r.lst(v, "a parameter list").items, True))
        elif kw == ":precondition":
            pre = r.condition(v, {p.name for p in params})
        elif kw == ":effect":
            eff = r.effect(v, {p.name for p in params})
        else:
            raise r.err(f"unknown action keyword {kw!r} (expected :parameters, :precondition, :effect)", k)
    return ast.Action(name, params, pre, eff, loc=s.loc)


def _at(r: _Reader, msg: str, loc) -> PDDLError:
    if loc is None:
        return PDDLError(msg, r.file)
    return PDDLError(msg, loc.file or r.file, loc.line, loc.column)


def _check_domain(r: _Reader, dom: ast.Domain, top: SList) -> None:
    """Check that predicates used exist with the right arity and that types are declared."""
    types = dom.all_types()

    def check_type(tn, where: str) -> None:
        for x in tn.type if isinstance(tn.type, tuple) else (tn.type,):
            if x not in types:
                raise _at(r, f"{where}: unknown type {x!r}", tn.loc)

    names = {c.name for c in dom.constants}
    const_types = {c.name: ast.type_set(c.type) for c in dom.constants}
    for c in dom.constants:
        check_type(c, f"constant {c.name!r}")
    for p in dom.predicates.values():
        for a in p.params:
            check_type(a, f"predicate {p.name!r}")
    for act in dom.actions.values():
        for prm in act.params:
            check_type(prm, f"action {act.name!r}")
        scoped = _scoped_atoms(act)  # every atom: precondition, effects, and the conditions of `when`
        for at, _ in scoped:
            for t in at.args:
                if not t.startswith("?") and t not in names:
                    raise _at(r, f"action {act.name!r}: {t!r} is not a declared constant", at.loc)
            if at.pred == "=":
                if len(at.args) != 2:
                    raise _at(r, f"action {act.name!r}: (= a b) takes two terms", at.loc)
                continue
            pd = dom.predicates.get(at.pred)
            if pd is None:
                raise _at(r, f"action {act.name!r}: undeclared predicate {at.pred!r}", at.loc)
            if pd.arity != len(at.args):
                raise _at(
                    r, f"action {act.name!r}: {at.pred!r} takes {pd.arity} arguments, given {len(at.args)}", at.loc
                )
        for at, scope in scoped:
            if at.pred != "=":
                _check_args(r, dom, at, scope, const_types, f"action {act.name!r}")


def _scoped_atoms(act) -> list[tuple[ast.Atom, dict[str, tuple[str, ...]]]]:
    """Every atom of an action's precondition and effect with the types of the variables in scope."""
    out: list[tuple[ast.Atom, dict[str, tuple[str, ...]]]] = []
    top = {p.name: ast.type_set(p.type) for p in act.params}

    def cond(c, scope) -> None:
        if isinstance(c, ast.Atom):
            out.append((c, scope))
        elif isinstance(c, ast.Not):
            cond(c.cond, scope)
        elif isinstance(c, (ast.And, ast.Or)):
            for x in c.parts:
                cond(x, scope)
        elif isinstance(c, ast.Imply):
            cond(c.left, scope)
            cond(c.right, scope)
        elif isinstance(c, (ast.Forall, ast.Exists)):
            cond(c.cond, {**scope, **{p.name: ast.type_set(p.type) for p in c.params}})

    def eff(e, scope) -> None:
        if isinstance(e, ast.Literal):
            out.append((e.atom, scope))
        elif isinstance(e, ast.AndEffect):
            for x in e.parts:
                eff(x, scope)
        elif isinstance(e, ast.When):
            cond(e.cond, scope)
            eff(e.effect, scope)
        elif isinstance(e, ast.ForallEffect):
            eff(e.effect, {**scope, **{p.name: ast.type_set(p.type) for p in e.params}})

    cond(act.precondition, top)
    eff(act.effect, top)
    return out


def _check_args(r: _Reader, dom: ast.Domain, at: ast.Atom, scope: dict, named: dict, where: str) -> None:
    """Each argument's type must lie within the predicate's parameter type (what FF and VAL require)."""
    pd = dom.predicates[at.pred]
    for i, (arg, prm) in enumerate(zip(at.args, pd.params)):
        have = scope.get(arg) if ast.is_variable(arg) else named.get(arg)
        if have is None:
            continue  # an undeclared name is reported by the caller's own check
        bad = [t for t in have if not dom.is_subtype(t, prm.type)]
        if bad:
            want = prm.type if isinstance(prm.type, str) else f"(either {' '.join(prm.type)})"
            raise _at(
                r,
                f"{where}: argument {i + 1} of ({at.pred} {' '.join(at.args)}) is {arg} of type "
                f"{bad[0]!r}, but {at.pred!r} takes {want} there",
                at.loc,
            )


_IMPLIED = {
    ":adl": set(_ADL),
    ":quantified-preconditions": {":existential-preconditions", ":universal-preconditions"},
}


def _warn_requirements(r: _Reader, dom: ast.Domain, top: SList) -> None:
    """Warn (PDDLWarning) for each feature the domain uses without declaring its requirement.

    Real domains often omit requirements and palop reads them anyway; strict readers may not.
    """
    import warnings

    from ..errors import PDDLWarning

    have = set(dom.requirements)
    for q in list(have):
        have |= _IMPLIED.get(q, set())
    used: set[str] = set()
    if dom.types or any(p.type != "object" for p in dom.constants):
        used.add(":typing")

    def cond(c, in_pre: bool = True) -> None:
        if isinstance(c, ast.Not):
            if not isinstance(c.cond, ast.Atom) or c.cond.pred != "=":
                used.add(":negative-preconditions")
            cond(c.cond)
        elif isinstance(c, ast.Atom):
            if c.pred == "=":
                used.add(":equality")
        elif isinstance(c, ast.And):
            for x in c.parts:
                cond(x)
        elif isinstance(c, (ast.Or, ast.Imply)):
            used.add(":disjunctive-preconditions")
            for x in c.parts if isinstance(c, ast.Or) else (c.left, c.right):
                cond(x)
        elif isinstance(c, ast.Forall):
            used.add(":universal-preconditions")
            cond(c.cond)
        elif isinstance(c, ast.Exists):
            used.add(":existential-preconditions")
            cond(c.cond)

    def eff(e) -> None:
        if isinstance(e, ast.When):
            used.add(":conditional-effects")
            cond(e.cond)
            eff(e.effect)
        elif isinstance(e, ast.ForallEffect):
            used.add(":conditional-effects")
            eff(e.effect)
        elif isinstance(e, ast.AndEffect):
            for x in e.parts:
                eff(x)

    for a in dom.actions.values():
        cond(a.precondition)
        eff(a.effect)
    missing = sorted(used - have)
    if missing:
        warnings.warn(
            PDDLWarning(
                f"{r.file or '<string>'}:{top.loc.line}:{top.loc.column}: domain {dom.name!r} uses "
                f"{', '.join(missing)} without declaring it in :requirements (read anyway)"
            ),
            stacklevel=3,
        )


def parse_problem(text: str, file: str | None = None, domain: ast.Domain | None = None) -> ast.Problem:
    """Parse problem text; with ``domain``, also check names against it."""
    r = _Reader(file)
    top = _check_define(r, parse_sexprs(text, file), "problem")
    name = r.name(r.lst(top.items[1], "").items[1], "problem name")
    prob = ast.Problem(name=name, domain_name="", source=file)
    init: set[ast.Fact] = set()
    init_locs: dict[ast.Fact, object] = {}
    goal_node: SExpr | None = None
    for sec in top.items[2:]:
        s = r.lst(sec, "a problem section such as (:init ...)")
        key = r.head(s)
        body = s.items[1:]
        if key == ":domain":
            if len(body) != 1:
                raise r.err("(:domain NAME) takes one name", s)
            prob.domain_name = r.word(body[0], "a domain name")
        elif key == ":requirements":
            pass
        elif key == ":objects":
            prob.objects = tuple(r.typed_list(body, variables=False))
        elif key == ":init":
            for f in body:
                fl = r.lst(f, "a ground atom (PRED OBJ ...)")
                if r.head(fl) == "not":
                    continue  # closed world: a negative initial literal says nothing new
                if r.head(fl) == "=":
                    raise r.err("numeric fluents are not supported in :init", fl)
                if r.head(fl) != "=":
                    r.name(fl.items[0], "predicate name")
                args = tuple(r.name(x, "object name", variable=True) for x in fl.items[1:])
                for x, a in zip(fl.items[1:], args):
                    if ast.is_variable(a):
                        raise r.err(f"variable {a!r} in :init (facts are ground)", x)
                fact = (r.head(fl), *args)
                init.add(fact)
                init_locs[fact] = fl.loc
        elif key == ":goal":
            if len(body) != 1:
                raise r.err("(:goal CONDITION) takes one condition", s)
            goal_node = body[0]
            prob.goal = r.condition(body[0], set())
        elif key == ":metric":
            pass
        else:
            raise r.err(f"unknown problem section {key!r}", s)
    if not prob.domain_name:
        raise r.err("the problem does not name its (:domain NAME)", top)
    if goal_node is None:
        raise r.err("the problem has no (:goal ...)", top)
    prob.init = frozenset(init)
    if domain is not None:
        _check_problem(r, prob, domain, top, init_locs)
    return prob


def _check_problem(r: _Reader, prob: ast.Problem, dom: ast.Domain, top: SList, init_locs: dict) -> None:
    from .ast import atoms_of

    if prob.domain_name != dom.name:
        raise r.err(f"the problem is for domain {prob.domain_name!r}, not {dom.name!r}", top)
    types = dom.all_types()
    names = {c.name for c in dom.constants}
    obj_types = {c.name: ast.type_set(c.type) for c in dom.constants}
    for o in prob.objects:
        for t in o.type if isinstance(o.type, tuple) else (o.type,):
            if t not in types:
                raise _at(r, f"object {o.name!r} has unknown type {t!r}", o.loc)
        names.add(o.name)
        obj_types[o.name] = ast.type_set(o.type)
    for f in sorted(prob.init, key=lambda f: (init_locs[f].line, init_locs[f].column)):
        loc = init_locs[f]
        pd = dom.predicates.get(f[0])
        if pd is None:
            raise _at(r, f"(:init): undeclared predicate {f[0]!r}", loc)
        if pd.arity != len(f) - 1:
            raise _at(r, f"(:init): {f[0]!r} takes {pd.arity} arguments, given {len(f) - 1}", loc)
        for a in f[1:]:
            if a not in names:
                raise _at(r, f"(:init): unknown object {a!r} in ({' '.join(f)})", loc)
        _check_args(r, dom, ast.Atom(f[0], tuple(f[1:]), loc), {}, obj_types, "(:init)")
    for at, _ in atoms_of(prob.goal):
        if at.pred != "=" and at.pred not in dom.predicates:
            raise _at(r, f"(:goal): undeclared predicate {at.pred!r}", at.loc)
        for a in at.args:
            if not a.startswith("?") and a not in names:
                raise _at(r, f"(:goal): unknown object {a!r}", at.loc)
    goal_act = ast.Action("goal", (), prob.goal)
    for at, scope in _scoped_atoms(goal_act):
        if at.pred != "=" and dom.predicates[at.pred].arity == len(at.args):
            _check_args(r, dom, at, scope, obj_types, "(:goal)")


def read_domain(path: str | Path) -> ast.Domain:
    """Read and check a domain file; errors carry file, line and column."""
    from ..safeio import read_text

    p = Path(path)
    try:
        text = read_text(p, "domain file")
    except ConfigError as e:
        raise PDDLError(str(e).removeprefix(f"{p}: "), str(p)) from None
    return parse_domain(text, str(p))


def read_problem(path: str | Path, domain: ast.Domain | None = None) -> ast.Problem:
    """Read and check a problem file against its domain."""
    from ..safeio import read_text

    p = Path(path)
    try:
        text = read_text(p, "problem file")
    except ConfigError as e:
        raise PDDLError(str(e).removeprefix(f"{p}: "), str(p)) from None
    return parse_problem(text, str(p), domain)
