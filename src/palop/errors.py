"""Typed errors of palop, one base class.

Library code raises these; only the CLI turns them into messages and exit codes.
"""

from __future__ import annotations

__all__ = [
    "PalopError",
    "PDDLWarning",
    "PDDLError",
    "LearnabilityError",
    "NameClashError",
    "UnsupportedFeatureError",
    "PlannerError",
    "UnknownNameError",
    "MissingDependencyError",
    "PlanValidationError",
    "ConfigError",
]


class PDDLWarning(UserWarning):
    """PDDL palop reads but that strict readers may refuse (a feature used without its requirement)."""


class PalopError(Exception):
    """Base class of every error palop raises on purpose."""


class PDDLError(PalopError):
    """Malformed or inconsistent PDDL, located by file, line and column."""

    def __init__(
        self, message: str, file: str | None = None, line: int | None = None, column: int | None = None
    ) -> None:
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = self.file or "<string>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        return f"{where}: {self.message}"


class LearnabilityError(PalopError):
    """Some (type, property) pairs cannot be learned with the domain's operators.

    Attributes:
        problems: one (type, property, what is missing) triple a pair.
    """

    def __init__(self, problems: list[tuple[str, str, str]]) -> None:
        self.problems = problems
        lines = [f"  ({t}, {p}): {why}" for t, p, why in problems]
        super().__init__("these (type, property) pairs cannot be learned:\n" + "\n".join(lines))


class NameClashError(PalopError):
    """Names the compiler adds clash with names of the base domain."""

    def __init__(self, clashes: list[tuple[str, str]]) -> None:
        self.clashes = clashes
        lines = [f"  {kind} '{name}'" for kind, name in clashes]
        super().__init__(
            "the learning extension would add names that the base domain already uses:\n"
            + "\n".join(lines)
            + "\nrename them in the base domain"
        )


class UnsupportedFeatureError(PalopError):
    """A construct is valid PDDL but outside what a component supports."""


class PlannerError(PalopError):
    """A planner failed for a reason other than unsolvable or timeout."""


class ConfigError(PalopError, ValueError):
    """A configuration value is invalid; the message names the option to change."""


class UnknownNameError(ConfigError, KeyError):
    """An unknown name in a registry, with suggestions (a ConfigError: the name came from the user)."""

    def __init__(self, kind: str, name: str, known: list[str]) -> None:
        import difflib

        self.kind, self.name, self.known = kind, name, known
        close = difflib.get_close_matches(name, known, n=3)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        msg = f"unknown {kind} {name!r}{hint} (known: {', '.join(sorted(known))})"
        self.msg = msg
        super().__init__(msg)

    def __str__(self) -> str:
        return self.msg


class MissingDependencyError(PalopError, ImportError):
    """An optional dependency is not installed; the message gives the pip command."""


class PlanValidationError(PalopError):
    """A plan is not valid for its problem: the step and the reason."""

    def __init__(self, message: str, step: int | None = None) -> None:
        self.step = step
        super().__init__(message if step is None else f"step {step}: {message}")
