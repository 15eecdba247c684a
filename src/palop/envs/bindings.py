"""Bindings of shipped base domains to low-level actions, shared by the environments that use them.

A binding maps a base-domain action name to the low-level action that carries it out on an object in
view (the agent adds the object's screen point). The household domain's object actions take
AI2-THOR's names, so the household simulator, the AI2-THOR adapter and the camera adapter share one.
"""

from __future__ import annotations

from .base import Action

__all__ = ["HOUSEHOLD_BINDING"]

HOUSEHOLD_BINDING: dict[str, Action] = {
    "open": {"action": "OpenObject"},
    "close": {"action": "CloseObject"},
    "toggle_on": {"action": "ToggleObjectOn"},
    "toggle_off": {"action": "ToggleObjectOff"},
    "dirty": {"action": "DirtyObject"},
    "clean": {"action": "CleanObject"},
    # AI2-THOR's FillObjectWithLiquid fails without the liquid to fill with
    "fill": {"action": "FillObjectWithLiquid", "fillLiquid": "water"},
    "empty": {"action": "EmptyLiquidFromObject"},
}
