"""(type, property) pairs: the set TP of what the agent must learn."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import PDDLError

__all__ = ["Pair", "parse_pairs", "read_pairs", "format_pairs"]

_NAME = re.compile(r"[a-z][a-z0-9_-]*")


@dataclass(frozen=True, order=True)
class Pair:
    """A learnable pair: objects of ``type`` and the unary predicate ``prop``."""

    type: str
    prop: str

    def __str__(self) -> str:
        return f"({self.type}, {self.prop})"


def parse_pairs(text: str, file: str | None = None) -> list[Pair]:
    """One pair a line, ``TYPE PROPERTY``; '#' starts a comment; duplicates are an error."""
    out: list[Pair] = []
    seen: dict[Pair, int] = {}
    for ln, raw in enumerate(text.splitlines(), 1):
        body = raw.split("#", 1)[0]
        words = body.split()
        if not words:
            continue
        if len(words) != 2:
            col = len(raw) - len(raw.lstrip()) + 1
            raise PDDLError(f"expected 'TYPE PROPERTY', found {body.strip()!r}", file, ln, col)
        p = Pair(words[0].lower(), words[1].lower())
        for w in (p.type, p.prop):
            if not _NAME.fullmatch(w):
                raise PDDLError(
                    f"{w!r} is not a PDDL name (a letter, then letters, digits, '-' or '_')",
                    file,
                    ln,
                    raw.lower().find(w) + 1,
                )
        if p in seen:
            raise PDDLError(f"pair {p} repeats line {seen[p]}", file, ln, raw.find(words[0]) + 1)
        seen[p] = ln
        out.append(p)
    if not out:
        raise PDDLError("no pairs in the file", file, 1, 1)
    return out


def read_pairs(path: str | Path) -> list[Pair]:
    """Pairs from a pairs file (TYPE PROPERTY a line, # comments)."""
    from ..errors import ConfigError
    from ..safeio import read_text

    p = Path(path)
    try:
        text = read_text(p, "pairs file")
    except ConfigError as e:
        raise PDDLError(str(e).removeprefix(f"{p}: "), str(p)) from None
    return parse_pairs(text, str(p))


def format_pairs(pairs: list[Pair]) -> str:
    """Pairs as the text of a pairs file."""
    return "".join(f"{p.type} {p.prop}\n" for p in pairs)
