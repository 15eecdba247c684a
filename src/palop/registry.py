"""One small registry for the parts a user can swap: environments, detectors, classifiers, planners.

An entry is a name, an entry point (``"module:attribute"``, imported only when the entry is made, or
the object itself) and a one-line description. ``make`` calls the entry with keyword arguments; an
unknown name raises :class:`~palop.errors.UnknownNameError` with "did you mean" suggestions. The CLI
takes its choices and its listings (``palop envs``, ``palop detectors``, ...) from here, so a part
registered by a user shows up and works everywhere a built-in one does.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from .errors import ConfigError, MissingDependencyError, UnknownNameError

__all__ = ["Registry", "Entry", "ENVIRONMENTS", "DETECTORS", "CLASSIFIERS", "PLANNERS"]

T = TypeVar("T")


@dataclass(frozen=True)
class Entry:
    """One registered part: its name, where it comes from, what it is."""

    name: str
    target: str | Callable[..., Any]
    doc: str = ""
    extra: str | None = None  # the install extra its imports need (named in the error when missing)

    def load(self) -> Callable[..., Any]:
        """The callable behind the entry, importing its module if it was given by name.

        Raises:
            MissingDependencyError: the module needs a package that is not installed.
        """
        if not isinstance(self.target, str):
            return self.target
        mod, _, attr = self.target.partition(":")
        if not attr:
            raise ConfigError(f"entry point {self.target!r} of {self.name!r} must be 'module:attribute'")
        try:
            module = importlib.import_module(mod)
        except ImportError as e:
            if isinstance(e, MissingDependencyError) or not self.extra:
                raise
            raise MissingDependencyError(
                f"{self.name!r} needs the '{self.extra}' extra, which is not installed "
                f"({e}): pip install 'palop[{self.extra}]'"
            ) from e
        return getattr(module, attr)


class Registry(Generic[T]):
    """Names to factories of one kind of part (``kind`` and ``flag`` make the error messages)."""

    def __init__(self, kind: str, flag: str | None = None) -> None:
        self.kind = kind
        self.flag = flag
        self._entries: dict[str, Entry] = {}

    def register(
        self, name: str, target: str | Callable[..., T], doc: str = "", replace: bool = False, extra: str | None = None
    ) -> None:
        """Add ``name``; ``target`` is ``"module:attribute"`` (imported lazily) or a callable.

        Raises:
            ConfigError: the name is taken (pass ``replace=True`` to override it on purpose).
        """
        if not name or any(c.isspace() or c in ":,/" for c in name):
            raise ConfigError(f"{self.kind} name {name!r} must be one word without ':', ',' or '/'")
        if name in self._entries and not replace:
            raise ConfigError(f"{self.kind} {name!r} is registered already (replace=True to override it)")
        self._entries[name] = Entry(name, target, doc, extra)

    def unregister(self, name: str) -> None:
        """Remove ``name`` (tests and plug-ins that clean up after themselves)."""
        self._entries.pop(name, None)

    def entry(self, name: str) -> Entry:
        """The entry of ``name``, or an UnknownNameError that suggests close names."""
        if name not in self._entries:
            label = f"{self.kind} ({self.flag})" if self.flag else self.kind
            raise UnknownNameError(label, name, list(self._entries))
        return self._entries[name]

    def make(self, name: str, **kwargs: Any) -> T:
        """Build the part registered as ``name`` with ``kwargs``."""
        return self.entry(name).load()(**kwargs)

    def names(self) -> list[str]:
        """Registered names, sorted."""
        return sorted(self._entries)

    def docs(self) -> dict[str, str]:
        """Name -> one-line description, in registration order."""
        return {n: e.doc for n, e in self._entries.items()}

    def __contains__(self, name: object) -> bool:
        return name in self._entries


# --- the four registries and their built-in parts (entry points by name: nothing is imported here) --

ENVIRONMENTS: Registry[Any] = Registry("environment", "--env")
PLANNERS: Registry[Any] = Registry("planner", "--planner")
DETECTORS: Registry[Any] = Registry("detector", "--detector")
# a classifier kind is made with (config, pair, features) and gives an object with fit, predict_proba,
# save and cfg.threshold, as palop.learn.classifiers.PropertyClassifier
CLASSIFIERS: Registry[Any] = Registry("classifier", "--classifier")

_CLASSIFIER = "palop.learn.classifiers:PropertyClassifier"
BUILT_IN: tuple[tuple[Registry[Any], str, str, str, str | None], ...] = (
    (
        ENVIRONMENTS,
        "household",
        "palop.envs.household:HouseholdEnv",
        "the embedded MuJoCo household (120 scenes; needs the 'sim' extra)",
        "sim",
    ),
    (
        ENVIRONMENTS,
        "grid",
        "palop.envs.grid:GridEnv",
        "a room of lamps, crates and vases drawn with numpy (scenes grid_K)",
        None,
    ),
    (
        ENVIRONMENTS,
        "ai2thor",
        "palop.envs.ai2thor:AI2ThorEnv",
        "AI2-THOR's Controller (needs the 'ai2thor' extra and a display or GPU)",
        "ai2thor",
    ),
    (
        ENVIRONMENTS,
        "camera",
        "palop.envs.camera:CameraEnv",
        "a camera moved by a person who answers the agent's requests",
        "camera",
    ),
    (
        PLANNERS,
        "palop",
        "palop.planning.incremental:IncrementalPlanner",
        "fast replanning path: cached grounding, relevance pruning, Fast Downward search (default)",
        None,
    ),
    (
        PLANNERS,
        "fd",
        "palop.planning.fast_downward:FastDownwardCLI",
        "the Fast Downward driver as a subprocess (lama-first)",
        None,
    ),
    (
        PLANNERS,
        "fd-translate",
        "palop.planning.fast_downward:FastDownwardTranslate",
        "Fast Downward's translator in-process, piped to its search binary",
        None,
    ),
    (
        DETECTORS,
        "gt",
        "palop.perception.detector:GroundTruthDetector",
        "the simulator's instance segmentation (the paper's GTD)",
        None,
    ),
    (
        DETECTORS,
        "noisy",
        "palop.perception.noisy:NoisyDetector",
        "ground truth with misses, false positives, confusions, jitter: noisy:RATE or noisy:miss=..,fp=..",
        None,
    ),
    (
        DETECTORS,
        "learned",
        "palop.perception.learned:LearnedDetector",
        "palop's FCOS detector (the paper's ND): learned[:WEIGHTS]",
        "learn",
    ),
    (
        CLASSIFIERS,
        "resnet18",
        _CLASSIFIER,
        "ResNet-18 + linear head, fine-tuned (the paper's); from scratch unless ImageNet weights are cached",
        None,
    ),
    (
        CLASSIFIERS,
        "efficientnet-lite0",
        _CLASSIFIER,
        "EfficientNet-Lite0, ImageNet weights from PyPI, fine-tuned",
        None,
    ),
    (
        CLASSIFIERS,
        "efficientnet-lite0-linear",
        _CLASSIFIER,
        "EfficientNet-Lite0 frozen, linear head on shared features",
        None,
    ),
)
for _reg, _name, _target, _doc, _extra in BUILT_IN:
    _reg.register(_name, _target, _doc, extra=_extra)
