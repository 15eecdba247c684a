"""What palop writes loads unchanged in Fast Downward's driver and passes palop's own type check."""

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from palop.cli import app
from palop.domains import domain_path, pairs_path
from palop.errors import PDDLError
from palop.pddl import compile_learning_domain, read_domain, read_pairs, read_problem, write_problem
from palop.pddl.parser import parse_domain
from palop.planning.fast_downward import fd_root, parse_plan

runner = CliRunner()

WORKSHOP = """
(define (domain workshop)
  (:requirements :strips :typing :negative-preconditions)
  (:types tool part - item  jar - part  drill saw - tool  item)
  (:predicates (at_bench ?x - item) (sharp ?t - tool) (sealed ?j - jar) (cracked ?p - part))
  (:action walk :parameters (?x - item) :precondition (not (at_bench ?x)) :effect (at_bench ?x))
  (:action hone :parameters (?t - (either drill saw)) :precondition (at_bench ?t) :effect (sharp ?t))
  (:action use :parameters (?t - tool) :precondition (and (at_bench ?t) (sharp ?t)) :effect (not (sharp ?t)))
  (:action seal :parameters (?j - jar) :precondition (at_bench ?j) :effect (sealed ?j))
  (:action pry_open :parameters (?j - jar) :precondition (at_bench ?j) :effect (and (not (sealed ?j)) (cracked ?j)))
  (:action glue :parameters (?p - part) :precondition (at_bench ?p) :effect (not (cracked ?p))))
"""


def _fd(domain: Path, problem: Path, cwd: Path, extra: tuple[str, ...] = ()) -> list[tuple[str, tuple[str, ...]]]:
    """Fast Downward's driver on the files, as a user runs it."""
    r = subprocess.run([sys.executable, str(fd_root() / "fast-downward.py"), "--alias", "lama-first",
                        str(domain), str(problem), *extra], cwd=cwd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-3000:]
    return parse_plan((cwd / "sas_plan").read_text())


@pytest.mark.parametrize("name, encoding", [("household", "fast"), ("household", "paper"), ("grid", "fast"),
                                            ("workshop", "fast"), ("workshop", "paper")])
