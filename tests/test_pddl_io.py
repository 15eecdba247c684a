import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from palop.errors import PDDLError
from palop.pddl import parse_domain, parse_problem, parse_pairs, write_domain, write_problem
from palop.pddl.ast import Forall, Imply, Or

from helpers import BASE, compiled

SMALL = """
(define (domain d) (:requirements :strips :typing :negative-preconditions :disjunctive-preconditions
   :universal-preconditions :conditional-effects)
  (:types box - thing thing)
  (:constants lid - thing)
  (:predicates (open ?x - box) (near ?x - thing))
  (:action a :parameters (?x - box)
    :precondition (and (or (near ?x) (not (open ?x))) (forall (?y - box) (imply (open ?y) (near ?y))))
    :effect (and (open ?x) (forall (?y - thing) (when (near ?y) (not (near ?y)))))))
"""


def test_parse_small_domain_features():
    d = parse_domain(SMALL, "small.pddl")
    assert d.types == {"box": "thing", "thing": "object"}
    a = d.actions["a"]
    parts = a.precondition.parts
    assert isinstance(parts[0], Or) and isinstance(parts[1], Forall) and isinstance(parts[1].cond, Imply)
    assert write_domain(parse_domain(write_domain(d))) == write_domain(d)


def test_disjunctive_goal_and_constants_named_like_types():
    c = compiled("paper")
    text = write_domain(c.domain)
    d = parse_domain(text)
    objs = {"cup0": "cup"}
    p = c.problem(objs, {("has_type", "cup0", "cup")})
    p2 = parse_problem(write_problem(p), domain=d)
    assert isinstance(p2.goal.parts[0], Or)
    assert "cup" in {k.name for k in d.constants} and "cup" in d.types


def test_round_trip_both_encodings():
    for enc in ("fast", "paper"):
        c = compiled(enc)
        text = write_domain(c.domain)
        assert write_domain(parse_domain(text)) == text


@pytest.mark.parametrize("text,line,col,words", [
    ("(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (q ?x) :effect (p ?x)))",
     1, 83, "undeclared predicate 'q'"),
    ("(define (domain d)\n  (:predicates (p ?x))\n  (:action a :parameters (?x) :effect (p ?y)))", 3, 42,
     "not bound"),
    ("(define (domain d)\n  (:predicates (p ?x))", 1, 1, "never closed"),
    ("(define (domain d))\n)", 2, 1, "unbalanced"),
    ("(define (domain d) (:types a - b) (:predicates (p ?x - c)))", 1, 51, "unknown type 'c'"),
    ("(define (domain d) (:requirements :fluents))", 1, 35, ":fluents"),
])
def test_errors_have_locations(text, line, col, words):
    with pytest.raises(PDDLError) as e:
        parse_domain(text, "x.pddl")
    assert e.value.file == "x.pddl"
    assert (e.value.line, e.value.column) == (line, col), str(e.value)
    assert words in str(e.value)


def test_problem_errors_have_locations():
    d = parse_domain(SMALL)
    bad = "(define (problem p) (:domain d)\n (:objects b - box)\n (:init (open b) (open c))\n (:goal (open b)))"
    with pytest.raises(PDDLError) as e:
        parse_problem(bad, "p.pddl", d)
    assert (e.value.line, e.value.column) == (3, 18) and "unknown object 'c'" in str(e.value)


def test_pairs_file_errors():
    assert len(parse_pairs("cup dirty\n# c\nbox is_open  # x\n")) == 2
    with pytest.raises(PDDLError) as e:
        parse_pairs("cup dirty\n  cup\n", "pairs.txt")
    assert (e.value.line, e.value.column) == (2, 3)
    with pytest.raises(PDDLError):
        parse_pairs("cup dirty\ncup dirty\n")


_household = write_domain(BASE)


@st.composite
def _mutations(draw):
    text = _household
    kind = draw(st.sampled_from(["delete", "insert", "replace", "truncate", "retype"]))
    i = draw(st.integers(0, len(text) - 1))
    if kind == "delete":
        j = draw(st.integers(i, min(len(text), i + 40)))
        return text[:i] + text[j:]
    if kind == "insert":
        s = draw(st.text(alphabet="()?- abc:;\n/.öé1", min_size=1, max_size=8))
        return text[:i] + s + text[i:]
    if kind == "replace":
        s = draw(st.sampled_from(["(", ")", "?z", "- nosuch", "(either)", ":foo", "(when)", "(not)", "../x", "a/b",
                                  "appröach", "9lives", "(and " * 300]))
        return text[:i] + s + text[i + 1:]
    if kind == "retype":  # a parameter's type swapped for another declared type: an ill-typed atom
        return text.replace("(?o - (either bottle bowl cup houseplant kettle mug pot))", "(?o - object)", 1)
    return text[:i]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_mutations())
def test_malformed_domains_raise_typed_errors(text):
    try:
        parse_domain(text, "m.pddl")
    except PDDLError as e:
        assert e.file == "m.pddl"
        if "cannot read" not in e.message:
            assert e.line is not None and e.column is not None, str(e)


def test_undeclared_predicate_in_a_when_condition_is_located():
    """A typo inside a conditional effect's condition is a PDDLError at its line, not a KeyError."""
    text = """(define (domain d)
  (:requirements :strips :typing :conditional-effects)
  (:types item)
  (:predicates (close_to ?o - item))
  (:action go
    :parameters (?o - item)
    :effect (and (forall (?x - item)
                   (when (c1lose_to ?x) (not (close_to ?x))))
                 (close_to ?o))))
"""
    with pytest.raises(PDDLError, match="undeclared predicate 'c1lose_to'") as err:
        parse_domain(text, "m.pddl")
    assert err.value.line == 8
