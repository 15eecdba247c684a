"""Shipped PDDL base domains and their pairs files."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..errors import UnknownNameError

__all__ = ["SHIPPED", "domain_path", "pairs_path", "list_domains"]

SHIPPED = {
    "household": ("household.pddl", "household-pairs.txt",
                  "the embedded simulator's house: 32 object types, 4 properties, 38 pairs"),
}


def _dir() -> Path:
    return Path(str(resources.files(__name__)))


def domain_path(name: str) -> Path:
    if name not in SHIPPED:
        raise UnknownNameError("domain", name, list(SHIPPED))
    return _dir() / SHIPPED[name][0]


def pairs_path(name: str) -> Path:
    if name not in SHIPPED:
        raise UnknownNameError("domain", name, list(SHIPPED))
    return _dir() / SHIPPED[name][1]


def list_domains() -> list[tuple[str, Path, Path, str]]:
    return [(n, _dir() / d, _dir() / p, doc) for n, (d, p, doc) in SHIPPED.items()]
