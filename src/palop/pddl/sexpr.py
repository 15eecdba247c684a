"""S-expressions with source positions, the first stage of the PDDL reader."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import PDDLError
from .ast import Loc

__all__ = ["SAtom", "SList", "SExpr", "parse_sexprs", "MAX_DEPTH"]

#: Lists nested deeper than this are refused with a located error (real domains nest a few dozen
#: levels; the readers after this stage recurse, and Python's stack would not take thousands).
MAX_DEPTH = 200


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
    starts: list[int | None] = []  # for each open list: its column when it opened a line, else None
    suspect: tuple[Loc, Loc] | None = None  # the first '(' still open when a line began left of it
    line, col = 1, 1
    line_start = True
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch == "\n":
            line, col, i = line + 1, 1, i + 1
            line_start = True
            continue
        if ch in " \t\r\f":
            i, col = i + 1, col + 1
            continue
        if ch == ";":
            while i < n and text[i] != "\n":
                i += 1
            continue
        loc = Loc(file, line, col)
        first, line_start = line_start, False
        if ch == "(":
            if first and suspect is None:
                # a list opening a line at column c: lists that opened lines at c or right of it
                # should be closed by now (how people indent PDDL); if one is not, the innermost list
                # still open is the likely culprit, should the text end with a '(' unclosed
                if any(c is not None and c >= col for c in starts):
                    suspect = (stack[-1].loc, loc)
            if len(stack) >= MAX_DEPTH:
                raise PDDLError(f"lists nested deeper than {MAX_DEPTH} levels", file, line, col)
            stack.append(SList([], loc))
            starts.append(col if first else None)
            i, col = i + 1, col + 1
            continue
        if ch == ")":
            if not stack:
                raise PDDLError("unbalanced ')': no '(' open here", file, line, col)
            done = stack.pop()
            starts.pop()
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
        if suspect is not None:
            at, nxt = suspect
            raise PDDLError(
                f"'(' is never closed (still open at {nxt.line}:{nxt.column}, where a list starts "
                "left of an enclosing one)",
                file,
                at.line,
                at.column,
            )
        open_ = stack[-1].loc
        raise PDDLError("'(' is never closed (end of text reached)", file, open_.line, open_.column)
    return out
