"""Checkpoints: what the agent knows and where the world stands, saved after every high-level action.

A resumed run continues the episode instead of starting a new one: the environment's state
(``get_state`` / ``set_state``, which palop's simulators have), the map, anchors, symbolic knowledge,
counters and what was trained come back. The file is written atomically (temporary file, fsync,
rename), so a kill leaves the previous checkpoint whole; it is read with an unpickler that builds
only palop's, numpy's and a few builtin types, never arbitrary code.
"""

from __future__ import annotations

import io
import os
import pickle
from pathlib import Path
from typing import Any

from ..errors import ConfigError

__all__ = ["save_checkpoint", "load_checkpoint", "agent_state", "restore_agent"]

VERSION = 1
_BUILTINS = {
    "set",
    "frozenset",
    "dict",
    "list",
    "tuple",
    "bool",
    "int",
    "float",
    "str",
    "bytes",
    "complex",
    "slice",
    "range",
    "getattr",
}


class _SafeUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if (
            module.startswith("palop.")
            or module.split(".")[0] == "numpy"
            or module == "collections"
            or (module in ("builtins", "copyreg", "_codecs") and (name in _BUILTINS or module != "builtins"))
        ):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not allowed in a checkpoint")


def agent_state(agent) -> dict:
    """Everything of an Agent that a continuation needs (the compiled domain is rebuilt, not saved)."""
    k = agent.k
    nav = agent.nav
    return {
        "version": VERSION,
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
        # pickled with the anchorer, so a sighting still points at its anchor after the restore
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
        },
        "env": agent.env.get_state() if hasattr(agent.env, "get_state") else None,
    }


def save_checkpoint(path: Path, state: dict) -> None:
    """Write a checkpoint atomically."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        pickle.dump(state, fh, protocol=pickle.HIGHEST_PROTOCOL)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def load_checkpoint(path: Path) -> dict:
    """Read a checkpoint; a damaged or foreign file is a ConfigError naming it."""
    try:
        state = _SafeUnpickler(io.BytesIO(Path(path).read_bytes())).load()
    except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, ValueError) as e:
        raise ConfigError(f"{path} is not a readable palop checkpoint ({e}); delete it to resume without it") from e
    if not isinstance(state, dict) or state.get("version") != VERSION:
        raise ConfigError(f"{path} is a checkpoint of another palop version; delete it to resume without it")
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
    agent.labelled_views = a.get("labelled_views", set())  # checkpoints from before distinct_views: none
    agent.x.others_tried = a.get("others_tried", set())  # checkpoints from before other_objects: none
    if "refined" in a:  # checkpoints from before the refine phase have none
        agent.refined = a["refined"]
