"""palop's command line: a module a command group, one error decorator (:func:`common.handled`), no
logic of its own (the commands call the library and print what it returns)."""

from __future__ import annotations

import typer

from . import data, detector, experiment, methods, parts, pddl, run  # noqa: F401  (they add their commands)
from .common import app, run_main

__all__ = ["app", "main"]


def _version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"palop {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="print palop's version and exit"
    ),
) -> None:
    """palop: plan and act to learn object properties."""


def main() -> None:
    """The console entry point."""
    run_main()


if __name__ == "__main__":
    main()
