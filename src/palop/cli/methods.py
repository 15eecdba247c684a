"""Commands of the config tree: the named methods and a resolved config."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import CONFIG, METHOD, SET, app, handled, resolve_run


@app.command()
@handled
def methods() -> None:
    """List the named methods and what each changes against `paper` (the paper's method)."""
    from ..config import DEFAULT_METHOD, changes, load_method, method_names

    paper = load_method("paper")
    for name in method_names():
        m = load_method(name)
        default = " (the default)" if name == DEFAULT_METHOD else ""
        typer.echo(f"{name}{default}: {m.description}")
        if name == "paper":
            continue
        for change, keys in changes(m, paper).items():
            typer.echo(f"  {change:14s} " + "; ".join(f"{k} {a!r} -> {b!r}" for k, (a, b) in keys.items()))


@app.command("config")
@handled
def config_cmd(
    method: str | None = METHOD,
    config: Path | None = CONFIG,
    sets: list[str] | None = SET,
    out: Path | None = typer.Option(None, "-o", "--out", help="write the TOML here (default: print it)"),
) -> None:
    """Print the resolved config tree as TOML: the method, --config, then each --set. `palop run
    --config FILE` takes it unchanged."""
    from ..config import DEFAULT_METHOD, config_hash, to_toml

    cfg = resolve_run(method, config, sets, {})
    head = (
        f"# palop config: method {method or DEFAULT_METHOD}"
        + (f", --config {config}" if config else "")
        + "".join(f", --set {s}" for s in sets or [])
        + f"\n# config hash {config_hash(cfg)}; keys left out (scene, domain, sufficient) take their defaults\n"
    )
    text = head + to_toml(cfg.to_dict())
    if out is not None:
        out.write_text(text)
        typer.echo(f"wrote {out}")
    else:
        typer.echo(text, nl=False)
