"""Named methods: shipped, versioned TOML presets over the config tree, and what each changes.

A method file holds tables of the tree (``[agent.observe]``, ``[classifier]``, ...), an optional
``extends = "NAME"`` (a shipped method or another file) and a ``[method]`` table (name, version,
description, and ``changes``: names for groups of keys, so that an ablation takes or leaves out a
whole change). ``paper`` is the paper's method; ``palop`` the one palop reports. A user's method is a
file that starts ``extends = "palop"``.

:func:`resolve` builds a run's config from a method, a config file and ``--set`` values, in that
order, and validates it once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .load import Layers, _unflatten, build, flatten, from_dict, nest, parse_set, read_toml
from .tree import RunConfig

__all__ = [
    "DEFAULT_METHOD",
    "Method",
    "ablations",
    "changes",
    "load_method",
    "method_names",
    "resolve",
    "resolve_layers",
]

DEFAULT_METHOD = "palop"  # what `palop run` runs unless told otherwise: the method the README reports
TREE_KEYS = ("env", "domain", "agent", "detector", "classifier", "train", "groundtruth")


@dataclass
class Method:
    """One method: its name, its own chain of layers (the root first), and its named changes."""

    name: str
    description: str
    version: int
    layers: list[tuple[dict, dict[str, str]]]  # (tables, key path -> FILE:LINE), the root's first
    named_changes: dict[str, list[str]] = field(default_factory=dict)
    source: str = ""

    def config(self) -> RunConfig:
        """The method's resolved tree (the tree's defaults under its chain)."""
        return build(self.stack())

    def stack(self) -> Layers:
        """The method's layers, ready for a config file and ``--set`` values on top."""
        lay = Layers()
        for tree, where in self.layers:
            lay.add(tree, where)
        return lay


def _shipped() -> dict[str, Any]:
    d = resources.files("palop.config") / "methods"
    return {p.name[:-5]: p for p in d.iterdir() if p.name.endswith(".toml")}


def method_names() -> list[str]:
    """The shipped methods, sorted."""
    return sorted(_shipped())


def load_method(name: str | Path, _seen: tuple[str, ...] = ()) -> Method:
    """A shipped method by name, or a method file (its ``extends`` chain followed)."""
    shipped = _shipped()
    key = str(name)
    if key in shipped and not Path(key).suffix:
        path = Path(str(shipped[key]))
    elif Path(key).suffix == ".toml" or Path(key).exists():
        path = Path(key)
        if not path.is_file():
            raise ConfigError(f"--method {key}: no such method file")
    else:
        import difflib

        close = difflib.get_close_matches(key, list(shipped), n=1)
        raise ConfigError(
            f"--method {key!r}: no such method"
            + (f" (did you mean {close[0]!r}?)" if close else "")
            + f"; shipped: {', '.join(sorted(shipped))} (or a .toml file)"
        )
    if str(path.resolve()) in _seen:
        raise ConfigError(f"{path}: extends itself through {' -> '.join(_seen)}")
    data, where = read_toml(path)
    data = dict(data)
    meta = data.pop("method", {})
    parent = data.pop("extends", None)
    tree, rest = split_tree(data, str(path))
    if rest:
        raise ConfigError(f"{where.get(rest[0], path)}: unknown table or key {rest[0]!r} in a method file")
    if not isinstance(meta, dict):
        raise ConfigError(f"{where.get('method', path)}: [method] must be a table")
    layers: list = []
    named: dict[str, list[str]] = {}
    if parent is not None:
        if not isinstance(parent, str):
            raise ConfigError(f"{where.get('extends', path)}: extends must be a method's name or file")
        base_ref = parent if parent in shipped or Path(parent).is_absolute() else str(path.parent / parent)
        if parent not in shipped and not Path(base_ref).exists():
            base_ref = parent  # let load_method say what is wrong with the name
        base = load_method(base_ref, (*_seen, str(path.resolve())))
        layers, named = list(base.layers), dict(base.named_changes)
    layers.append((tree, where))
    for k, v in dict(meta.get("changes", {})).items():
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise ConfigError(f"{where.get('method.changes', path)}: a change is a list of key paths, {k!r} is not")
        named[k] = v
    m = Method(
        name=str(meta.get("name", path.stem)),
        description=str(meta.get("description", "")),
        version=int(meta.get("version", 1)),
        layers=layers,
        named_changes=named,
        source=str(path),
    )
    m.config()  # a bad method fails on load, naming its file and line
    return m


