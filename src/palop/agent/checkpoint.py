"""Checkpoints: the agent's state as data, saved after every high-level action.

A resumed run continues the episode instead of starting a new one: the environment's state
(``get_state`` / ``set_state``, which palop's simulators have), the map, anchors, symbolic knowledge,
counters and what was trained come back.

A checkpoint is one ``.npz`` file read with ``allow_pickle=False``: its arrays (the map, masks,
crops) and one JSON document, ``state``, that holds everything else and names each array. Objects are
written as ``{"__obj__": NAME, "fields": {...}}`` where NAME is one of the few state classes of
:data:`CLASSES`; reading one makes that class's object and sets its fields, nothing more, so a
crafted file can hold wrong data but never runs code. An object met twice (a sighting's anchor is
one of the anchorer's) is written once and referred to after. The file is written atomically
(temporary file, fsync, rename), so a kill leaves the previous checkpoint whole; a checkpoint of
another format or version is refused by its header, not by a decoding error.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..perception.anchoring import Anchor, Anchorer, Sighting
from ..perception.detector import Detection
from .mapping import Lattice, OccupancyMap
from .refine import RefineState
from .state import Counters

__all__ = ["save_checkpoint", "load_checkpoint", "agent_state", "restore_agent", "encode", "decode", "VERSION"]

FORMAT = "palop-checkpoint"
VERSION = 2  # 1: the pickled checkpoints of palop 0.2 (checkpoint.pkl), never read
# the classes a checkpoint may hold, by the name written in it: state, no behaviour is restored
CLASSES: dict[str, type] = {
    c.__name__: c for c in (Anchor, Anchorer, Sighting, Detection, OccupancyMap, Lattice, RefineState, Counters)
}


class CheckpointError(ConfigError):
    """A checkpoint that cannot be written or read as palop's state."""


def encode(obj: Any, arrays: dict[str, np.ndarray], seen: dict[int, int]) -> Any:
    """``obj`` as JSON-ready data; its arrays go into ``arrays``, objects met before become references."""
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else {"__float__": repr(obj)}
    if isinstance(obj, np.generic):
        return encode(obj.item(), arrays, seen)
    if isinstance(obj, np.ndarray):
        if obj.dtype == object:
            raise CheckpointError("an array of Python objects cannot be saved in a checkpoint")
        key = f"a{len(arrays)}"
        arrays[key] = obj
        return {"__array__": key}
    if isinstance(obj, tuple):
        if all(type(x) is int or (type(x) is float and math.isfinite(x)) for x in obj):  # a pose, a cell
            return {"__tuple__": list(obj)}
        return {"__tuple__": [encode(x, arrays, seen) for x in obj]}
    if isinstance(obj, (set, frozenset)):
        return {"__set__": [encode(x, arrays, seen) for x in obj]}
    if isinstance(obj, list):
        return [encode(x, arrays, seen) for x in obj]
    if isinstance(obj, dict):
        if all(isinstance(k, str) and not k.startswith("__") for k in obj):
            return {k: encode(v, arrays, seen) for k, v in obj.items()}
        return {"__dict__": [[encode(k, arrays, seen), encode(v, arrays, seen)] for k, v in obj.items()]}
    name = type(obj).__name__
    if CLASSES.get(name) is type(obj):
        if id(obj) in seen:
            return {"__ref__": seen[id(obj)]}
        seen[id(obj)] = len(seen)
        fields = {k: encode(v, arrays, seen) for k, v in vars(obj).items()}
        return {"__obj__": name, "__id__": seen[id(obj)], "fields": fields}
    raise CheckpointError(f"a {type(obj).__name__} cannot be saved in a checkpoint")


def decode(data: Any, arrays: Any, made: dict[int, Any]) -> Any:
    """The value :func:`encode` wrote (``arrays``: the file's arrays by name)."""
    if data is None or isinstance(data, (bool, int, float, str)):
        return data
    if isinstance(data, list):
        return [decode(x, arrays, made) for x in data]
    if not isinstance(data, dict):
        raise CheckpointError(f"unexpected {type(data).__name__} in a checkpoint")
    if "__array__" in data:
        key = data["__array__"]
        if not isinstance(key, str) or key not in arrays:
            raise CheckpointError(f"the checkpoint names an array {key!r} it does not hold")
        return arrays[key]
    if "__float__" in data:
        text = data["__float__"]
        if text not in ("inf", "-inf", "nan"):
            raise CheckpointError(f"not a number: {text!r}")
        return float(text)
    if "__tuple__" in data:
        return tuple(decode(x, arrays, made) for x in _list(data["__tuple__"]))
    if "__set__" in data:
        return {decode(x, arrays, made) for x in _list(data["__set__"])}
    if "__dict__" in data:
        return {decode(k, arrays, made): decode(v, arrays, made) for k, v in map(_pair, _list(data["__dict__"]))}
    if "__ref__" in data:
        ref = data["__ref__"]
        if ref not in made:
            raise CheckpointError(f"the checkpoint refers to an object {ref!r} before it holds it")
        return made[ref]
    if "__obj__" in data:
        cls = CLASSES.get(data["__obj__"]) if isinstance(data["__obj__"], str) else None
        fields = data.get("fields")
        if cls is None or not isinstance(fields, dict):
            raise CheckpointError(f"{data.get('__obj__')!r} is not a class a checkpoint holds ({', '.join(CLASSES)})")
        obj: Any = object.__new__(cls)
        made[int(data.get("__id__", -1))] = obj
        for k, v in fields.items():
            if not isinstance(k, str) or not k.isidentifier() or k.startswith("__"):
                raise CheckpointError(f"{cls.__name__} field {k!r} is not a field name")
            obj.__dict__[k] = decode(v, arrays, made)
        return obj
    return {k: decode(v, arrays, made) for k, v in data.items()}


