"""The symbolic demo that ``make run`` shows until the simulator-backed demo lands."""

from __future__ import annotations

from collections.abc import Callable

from .domains import domain_path, pairs_path
from .pddl import Pair, compile_learning_domain, read_domain, read_pairs
from .planning import Plan, make_planner, validate_plan

__all__ = ["symbolic_demo"]


def symbolic_demo(objects_per_type: int = 1, planner: str = "palop", echo: Callable[[str], None] = print) -> Plan:
    """Compile the household domain, plan for a few objects a type, and print the plan mapped back."""
    base = read_domain(domain_path("household"))
    pairs = [
        p
        for p in read_pairs(pairs_path("household"))
        if p in {Pair("television", "toggled"), Pair("cup", "dirty"), Pair("fridge", "is_open")}
    ]
    c = compile_learning_domain(base, pairs)
    echo(f"compiled {base.name} for {len(pairs)} pairs: " + ", ".join(str(p) for p in pairs))
    objs = {f"{p.type}{i}": p.type for p in pairs for i in range(objects_per_type)}
    facts = {("has_type", o, c.type_const[t]) for o, t in objs.items()}
    prob = c.problem(objs, facts)
    r = make_planner(planner).plan(c.domain, prob, 30)
    if not isinstance(r, Plan):
        raise RuntimeError(f"demo problem not solved: {r}")
    validate_plan(c.domain, prob, r.steps)
    echo(f"plan ({planner}, {r.seconds * 1000:.0f} ms, validated):")
    for i, step in enumerate(c.map_plan(r.steps), 1):
        echo(f"  {i:2d}. {step}   [{step.kind}]")
    return r