def split_tree(data: dict, where: str) -> tuple[dict, list[str]]:
    """The tree's tables of a TOML document, and the keys that are none of them."""
    tree = {k: v for k, v in data.items() if k in TREE_KEYS}
    return tree, [k for k in data if k not in TREE_KEYS]


def resolve_layers(
    method: str | Path | None = None, config: Path | None = None, sets: list[str] | tuple[str, ...] = ()
) -> Layers:
    """The layers of a run's config: the method (default ``palop``), a config file over it (a file
    with its own ``extends`` replaces the method), then each ``--set KEY=VALUE``."""
    data: dict = {}
    where: dict[str, str] = {}
    if config is not None:
        data, where = read_toml(Path(config))
        data = dict(data)
        data.pop("method", None)
        parent = data.pop("extends", None)
        if parent is not None:
            if method is not None and str(method) != str(parent):
                raise ConfigError(
                    f"{where.get('extends', config)}: extends {parent!r} and --method {method} both given; keep one"
                )
            method = parent if parent in method_names() else str(Path(config).parent / parent)
        data, rest = split_tree(data, str(config))
        if rest:
            raise ConfigError(
                f"{where.get(rest[0], config)}: unknown table or key {rest[0]!r} "
                f"(the tree's tables: {', '.join(TREE_KEYS)})"
            )
    lay = load_method(method or DEFAULT_METHOD).stack()
    if config is not None:
        lay.add(data, where)
    for item in sets:
        key, value = parse_set(item)
        lay.add(nest(key, value), f"--set {item}")
    return lay


def resolve(
    method: str | Path | None = None, config: Path | None = None, sets: list[str] | tuple[str, ...] = ()
) -> RunConfig:
    """A run's config, validated once: the method, a config file, then ``--set`` values."""
    return build(resolve_layers(method, config, sets))


def changes(method: Method, against: Method) -> dict[str, dict[str, tuple[Any, Any]]]:
    """What ``method`` changes against ``against``: change name -> {key path: (theirs, ours)}.

    Keys are grouped by the method's named changes; a differing key no change names is a change of
    its own (named by its key path)."""
    ours, theirs = flatten(method.config().to_dict()), flatten(against.config().to_dict())
    diff = {k: (theirs.get(k), ours.get(k)) for k in sorted(set(ours) | set(theirs)) if ours.get(k) != theirs.get(k)}
    out: dict[str, dict[str, tuple[Any, Any]]] = {}
    taken: set[str] = set()
    for name, keys in method.named_changes.items():
        mine = {k: v for k, v in diff.items() if any(k == p or k.startswith(p + ".") for p in keys)}
        if mine:
            out[name] = mine
            taken |= set(mine)
    for k, v in diff.items():
        if k not in taken:
            out[k] = {k: v}
    return out


def ablations(method: Method, against: Method, kind: str) -> dict[str, RunConfig]:
    """The variants of an ablation: ``leave-one-out`` (``method`` minus each of its changes against
    ``against``, named METHOD-minus-CHANGE) or ``add-one`` (``against`` plus each, AGAINST-plus-CHANGE)."""
    if kind not in ("leave-one-out", "add-one"):
        raise ConfigError(f"ablation {kind!r}: expected 'leave-one-out' or 'add-one'")
    ours, theirs = flatten(method.config().to_dict()), flatten(against.config().to_dict())
    out: dict[str, RunConfig] = {}
    for name, keys in changes(method, against).items():
        if kind == "leave-one-out":
            tree = {**ours, **{k: v[0] for k, v in keys.items()}}
            label = f"{method.name}-minus-{name}"
        else:
            tree = {**theirs, **{k: v[1] for k, v in keys.items()}}
            label = f"{against.name}-plus-{name}"
        cfg = from_dict(RunConfig, _unflatten(tree))
        cfg.validate()
        out[label.replace(".", "_")] = cfg
    return out