def test_written_learning_domains_load_in_fast_downward(tmp_path, name, encoding):
    if name == "workshop":
        src = tmp_path / "workshop.pddl"
        src.write_text(WORKSHOP)
        pairs = tmp_path / "pairs.txt"
        pairs.write_text("drill sharp\njar sealed\n")
        args = [str(src), "--pairs", str(pairs), "--close-to", "at_bench"]
        base, ps, close = read_domain(src), read_pairs(pairs), "at_bench"
    else:
        args = [name]
        base, ps = read_domain(domain_path(name)), read_pairs(pairs_path(name))
        close = "near" if name == "grid" else "close_to"
    r = runner.invoke(app, ["extend", *args, "--encoding", encoding, "-o", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    written = tmp_path / "out" / "domain.pddl"
    text = written.read_text()
    assert "either" not in text
    dom = read_domain(written)  # palop's own reader, atoms type-checked
    c = compile_learning_domain(base, ps, encoding=encoding, close_to=close)
    t = ps[0].type
    prob = tmp_path / "problem.pddl"
    prob.write_text(write_problem(c.problem({f"{t}0": t}, {("has_type", f"{t}0", c.type_const[t])})))
    read_problem(prob, dom)
    # the paper's disjunctive goal over 38 pairs: FD's default normalisation multiplies it out (it
    # hangs); its documented option for disjunctions handles it
    extra = ("--translate-options", "--condition-normalization-strategy", "axiomatize_disjunctions") \
        if encoding == "paper" and name == "household" else ()
    steps = _fd(written, prob, tmp_path, extra)
    mapped = [s.name for s in c.map_plan(steps)]
    assert "observe" in mapped and "train" in mapped and all(n in c.domain.actions for n in mapped)


@pytest.mark.parametrize("text, message", [
    ("(define (domain d) (:requirements :typing) (:types a b) (:predicates (p ?x - a))"
     " (:action f :parameters (?y - b) :precondition (p ?y) :effect (p ?y)))",
     "argument 1 of \\(p \\?y\\) is \\?y of type 'b', but 'p' takes a"),
    ("(define (domain d) (:requirements :typing) (:types a) (:predicates (p ?x - a))"
     " (:action f :parameters (?y - object) :effect (forall (?z - object) (p ?z))))", "of type 'object'"),
])
def test_atoms_are_type_checked_with_their_place(text, message):
    with pytest.raises(PDDLError, match=message) as e:
        parse_domain(text, "d.pddl")
    assert e.value.line == 1 and e.value.column is not None


def test_init_and_goal_atoms_are_type_checked(tmp_path):
    dom = parse_domain("(define (domain d) (:requirements :typing) (:types a b) (:predicates (p ?x - a))"
                       " (:action f :parameters (?y - a) :effect (p ?y)))", "d.pddl")
    from palop.pddl.parser import parse_problem

    bad_init = "(define (problem q) (:domain d) (:objects x - b)\n (:init (p x)) (:goal (p x)))"
    with pytest.raises(PDDLError, match=r"\(:init\): argument 1 of \(p x\) is x of type 'b'") as e:
        parse_problem(bad_init, "q.pddl", dom)
    assert e.value.line == 2
    with pytest.raises(PDDLError, match=r"\(:goal\)"):
        parse_problem("(define (problem q) (:domain d) (:objects x - b) (:init) (:goal (p x)))", "q.pddl", dom)


def test_written_domains_declare_what_they_use(tmp_path):
    import warnings

    from palop.errors import PDDLWarning

    for name in ("household", "grid"):
        for enc in ("fast", "paper"):
            out = tmp_path / f"{name}-{enc}"
            assert runner.invoke(app, ["extend", name, "--encoding", enc, "-o", str(out)]).exit_code == 0
            with warnings.catch_warnings():
                warnings.simplefilter("error", PDDLWarning)
                read_domain(out / "domain.pddl")
    with pytest.warns(PDDLWarning, match="negative-preconditions"):
        parse_domain("(define (domain d) (:requirements :strips) (:predicates (p)) "
                     "(:action f :parameters () :precondition (not (p)) :effect (p)))", "w.pddl")


@pytest.mark.parametrize("text, message, where", [
    ("(define (domain d) (:types item - jar jar - item))", "cycle: item - jar - item", (1, 28)),
    ("(define (domain appröach))", "'appröach' is not a valid domain name", (1, 17)),
    ("(define (domain d) (:types ../../x))", "'../../x' is not a valid name", (1, 28)),
    ("(define (domain d) (:predicates (a/b ?x)))", "'a/b' is not a valid predicate name", (1, 34)),
    ("(define (domain d) (:predicates (p ?x)) (:action 1go :parameters (?x) :effect (p ?x)))",
     "'1go' is not a valid action name", (1, 50)),
    ("(define (domain d)\n  (:predicates (p ?x))\n  (:action a\n    :parameters (?x)\n    :effect (and (p ?x)\n"
     "  (:action b :parameters (?x) :effect (p ?x)))", "never closed", (5, 13)),
    ("(define (domain d) (:predicates (p)) (:action a :parameters () :precondition "
     + "(and " * 500 + "(p)" + ")" * 500 + " :effect (p)))", "nested deeper than 200", (1, None)),
])
def test_malformed_names_types_parens_and_depth_are_located(text, message, where):
    with pytest.raises(PDDLError, match=message) as e:
        parse_domain(text, "t.pddl")
    assert e.value.line == where[0] and (where[1] is None or e.value.column == where[1])


def test_repeated_pairs_and_subtype_operators_are_named(tmp_path):
    from palop.errors import ConfigError, LearnabilityError
    from palop.pddl import Pair, parse_pairs

    with pytest.raises(PDDLError, match="repeats line 1"):
        parse_pairs("cup dirty\ncup dirty\n", "p.txt")
    with pytest.raises(PDDLError, match="not a PDDL name"):
        parse_pairs("../x dirty\n", "p.txt")
    base = parse_domain(WORKSHOP, "w.pddl")
    with pytest.raises(ConfigError, match="given twice"):
        compile_learning_domain(base, [Pair("jar", "sealed"), Pair("jar", "sealed")], close_to="at_bench")
    with pytest.raises(LearnabilityError, match="pry_open makes it true for jar") as e:
        compile_learning_domain(base, [Pair("part", "cracked")], close_to="at_bench")
    assert "(part, cracked): no operator makes cracked true for every object of type part" in str(e.value)
