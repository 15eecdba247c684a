"""MkDocs hooks for palop's docs site (``mkdocs.yml``: ``hooks``).

The command-line reference (``docs/reference/cli.md``) is made at build time from the commands' own
help: every command and subcommand of ``palop`` with its usage, its help text and a table of its
arguments and options (names, type, default, help), so the page cannot drift from the CLI.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARKER = "<!-- cli-reference: generated at build time by scripts/docs_hooks.py -->"


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _param_rows(cmd, ctx) -> list[str]:
    """One table row an argument or option: its names (with the value it takes), its default, its help."""
    rows = []
    for p in cmd.params:
        if getattr(p, "hidden", False):
            continue
        rec = p.get_help_record(ctx) if p.param_type_name == "option" else None
        if rec is None:  # an argument
            name, help_ = (p.metavar or p.name or "").upper(), getattr(p, "help", None) or ""
        else:
            name, help_ = rec
        default = p.default
        if callable(default) or default in (None, (), [], False) or p.required:
            default = ""
        rows.append(f"| `{_cell(name)}` | {_cell(default)} | {_cell(help_)} |")
    return rows


def cli_reference() -> str:
    """Markdown for every command of ``palop``, depth first, in the order ``palop --help`` lists them."""
    sys.path.insert(0, str(ROOT / "src"))
    import typer

    from palop.cli import app

    root = typer.main.get_command(app)
    out: list[str] = []

    def visit(cmd, path: list[str], parent_ctx) -> None:
        ctx = cmd.context_class(cmd, info_name=path[-1], parent=parent_ctx)
        name = " ".join(path)
        if path[1:]:
            out.append(f"{'#' * min(len(path) + 1, 4)} `{name}`\n")
        usage = " ".join(cmd.get_usage(ctx).split()).removeprefix("Usage:").strip()
        usage = re.sub(r"\{(\w+)\}", lambda m: m.group(1).upper(), usage)  # typer's {run_dir}: RUN_DIR
        out.append(f"```text\n{usage}\n```\n")
        if cmd.help:
            out.append(cmd.help.strip().replace("\b\n", "") + "\n")
        rows = _param_rows(cmd, ctx)
        if rows:
            out.append("| argument / option | default | help |\n|---|---|---|\n" + "\n".join(rows) + "\n")
        if hasattr(cmd, "list_commands"):  # a group (typer's click or click)
            for sub in cmd.list_commands(ctx):
                c = cmd.get_command(ctx, sub)
                if c is not None and not c.hidden:
                    visit(c, [*path, sub], ctx)

    visit(root, ["palop"], None)
    return "\n".join(out)


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001 - the MkDocs hook signature
    if MARKER in markdown:
        return markdown.replace(MARKER, cli_reference())
    return markdown
