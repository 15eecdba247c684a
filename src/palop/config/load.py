"""Reading the tree: from plain dicts, from TOML layers and ``--set KEY=VALUE``, with each error's place.

A resolved config is built in layers: the tree's defaults, a method's chain of presets
(:mod:`palop.config.methods`), a user's TOML file, then ``--set`` values. Each leaf remembers the layer
that set it (a file and line, or the flag), so a bad value anywhere is one :class:`ConfigKeyError`
naming its key path and where it was written.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import MISSING, fields, is_dataclass
from pathlib import Path
from typing import Any, get_type_hints

from ..errors import ConfigError
from .tree import LEGACY_AGENT, ClassifierConfig, ConfigKeyError, DetectorConfig, RunConfig

__all__ = [
    "Layers",
    "from_dict",
    "build",
    "config_hash",
    "flatten",
    "nest",
    "parse_set",
    "read_toml",
    "to_toml",
    "upgrade_legacy",
]


def _type_name(t: Any) -> str:
    return {int: "an integer", float: "a number", str: "a string", bool: "true or false", dict: "a table"}.get(
        t, getattr(t, "__name__", str(t))
    )


def _check_type(v: Any, t: Any, path: str) -> Any:
    """``v`` as annotation ``t`` wants it (an int for a float too; None only where the type allows it)."""
    args = getattr(t, "__args__", ())
    if t is Any:
        return v
    if args and type(None) in args:
        if v is None:
            return None
        t = next(a for a in args if a is not type(None))
    origin = getattr(t, "__origin__", t)
    if origin is float and isinstance(v, (int, float)) and not isinstance(v, bool):
        if not math.isfinite(float(v)):
            raise ConfigKeyError(path, f"expected a finite number, got {v!r}")
        return float(v)
    if origin is int and isinstance(v, float) and v.is_integer() and abs(v) < 2**53:
        return int(v)
    if (origin is int and isinstance(v, bool)) or (isinstance(origin, type) and not isinstance(v, origin)):
        raise ConfigKeyError(path, f"expected {_type_name(origin)}, got {json.dumps(v, default=str)}")
    return v


def _shorthand(cls: type, v: Any, path: str) -> Any:
    """A detector or classifier given as its spec string: the table it stands for."""
    from dataclasses import asdict

    if isinstance(v, str) and cls in (DetectorConfig, ClassifierConfig):
        try:
            return asdict(cls.from_spec(v))  # type: ignore[attr-defined]
        except ConfigError as e:
            raise ConfigKeyError(path, str(e)) from None
    return v


def from_dict(cls: type, data: Any, path: str = "") -> Any:
    """Build dataclass ``cls`` from a dict, refusing unknown keys and wrong value types by key path."""
    data = _shorthand(cls, data, path or cls.__name__)
    if not isinstance(data, dict):
        raise ConfigKeyError(path or cls.__name__, f"expected a table, got {json.dumps(data, default=str)}")
    hints = get_type_hints(cls)
    names = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in names:
            import difflib

            at = f"{path}.{key}" if path else key
            old = LEGACY_AGENT.get(key) if path.endswith("agent") else None
            hint = difflib.get_close_matches(key, list(names), n=1)
            raise ConfigKeyError(
                at,
                "unknown key"
                + (f" (now {path}.{old})" if old else f" (did you mean {hint[0]!r}?)" if hint else "")
                + f"; keys here: {', '.join(names)}",
            )
    kw: dict[str, Any] = {}
    for k, v in data.items():
        t, at = hints[k], f"{path}.{k}" if path else k
        try:
            kw[k] = from_dict(t, v, at) if isinstance(t, type) and is_dataclass(t) else _check_type(v, t, at)
        except ConfigKeyError as e:
            meta = names[k].metadata
            if e.path == at and e.detail.startswith("expected ") and any(m in meta for m in ("lo", "hi", "above")):
                from .tree import _want

                kind = e.detail.split(",")[0][len("expected ") :]
                raise ConfigKeyError(at, f"{_want(meta, kind)}, got {e.detail.split(', got ', 1)[1]}") from None
            raise
    for f in fields(cls):
        if f.name not in kw and f.default is MISSING and f.default_factory is MISSING:
            raise ConfigKeyError(f"{path}.{f.name}" if path else f.name, "missing")
    return cls(**kw)


def upgrade_legacy(run: dict) -> dict:
    """A run table written by palop 0.2 (flat agent keys, detector and classifier as strings, no
    train or groundtruth table) in today's shape; today's tables are returned as they are."""
    run = dict(run)
    agent = run.get("agent")
    if isinstance(agent, dict) and any(k in LEGACY_AGENT and not isinstance(v, dict) for k, v in agent.items()):
        new: dict[str, Any] = {}
        for k, v in agent.items():
            target = str(LEGACY_AGENT.get(k, k))
            group, _, leaf = target.rpartition(".")
            (new.setdefault(group, {}) if group else new)[leaf] = v
        run["agent"] = new
    return run


# --- layers ----------------------------------------------------------------------------------------


def flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    """Leaf key paths of nested tables: ``{"agent.observe.views": 8, ...}`` (a table value is a leaf
    only where it is empty or one of the free tables: env.settings, detector.options)."""
    out: dict[str, Any] = {}
    for k, v in tree.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict) and v and key not in FREE_TABLES:
            out.update(flatten(v, key))
        else:
            out[key] = v
    return out


FREE_TABLES = ("env.settings", "detector.options")


def _unflatten(flat: dict[str, Any]) -> dict:
    out: dict = {}
    for key, v in flat.items():
        *heads, leaf = key.split(".")
        d = out
        for h in heads:
            d = d.setdefault(h, {})
            if not isinstance(d, dict):
                raise ConfigKeyError(key, f"{h} is a value, not a table")
        d[leaf] = v
    return out


class Layers:
    """Leaves set so far and, for each, where it was set; later layers win."""

    def __init__(self) -> None:
        self.values: dict[str, Any] = {}
        self.where: dict[str, str] = {}

    def add(self, tree: dict, where: str | dict[str, str]) -> None:
        """Add a layer (nested tables); ``where`` is one place for all of it, or a place a key path."""
        tree = dict(tree)
        for key in ("detector", "classifier"):  # a spec string replaces its whole table
            if isinstance(tree.get(key), str):
                spec = tree.pop(key)
                cls = DetectorConfig if key == "detector" else ClassifierConfig
                place = where if isinstance(where, str) else where.get(key, "")
                try:
                    table = _shorthand(cls, spec, key)
                except ConfigKeyError as e:
                    e.where = place
                    raise
                for k in [k for k in self.values if k == key or k.startswith(key + ".")]:
                    del self.values[k]
                tree[key] = table
                if not isinstance(where, str):
                    where = {**where, **{f"{key}.{k}": place for k in table}}
        for key, v in flatten(tree).items():
            for k in [k for k in self.values if k.startswith(key + ".")]:  # a table replaced by a value
                del self.values[k]
            self.values[key] = v
            self.where[key] = where if isinstance(where, str) else _nearest(where, key)

    def place(self, path: str) -> str | None:
        """Where the value at ``path`` (or the nearest key above it) was set."""
        while path:
            if path in self.where:
                return self.where[path]
            path = path.rpartition(".")[0]
        return None

    def tree(self) -> dict:
        """The layers' leaves as nested tables."""
        return _unflatten(self.values)


