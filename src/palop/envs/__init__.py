"""Environments: the interface, the registry, the checker."""

from .base import Environment, Observation
from .checker import check_env
from .registry import make, register, registered

__all__ = ["Environment", "Observation", "check_env", "make", "register", "registered"]
