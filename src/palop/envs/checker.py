"""An environment checker, like Gymnasium's: run it on every registered environment."""

from __future__ import annotations

import hashlib

import numpy as np

from ..errors import ConfigError
from .base import Environment, Observation

__all__ = ["check_env"]

_SEQ = ["RotateLeft", "MoveAhead", "LookDown", "MoveAhead", "RotateRight", "MoveBack", "LookUp"]


def _digest(o: Observation) -> str:
    h = hashlib.sha256(o.rgb.tobytes())
    for a in (o.depth, o.instance):
        if a is not None:
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def check_env(env: Environment, seed: int = 0, walls: bool = True) -> None:
    """Raise AssertionError on a broken contract. ``walls=False`` for an environment with no walls to
    walk into (a camera moved by a person)."""
    o = env.reset(seed=seed)
    assert isinstance(o, Observation) and o.rgb.dtype == np.uint8 and o.rgb.ndim == 3
    if o.depth is not None:
        assert o.depth.shape == o.rgb.shape[:2] and o.depth.dtype.kind == "f"
    first = [_digest(o)] + [_digest(env.step(a)) for a in _SEQ]
    o = env.reset(seed=seed)
    again = [_digest(o)] + [_digest(env.step(a)) for a in _SEQ]
    assert first == again, "same seed and actions must give identical frames"
    # failed actions are observations, malformed ones raise
    bound = [b["action"] for b in env.binding.values()]
    assert bound, "an environment binds at least one base action (Environment.binding)"
    assert all(a in env.actions for a in bound), "every bound action must be one of env.actions"
    o = env.step({**next(iter(env.binding.values())), "objectId": "no_such_object"})
    assert o.success is False and o.error
    if walls:
        for _ in range(40):  # walk into a wall: must fail, not raise
            o = env.step("MoveAhead")
        assert o.success is False and o.error
    try:
        env.step("Fly")
    except ConfigError:
        pass
    else:
        raise AssertionError("an unknown action must raise ConfigError")
    env.close()
    env.close()
