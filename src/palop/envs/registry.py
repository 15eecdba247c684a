"""Registered environments, imported only when made (``palop envs`` lists them)."""

from __future__ import annotations

from typing import Any

from ..registry import ENVIRONMENTS
from .base import Environment

__all__ = ["ENVIRONMENTS", "register", "make", "registered"]


def register(name: str, entry_point: Any, doc: str = "", replace: bool = False, extra: str | None = None) -> None:
    """Register an Environment class (or factory) as ``name``: ``"module:Class"`` or the object."""
    ENVIRONMENTS.register(name, entry_point, doc, replace=replace, extra=extra)


def registered() -> list[str]:
    """The registered environment names."""
    return ENVIRONMENTS.names()


def make(name: str, **kwargs: Any) -> Environment:
    """Build the environment ``name`` with its settings (an unknown name gets "did you mean")."""
    return ENVIRONMENTS.make(name, **kwargs)
