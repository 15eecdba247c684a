"""Every subcommand, option and argument of the CLI says what it is (--help is the reference)."""

import typer

from palop.cli import app


def _commands(c, path):
    subs = getattr(c, "commands", None)
    if subs:
        for name, sub in subs.items():
            yield from _commands(sub, path + [name])
    else:
        yield path, c


def test_every_option_and_argument_has_a_help_line():
    missing = []
    for path, c in _commands(typer.main.get_command(app), ["palop"]):
        if not (c.help or "").strip():
            missing.append(" ".join(path) + " (the command)")
        for p in c.params:
            if p.name == "help":
                continue
            if not (getattr(p, "help", None) or "").strip():
                missing.append(f"{' '.join(path)} {'/'.join(getattr(p, 'opts', [p.name]))}")
    assert not missing, "no help line: " + "; ".join(missing)
