"""palop: plan and act to learn object properties.

The command line is ``palop``; from Python, :func:`palop.learn_properties` runs the agent, and the
registries (:mod:`palop.envs.registry`, :mod:`palop.perception.detector`) take your own parts.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.2.0"
__all__ = ["__version__", "learn_properties"]


def __getattr__(name: str) -> Any:  # lazy: importing palop stays cheap (no numpy, no torch)
    if name == "learn_properties":
        from .api import learn_properties

        return learn_properties
    raise AttributeError(f"module 'palop' has no attribute {name!r}")