def _nearest(where: dict[str, str], key: str) -> str:
    k = key
    while k:
        if k in where:
            return where[k]
        k = k.rpartition(".")[0]
    return where.get("", "")


def build(layers: Layers) -> RunConfig:
    """The RunConfig the layers make, validated once; errors name the key path and its place."""
    try:
        cfg = from_dict(RunConfig, layers.tree())
        cfg.validate()
    except ConfigKeyError as e:
        e.where = e.where or layers.place(e.path)
        raise ConfigKeyError(e.path, e.detail, e.where) from None
    return cfg


def nest(key: str, value: Any) -> dict:
    """``("agent.observe.views", 4)`` -> ``{"agent": {"observe": {"views": 4}}}``."""
    out: dict = {}
    d = out
    *heads, leaf = key.split(".")
    for h in heads:
        d = d.setdefault(h, {})
    d[leaf] = value
    return out


def parse_set(item: str) -> tuple[str, Any]:
    """``--set KEY=VALUE``: the key path and the value, read as TOML (30, 0.5, true, "text", [1, 2]);
    a bare word that is not TOML is taken as text."""
    import tomllib

    key, sep, value = item.partition("=")
    key = key.strip()
    if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", key):
        raise ConfigError(f"--set {item!r}: expected KEY=VALUE with a dotted key, e.g. agent.observe.views=8")
    try:
        return key, tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        return key, value.strip()


# --- TOML ------------------------------------------------------------------------------------------


def read_toml(path: Path) -> tuple[dict, dict[str, str]]:
    """A TOML file and, for each key path in it, ``FILE:LINE`` of the line that sets it."""
    import tomllib

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"no config file at {path}") from None
    except (UnicodeDecodeError, IsADirectoryError) as e:
        raise ConfigError(f"{path}: not a UTF-8 text file ({e})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: {e}") from None
    return data, {k: f"{path}:{n}" for k, n in _lines(text).items()}


_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-\"'. ]+?)\s*=")


def _lines(text: str) -> dict[str, int]:
    """Key path -> line number, from a plain scan of the file (tables, dotted keys; inline tables and
    arrays count as the line of their key)."""
    out: dict[str, int] = {}
    table = ""
    for n, line in enumerate(text.splitlines(), 1):
        if m := _HEADER.match(line):
            table = ".".join(p.strip().strip("\"'") for p in m.group(1).split("."))
            out.setdefault(table, n)
        elif m := _KEY.match(line):
            key = ".".join(p.strip().strip("\"'") for p in m.group(1).split("."))
            out.setdefault(f"{table}.{key}" if table else key, n)
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise ConfigError(f"cannot write {v!r} as TOML")


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def to_toml(tree: dict, prefix: str = "", docs: dict[str, str] | None = None) -> str:
    """Nested tables as TOML: a table's values first, then its sub-tables; None values are left out
    (an unset key keeps its default); ``docs`` adds a comment after a key path's line."""
    lines: list[str] = []
    subs = []
    for k, v in tree.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict) and key not in FREE_TABLES:
            subs.append((k, v))
        elif v is not None:
            doc = (docs or {}).get(key)
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}" + (f"  # {doc}" if doc else ""))
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in subs:
        key = f"{prefix}.{k}" if prefix else k
        body = to_toml(v, key, docs)
        out += f"\n[{key}]\n" + body.lstrip("\n") if any(not isinstance(x, dict) for x in v.values()) or not v else body
    return out


def config_hash(cfg: RunConfig | dict) -> str:
    """A short hash of a resolved tree (sorted-key JSON): two cells run the same config exactly when
    their hashes are equal."""
    d = cfg.to_dict() if isinstance(cfg, RunConfig) else cfg
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]
