"""Read and write PDDL; the learning-domain compiler; problems from symbolic states."""

from .ast import Action, Atom, Domain, Fact, Problem, TypedName
from .compiler import CompiledDomain, PlanStep, check_learnability, compile_learning_domain
from .pairs import Pair, parse_pairs, read_pairs
from .parser import parse_domain, parse_problem, read_domain, read_problem
from .writer import write_domain, write_problem

__all__ = [
    "Action",
    "Atom",
    "Domain",
    "Fact",
    "Problem",
    "TypedName",
    "CompiledDomain",
    "PlanStep",
    "check_learnability",
    "compile_learning_domain",
    "Pair",
    "parse_pairs",
    "read_pairs",
    "parse_domain",
    "parse_problem",
    "read_domain",
    "read_problem",
    "write_domain",
    "write_problem",
]
