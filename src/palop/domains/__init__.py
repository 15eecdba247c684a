"""Shipped PDDL base domains and their pairs files.

A shipped domain is named on the command line (``--domain household``) and in configs; any other
value of ``--domain`` is read as a file. Each entry says which unary predicate is its proximity
predicate (what ``observe`` requires), so ``palop run --env grid --domain grid`` needs no more flags.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ..errors import UnknownNameError

__all__ = ["SHIPPED", "ShippedDomain", "domain_path", "pairs_path", "list_domains", "shipped"]


@dataclass(frozen=True)
class ShippedDomain:
    """A base domain that comes with palop: its files, its proximity predicate, a description."""

    name: str
    domain_file: str
    pairs_file: str
    doc: str
    close_to: str = "close_to"

    @property
    def domain_path(self) -> Path:
        """The domain's PDDL file inside the installed package."""
        return _dir() / self.domain_file

    @property
    def pairs_path(self) -> Path:
        """The domain's pairs file inside the installed package."""
        return _dir() / self.pairs_file


SHIPPED: dict[str, ShippedDomain] = {
    d.name: d
    for d in (
        ShippedDomain(
            "household",
            "household.pddl",
            "household-pairs.txt",
            "the embedded simulator's house: 32 object types, 4 properties, 38 pairs",
        ),
        ShippedDomain(
            "grid",
            "grid.pddl",
            "grid-pairs.txt",
            "the grid world: 3 object types, 3 properties, 4 pairs; proximity predicate 'near'",
            close_to="near",
        ),
    )
}


def _dir() -> Path:
    return Path(str(resources.files(__name__)))


def shipped(name: str) -> ShippedDomain:
    """The shipped domain ``name``, or an UnknownNameError listing the shipped ones."""
    if name not in SHIPPED:
        raise UnknownNameError("domain (--domain)", name, list(SHIPPED))
    return SHIPPED[name]


def domain_path(name: str) -> Path:
    """The PDDL file of the shipped domain ``name``."""
    return shipped(name).domain_path


def pairs_path(name: str) -> Path:
    """The pairs file (TYPE PROPERTY a line) of the shipped domain ``name``."""
    return shipped(name).pairs_path


def list_domains() -> list[tuple[str, Path, Path, str]]:
    """(name, domain file, pairs file, description) of every shipped domain."""
    return [(d.name, d.domain_path, d.pairs_path, d.doc) for d in SHIPPED.values()]
