"""S-expressions with source positions, the first stage of the PDDL reader."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import PDDLError
from .ast import Loc

__all__ = ["SAtom", "SList", "SExpr", "parse_sexprs"]


@dataclass
class SAtom:
    """A word of an s-expression, with where it was read."""

    text: str
    loc: Loc


@dataclass
class SList:
    """A parenthesised list of an s-expression, with where it was read."""

    items: list[SExpr]
    loc: Loc
    end: Loc | None = None


SExpr = SAtom | SList


def parse_sexprs(text: str, file: str | None = None) -> list[SExpr]:
    """Split PDDL text into s-expressions; comments start with ';'. Text is lower-cased."""
    out: list[SExpr] = []
    stack: list[SList] = []
    line, col = 1, 1
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch == "\n":
            line, col, i = line + 1, 1, i + 1
            continue
        if ch in " \t\r\f":
            i, col = i + 1, col + 1
            continue
        if ch == ";":
            while i < n and text[i] != "\n":
                i += 1
            continue
        loc = Loc(file, line, col)
        if ch == "(":
            stack.append(SList([], loc))
            i, col = i + 1, col + 1
            continue
        if ch == ")":
            if not stack:
                raise PDDLError("unbalanced ')': no '(' open here", file, line, col)
            done = stack.pop()
            done.end = loc
            (stack[-1].items if stack else out).append(done)
            i, col = i + 1, col + 1
            continue
        j = i
        while j < n and text[j] not in " \t\r\n\f();":
            j += 1
        tok = text[i:j].lower()
        atom = SAtom(tok, loc)
        if not stack:
            raise PDDLError(f"unexpected {tok!r} outside any parenthesis", file, line, col)
        stack[-1].items.append(atom)
        col += j - i
        i = j
    if stack:
        open_ = stack[-1].loc
        raise PDDLError("'(' is never closed (end of text reached)", file, open_.line, open_.column)
    return out