def _list(x: Any) -> list:
    if not isinstance(x, list):
        raise CheckpointError(f"expected a list in a checkpoint, got {type(x).__name__}")
    return x


def _pair(x: Any) -> tuple[Any, Any]:
    if not isinstance(x, list) or len(x) != 2:
        raise CheckpointError("a checkpoint's mapping entry is not a [key, value] pair")
    return x[0], x[1]


def agent_state(agent) -> dict:
    """Everything of an Agent that a continuation needs (the compiled domain is rebuilt, not saved)."""
    k = agent.k
    nav = agent.nav
    return {
        "iteration": agent.n.iteration,
        "counters": agent.n,
        "knowledge": {
            "state": k.state,
            "objects": k.objects,
            "ignored": k.ignored,
            "acted": k.acted,
            "merges": k.merges,
            "resets": k.resets,
        },
        "anchorer": agent.anchorer,
        # written with the anchorer, so a sighting still points at its anchor after the restore
        "sightings": agent.sightings,
        "last_crop": agent.last_crop,
        "nav": {
            "map": nav.map,
            "lattice": nav.lattice,
            "last_lattice": nav._last_lattice,
            "visited": nav.visited,
            "unreachable": nav.unreachable,
            "frontier_lattice": nav._frontier_lattice,
            "path": nav.path,
        },
        "agent": {
            "repeat": agent.repeat,
            "last_label_pose": agent.last_label_pose,
            "labelled_views": agent.labelled_views,
            "map_explored": agent.map_explored,
            "beliefs": agent.beliefs,
            "trained": agent.trained,
            "fail_count": agent.x.fail_count,
            "others_tried": agent.x.others_tried,
            "refined": agent.refined,
            "focus": agent.focus,
        },
        "env": agent.env.get_state() if hasattr(agent.env, "get_state") else None,
    }


def save_checkpoint(path: Path, state: dict) -> None:
    """Write a checkpoint atomically: the arrays and the JSON document in one ``.npz``."""
    path = Path(path)
    arrays: dict[str, np.ndarray] = {}
    doc = {"format": FORMAT, "version": VERSION, "state": encode(state, arrays, {})}
    arrays["state"] = np.frombuffer(json.dumps(doc, allow_nan=False).encode(), np.uint8)
    from ..safeio import atomic_write

    atomic_write(path, lambda fh: np.savez(fh, **arrays))  # type: ignore[arg-type]


def load_checkpoint(path: Path) -> dict:
    """Read a checkpoint; a damaged or foreign file is a ConfigError naming it."""
    path = Path(path)
    hint = "; delete it to resume without it"
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise CheckpointError(f"{path} is not a readable palop checkpoint ({e}){hint}") from None
    try:
        doc = json.loads(arrays.pop("state").tobytes().decode())
    except (KeyError, ValueError, UnicodeDecodeError) as e:
        raise CheckpointError(f"{path} holds no checkpoint document ({type(e).__name__}){hint}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a palop checkpoint{hint}")
    if doc.get("version") != VERSION:
        raise CheckpointError(
            f"{path} is a checkpoint of another palop version ({doc.get('version')!r}, this one reads {VERSION}){hint}"
        )
    try:
        state = decode(doc.get("state"), arrays, {})
    except CheckpointError as e:
        raise CheckpointError(f"{path}: {e}{hint}") from None
    except (RecursionError, TypeError, ValueError):
        raise CheckpointError(f"{path} holds data that is not the agent's state{hint}") from None
    if not isinstance(state, dict) or not {"iteration", "counters", "knowledge", "agent", "nav"} <= set(state):
        raise CheckpointError(f"{path} lacks part of the agent's state{hint}")
    return state


def restore_agent(agent, state: dict) -> None:
    """Put a checkpoint's knowledge, anchors, map and counters back into a freshly made Agent."""
    from .navigation import Navigator

    k = agent.k
    for name, value in state["knowledge"].items():
        setattr(k, name, value)
    agent.anchorer = state["anchorer"]
    agent.sightings = state["sightings"]  # what the last frame showed: the next routine faces and acts on it
    agent.last_crop = state["last_crop"]
    k.alias = agent.anchorer.alias
    nav = Navigator.__new__(Navigator)
    nav.body, nav.nav_budget = agent, agent.cfg.budget.navigate
    nav.map, nav.lattice, nav._last_lattice = state["nav"]["map"], state["nav"]["lattice"], state["nav"]["last_lattice"]
    nav.visited, nav.path = state["nav"]["visited"], state["nav"]["path"]
    nav.unreachable = state["nav"].get("unreachable", [])
    nav._frontier_lattice = state["nav"].get("frontier_lattice")
    agent.nav = nav
    a = state["agent"]
    agent.repeat, agent.last_label_pose, agent.map_explored = a["repeat"], a["last_label_pose"], a["map_explored"]
    agent.beliefs, agent.trained, agent.x.fail_count = a["beliefs"], a["trained"], a["fail_count"]
    agent.labelled_views = a["labelled_views"]
    agent.x.others_tried = a["others_tried"]
    agent.refined = a["refined"]
    agent.focus = a.get("focus")
