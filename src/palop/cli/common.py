"""What every command shares: the root app, the error decorator, the config options, small helpers."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer

from ..errors import ConfigError, PalopError

__all__ = ["app", "handled", "fail", "safe_name", "env_options", "resolve_run", "METHOD", "CONFIG", "SET", "f2"]

# rich markup off: help texts hold brackets such as G[t,p] and rho[t,p], which rich would swallow
app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    help="palop: plan and act to learn object properties.",
)

F = TypeVar("F", bound=Callable[..., Any])


class CommandError(PalopError):
    """A command's own refusal, with the exit code it ends with."""

    def __init__(self, message: str, code: int = 1) -> None:
        super().__init__(message)
        self.code = code


def fail(message: str, code: int = 1) -> CommandError:
    """A refusal to raise: ``raise fail("no plan", 3)`` ends the command with one error line and ``code``."""
    return CommandError(message, code)


def handled(fn: F) -> F:
    """A command whose PalopError becomes one ``error:`` line on stderr and its exit code (1 unless the
    error says another); what the command had written before stays on disk."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        import sqlite3

        try:
            return fn(*args, **kwargs)
        except PalopError as e:
            typer.echo(f"error: {e}", err=True)
            raise typer.Exit(getattr(e, "code", 1)) from None
        except (OSError, sqlite3.Error, UnicodeError) as e:
            # what the machine or a damaged file said, where no stage named it: one line, with the file
            name = getattr(e, "filename", None)
            where = f" ({name})" if name else ""
            typer.echo(f"error: {getattr(e, 'strerror', None) or e}{where}", err=True)
            raise typer.Exit(1) from None

    return wrapper  # type: ignore[return-value]


def safe_name(text: str) -> str:
    """A run-folder name from free text: letters, digits, '-', '_' and '.' only."""
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("._") or "run"


def env_options(options: list[str] | None) -> dict:
    """--env-option KEY=VALUE settings for the environment; VALUE read as JSON when it parses (30, true), else text."""
    import json

    out: dict = {}
    for opt in options or []:
        key, sep, value = opt.partition("=")
        if not sep or not key.isidentifier():
            raise ConfigError(f"--env-option {opt!r}: expected KEY=VALUE (e.g. platform=CloudRendering)")
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


METHOD = typer.Option(
    None, "--method", help="a named method (see `palop methods`: palop, the default, or paper) or a method file"
)
CONFIG = typer.Option(
    None, "--config", help="a TOML file of the config tree over the method (`palop config` prints one)"
)
SET = typer.Option(None, "--set", help="KEY=VALUE of the config tree, repeatable, e.g. agent.observe.views=4")


def resolve_run(method: str | None, config: Path | None, sets: list[str] | None, flags: dict[str, Any]):
    """The run's config: the method, the config file, the command's own flags (those given), then
    each ``--set``; validated once."""
    from ..config import build, nest, parse_set, resolve_layers

    layers = resolve_layers(method, config)
    for key, (value, flag) in flags.items():
        if value is not None:
            layers.add(nest(key, value), flag)
    for item in sets or []:
        k, v = parse_set(item)
        layers.add(nest(k, v), f"--set {item}")
    return build(layers)


def f2(x: float | None) -> str:
    """A score to two places, '-' for none."""
    return "-" if x is None else f"{x:.2f}"


def run_main() -> None:
    """The console entry point: a failure of the machine itself (a full disk, a folder that cannot be
    made) is one line too, naming the file; what was collected before it stays on disk."""
    try:
        app()
    except OSError as e:
        where = f" ({e.filename})" if getattr(e, "filename", None) else ""
        typer.echo(f"error: {e.strerror or e}{where}", err=True)
        sys.exit(1)
