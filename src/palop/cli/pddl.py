"""Commands of the PDDL stages: the shipped domains, the learning-domain compiler, the planners."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import PalopError
from .common import app, fail, handled


def _pairs(domain, pairs: str | None):
    from ..domains import SHIPPED, pairs_path
    from ..pddl import read_pairs

    if pairs in (None, "all"):
        if domain.name in SHIPPED:
            return read_pairs(pairs_path(domain.name))
        raise PalopError("--pairs FILE is needed for a domain that palop does not ship")
    return read_pairs(pairs)


def _domain_arg(domain: str):
    from ..domains import SHIPPED, domain_path
    from ..pddl import read_domain

    return read_domain(domain_path(domain) if domain in SHIPPED and not Path(domain).exists() else domain)


@app.command()
@handled
def domains() -> None:
    """List the shipped base domains."""
    from ..domains import list_domains

    for name, d, p, doc in list_domains():
        typer.echo(f"{name:12s} {doc}\n{'':12s} domain: {d}\n{'':12s} pairs:  {p}")


@app.command()
@handled
def extend(
    domain: str = typer.Argument(..., help="base domain file, or a shipped domain's name"),
    pairs: str | None = typer.Option(
        None,
        "--pairs",
        help="pairs file (TYPE PROPERTY a line), TYPE:PROP,..., or 'all' (default: a shipped domain's pairs, all)",
    ),
    out: Path = typer.Option(..., "-o", "--out", help="directory to write the learning domain to"),
    problem: int = typer.Option(
        0,
        "--problem",
        min=0,
        max=10_000,
        help="also write DIR/problem.pddl: the learning problem with this many objects of each type (0: none, at most 10000)",
    ),
    encoding: str = typer.Option("fast", "--encoding", help="fast (planner-friendly) or paper"),
    explored_for: str = typer.Option("pair", "--explored-for", help="pair (default) or type (the paper's)"),
    close_to: str | None = typer.Option(
        None,
        "--close-to",
        help="the base domain's unary proximity predicate that observe "
        "requires (default: the shipped domain's, else close_to)",
    ),
) -> None:
    """Compile a base domain into the learning domain and write it to DIR/domain.pddl.

    --pairs defaults to the shipped domain's pairs file ('all'); a domain palop does not ship needs one.
    """
    from ..domains import SHIPPED
    from ..pddl import compile_learning_domain, write_domain

    base = _domain_arg(domain)
    if close_to is None:
        close_to = SHIPPED[domain].close_to if domain in SHIPPED and not Path(domain).exists() else "close_to"
    c = compile_learning_domain(
        base,
        _pairs(base, pairs),
        encoding=encoding,  # type: ignore[arg-type]
        explored_for=explored_for,
        close_to=close_to,
    )  # type: ignore[arg-type]
    out.mkdir(parents=True, exist_ok=True)
    (out / "domain.pddl").write_text(write_domain(c.strict_domain()))
    if problem:
        from ..pddl import write_problem

        objs = {f"{t}_{i}": t for t in sorted({p.type for p in c.pairs}) for i in range(problem)}
        facts = {("has_type", o, c.type_const[t]) for o, t in objs.items()}
        (out / "problem.pddl").write_text(write_problem(c.problem(objs, facts)))
    typer.echo(f"wrote {out / 'domain.pddl'}: {len(c.pairs)} pairs, encoding {encoding}")
    if problem:
        typer.echo(f"wrote {out / 'problem.pddl'}: {problem} object(s) of each type, nothing known yet")
    for k, v in c.added.items():
        typer.echo(f"  added {k}: {len(v)}" + (f" ({', '.join(v[:6])}{', ...' if len(v) > 6 else ''})" if v else ""))


@app.command()
@handled
def plan(
    domain: Path = typer.Argument(..., exists=True, dir_okay=False, help="domain file"),
    problem: Path = typer.Argument(..., exists=True, dir_okay=False, help="problem file"),
    planner: str = typer.Option("palop", "--planner", help="planner backend (see `palop planners`)"),
    timeout: float = typer.Option(60.0, "--timeout", min=0.01, help="time limit in seconds"),
) -> None:
    """Plan for a PDDL problem and print the validated plan."""
    from ..pddl import read_domain, read_problem
    from ..planning import Plan, Timeout, make_planner, validate_plan

    d = read_domain(domain)
    p = read_problem(problem, d)
    pl = make_planner(planner)
    r = pl.plan(d, p, timeout)
    if isinstance(r, Plan):
        validate_plan(d, p, r.steps)
    if isinstance(r, Timeout):
        raise fail(f"no plan within {timeout:g} s ({planner}); raise --timeout", 3)
    if not isinstance(r, Plan):
        raise fail(f"unsolvable: {r.reason}", 2)
    for line in r.lines():
        typer.echo(line)
    typer.echo(f"; {len(r)} steps, valid, {r.seconds * 1000:.1f} ms ({planner})")
