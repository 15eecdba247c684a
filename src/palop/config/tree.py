"""The config tree of one run: every setting palop has, each default written once, here.

```
RunConfig
  env          EnvConfig          which environment, which scene, its own settings
  domain       DomainConfig       the base domain, its pairs, how it is compiled
  agent        AgentConfig        Algorithm 1 and its executor, by concern:
    planning   PlanningConfig       the planner, which pairs a plan is for, when an object is given up
    observe    ObserveConfig        what makes T[t,v] sufficient, observe's viewpoints and frames
    navigate   NavigateConfig       the map and the proximity predicate
    label      LabelConfig          which views become samples; acting to balance what T holds
    refine     RefineConfig         what the budget left after the goal is spent on
    budget     BudgetConfig         low-level operations: the run's, and each routine's
    record     RecordConfig         the frames kept for the viewer
  detector     DetectorConfig     what finds objects (a spec string such as ``noisy:0.2`` is a shorthand)
  classifier   ClassifierConfig   what the Train action trains (``KIND:key=value,...`` is a shorthand)
  train        TrainConfig        what is scored at the end: the agent's models or all of T retrained
  groundtruth  GroundTruthConfig  the ground-truth sets G (and G-train of the offline baseline)
```

Each field's range is in its metadata (``lo``, ``hi``, ``choices``); :func:`validate_tree` checks
every one and names the key path (``agent.observe.views: expected an integer >= 1, got 0``).
Nothing here imports a stage of the pipeline: registered names (planners, environments, detectors,
classifiers) are checked against :mod:`palop.registry`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from typing import Any

from ..errors import ConfigError

__all__ = [
    "AgentConfig",
    "BudgetConfig",
    "ClassifierConfig",
    "DetectorConfig",
    "DomainConfig",
    "EnvConfig",
    "GroundTruthConfig",
    "LabelConfig",
    "NavigateConfig",
    "ObserveConfig",
    "PlanningConfig",
    "RecordConfig",
    "RefineConfig",
    "RunConfig",
    "TrainConfig",
    "ConfigKeyError",
    "LEGACY_AGENT",
    "validate_tree",
    "DEFAULT_CLASSIFIER",
    "DEFAULT_ITERATIONS",
    "DEFAULT_SUFFICIENT",
    "G_SEED",
    "G_TRAIN_OFFSET",
]

DEFAULT_CLASSIFIER = "efficientnet-lite0-linear"
DEFAULT_ITERATIONS = 2000  # the paper's budget a run
DEFAULT_SUFFICIENT = 50  # samples of (t, v) that suffice, unless the environment recommends another
G_SEED = 7  # the seed of every scene's ground-truth set G
G_TRAIN_OFFSET = 1000  # G-train (the offline baseline's training set) is drawn with G's seed + this

# the agent's settings by their short names (the flat agent table of palop 0.2) and where they live now
LEGACY_AGENT = {
    "iterations": "budget.iterations",
    "planner": "planning.planner",
    "plan_timeout": "planning.timeout",
    "pair_order": "planning.pair_order",
    "min_sightings": "planning.min_sightings",
    "max_failures": "planning.max_failures",
    "max_repeats": "planning.max_repeats",
    "sufficient": "observe.sufficient",
    "observe_views": "observe.views",
    "observe_frames": "observe.frames",
    "observe_near": "observe.near",
    "observe_far": "observe.far",
    "observe_viewpoints": "observe.viewpoints",
    "observe_look": "observe.look",
    "observe_tilt": "observe.tilt",
    "mix_others": "observe.mix_others",
    "close_distance": "navigate.close_distance",
    "map_radius": "navigate.map_radius",
    "passive_labels": "label.passive",
    "distinct_views": "label.distinct_views",
    "rebalance": "label.rebalance",
    "other_objects": "label.other_objects",
    "refine": "refine.mode",
    "refine_views": "refine.views",
    "refine_far": "refine.far",
    "observe_budget": "budget.observe",
    "explore_budget": "budget.explore",
    "nav_budget": "budget.navigate",
    "record_frames": "record.every",
    "frame_size": "record.size",
}


class ConfigKeyError(ConfigError):
    """A bad value at a key path of the tree; ``where`` (a file and line, or a flag) is added by the loader."""

    def __init__(self, path: str, detail: str, where: str | None = None) -> None:
        self.path, self.detail, self.where = path, detail, where
        super().__init__(str(self))

    def __str__(self) -> str:
        return (f"{self.where}: " if self.where else "") + f"{self.path}: {self.detail}"


def _f(default: Any, doc: str = "", **meta: Any) -> Any:
    """A field with its default, a one-line doc and its range (``lo``, ``hi``, ``choices``, ``above``)."""
    if isinstance(default, (dict, list)):
        return field(default_factory=lambda: type(default)(default), metadata={"doc": doc, **meta})
    return field(default=default, metadata={"doc": doc, **meta})


def _sub(cls: type) -> Any:
    return field(default_factory=cls)


@dataclass
class EnvConfig:
    """Which environment (a registered name), which scene, and the environment's own settings."""

    name: str = _f("household", "a registered environment (palop envs)", registry="environments")
    scene: str | None = _f(None, "the scene; unset: the environment's default")
    settings: dict[str, Any] = _f({}, "the environment's own settings, e.g. width, height, fieldOfView")


@dataclass
class DomainConfig:
    """The base domain (a shipped name or a PDDL file), its pairs, and how it is compiled."""

    name: str | None = _f(None, "a shipped domain or a PDDL file; unset: the environment's")
    pairs: str = _f("all", "'all', a pairs file, or TYPE:PROP,TYPE:PROP")
    close_to: str | None = _f(None, "the proximity predicate; unset: the shipped domain's, else close_to")
    encoding: str = _f("fast", "how the learning domain is written", choices=("fast", "paper"))
    explored_for: str = _f(
        "pair", "explored_for keyed by the pair's value or by type (the paper's)", choices=("pair", "type")
    )


@dataclass
class PlanningConfig:
    """The planner, which pairs a plan is for, and when the agent gives an object up."""

    planner: str = _f("palop", "a registered planner (palop planners)", registry="planners")
    timeout: float = _f(20.0, "seconds a plan may take", above=0)
    # "plan": every pair's goal at once, in whatever order the planner puts them; "nearest": one pair
    # at a time, kept until done, the pair whose nearest known object is closest first
    pair_order: str = _f("plan", "which pairs a plan is for", choices=("plan", "nearest"))
    min_sightings: int = _f(3, "sightings before an object enters the planning problem", lo=1)
    max_failures: int = _f(3, "failed actions on an object before the agent gives it up", lo=1)
    max_repeats: int = _f(4, "the same action this often in a row with no sample: a loop, the object given up", lo=2)


@dataclass
class ObserveConfig:
    """What makes T[t,v] sufficient and how observe(o, t, v) takes its views."""

    # unset: the environment's recommendation (Environment.agent_settings), else DEFAULT_SUFFICIENT
    sufficient: int | None = _f(None, "samples of (t, v) that make sufficient_obs(t, v) true", lo=1)
    views: int = _f(8, "viewpoints an observe visits", lo=1)
    frames: int = _f(3, "frames at each viewpoint", lo=1)
    near: float = _f(0.45, "viewpoints lie this far from the object's side at least, metres", lo=0)
    far: float = _f(1.4, "... and at most, metres", above=0)
    # "spread": fixed viewpoints spread by angle around the object; "novel": those farthest from the
    # views T[t,v] already holds
    viewpoints: str = _f("spread", "how viewpoints are picked", choices=("spread", "novel"))
    # "turn": 30 degrees left, then right; "jitter": random turns and tilts, seeded
    look: str = _f("turn", "how the frames after the centred one are taken", choices=("turn", "jitter"))
    tilt: float = _f(15.0, "with look = jitter: the largest tilt, degrees", lo=0, hi=45)
    # halfway through each observe of an object whose type has other learned properties, set each of
    # them to its other value by acting, so T[t,p] holds both values of the others too
    mix_others: bool = _f(False, "set the type's other properties to their other value halfway through")


@dataclass
class NavigateConfig:
    """The occupancy map and the proximity predicate."""

    close_distance: float = _f(1.3, "close_to holds within this of the object's side, metres", above=0)
    map_radius: float = _f(0.15, "obstacles grown by this for paths, metres", lo=0)


@dataclass
class LabelConfig:
    """Which views become samples of T, and acting to balance what T holds."""

    passive: bool = _f(True, "label every frame in which an object of known value is seen")
    # a view seen again from the same pose is the same picture: count it once
    distinct_views: bool = _f(False, "label an object's value from each pose once")
    # after each plan step, an object within reach whose pair is done and whose value has at least
    # this many times the other's views in T[t,p] is set to the other value by acting (0: off)
    rebalance: float = _f(0.0, "0 (off) or a ratio of views >= 1", lo=0)
    # after each plan step, an object within reach whose pair is done but whose value is unknown is
    # set by acting to the value T[t,p] has fewer views of
    other_objects: bool = _f(False, "set a second object of a done pair's type by acting")


@dataclass
class RefineConfig:
    """What the budget left after the goal holds is spent on."""

    # "none": the episode ends; "unsure": revisit objects the classifiers are most wrong or unsure
    # about, from viewpoints the data lack, and retrain; "cycle": the same visits, least visited first
    mode: str = _f("none", "after the goal", choices=("none", "unsure", "cycle"))
    views: int = _f(3, "viewpoints a refine visit goes to", lo=1)
    far: float = _f(2.5, "refine viewpoints at most this far from the object's side, metres", above=0)
    # in the main loop, not after the goal: right after a pair's Train action, up to this many visits
    # to the object and value its new classifier is most unsure about (as "unsure" picks), each
    # retraining it, while that held-out loss is at least ``confident``
    after_train: int = _f(0, "visits after each Train action while the pair is unsure (0: off)", lo=0)
    confident: float = _f(
        0.3, "held-out mean cross-entropy below which a pair is sure (a coin's: ln 2 = 0.69)", above=0
    )


@dataclass
class BudgetConfig:
    """Low-level operations (one environment step each): the run's and each routine's."""

    iterations: int = _f(DEFAULT_ITERATIONS, "low-level operations the run may spend", lo=1, hi=10_000_000)
    observe: int = _f(120, "low-level operations an observe may spend", lo=1)
    explore: int = _f(250, "low-level operations an explore_for may spend", lo=1)
    navigate: int = _f(80, "low-level operations one navigation may spend", lo=1)


@dataclass
class RecordConfig:
    """The frames kept, small, for ``palop view``."""

    every: int = _f(1, "keep every k-th frame (0: none)", lo=0)
    size: int = _f(128, "the recorded frames' width, pixels", lo=16, hi=4096)


@dataclass
class AgentConfig:
    """How the agent behaves (Algorithm 1 and its executor); nothing here names a domain."""

    seed: int = _f(0, "the episode's seed (the start pose)", lo=0, hi=2**31 - 1)
    checkpoint_s: float = _f(
        10.0,
        "seconds of the episode between checkpoints, each after a high-level action (0: after every one); "
        "a resume redoes what came after the last, to the same result",
        lo=0,
    )
    planning: PlanningConfig = _sub(PlanningConfig)
    observe: ObserveConfig = _sub(ObserveConfig)
    navigate: NavigateConfig = _sub(NavigateConfig)
    label: LabelConfig = _sub(LabelConfig)
    refine: RefineConfig = _sub(RefineConfig)
    budget: BudgetConfig = _sub(BudgetConfig)
    record: RecordConfig = _sub(RecordConfig)

    def resolve(self, recommended: dict[str, Any] | None = None) -> AgentConfig:
        """Fill what is unset: the environment's recommendation (``Environment.agent_settings``), else
        palop's default. A small world of easy pairs (grid) recommends fewer samples a value."""
        from dataclasses import replace

        if self.observe.sufficient is not None:
            return self
        n = int((recommended or {}).get("sufficient", DEFAULT_SUFFICIENT))
        return replace(self, observe=replace(self.observe, sufficient=n))

    @classmethod
    def short(cls, **settings: Any) -> AgentConfig:
        """An AgentConfig from short names: ``AgentConfig.short(iterations=400, sufficient=20)``
        (:data:`LEGACY_AGENT` says where each lives; ``seed`` is the agent's own)."""
        from dataclasses import replace

        agent = cls(seed=int(settings.pop("seed", 0)))
        for k, v in settings.items():
            if k not in LEGACY_AGENT:
                raise ConfigError(f"unknown agent setting {k!r} (short names: {', '.join(LEGACY_AGENT)})")
            group, leaf = LEGACY_AGENT[k].split(".")
            agent = replace(agent, **{group: replace(getattr(agent, group), **{leaf: v})})
        return agent

    def validate(self) -> None:
        """Every value in range; the message names the key path (``agent.observe.views``)."""
        validate_tree(self, "agent")

    @property
    def sufficient(self) -> int:
        """Samples of (t, v) that suffice (after :meth:`resolve`)."""
        return int(self.observe.sufficient or DEFAULT_SUFFICIENT)


NOISE_KEYS = ("miss", "fp", "confuse", "jitter")


@dataclass
class DetectorConfig:
    """What finds objects: a registered kind and its keyword options.

    ``gt`` (the simulator's segmentation, the paper's GTD), ``noisy`` (options ``miss``, ``fp``,
    ``confuse``, ``jitter``), ``learned`` (option ``weights``: a file, unset: palop's own, the paper's
    ND; ``score``: its score threshold, unset: the F1-best one its weights were evaluated at), or a
    registered kind (its options are its keyword arguments).
    """

    kind: str = _f("gt", "a registered detector (palop detectors)", registry="detectors")
    options: dict[str, Any] = _f({}, "the detector's keyword arguments")

    @classmethod
    def from_spec(cls, spec: str) -> DetectorConfig:
        """``gt``, ``noisy:0.2`` (every rate 0.2, jitter half), ``noisy:miss=0.2,fp=0.1``,
        ``learned[:WEIGHTS]``, or ``NAME[:ARG]`` (ARG passed as ``arg=``)."""
        name, _, arg = spec.strip().partition(":")
        if not arg:
            return cls(name)
        if name == "noisy":
            return cls(name, parse_noise(arg))
        if name == "learned":
            return cls(name, {"weights": arg})
        return cls(name, {"arg": arg})

    @property
    def spec(self) -> str:
        """The shorthand of this detector (recorded with each sample and in the viewer)."""
        o = self.options
        if not o:
            return self.kind
        if self.kind == "learned" and set(o) == {"weights"}:
            return f"learned:{o['weights']}"
        if set(o) == {"arg"}:
            return f"{self.kind}:{o['arg']}"
        return f"{self.kind}:" + ",".join(f"{k}={v}" for k, v in o.items())

    @property
    def label(self) -> str:
        """The variant name of runs with this detector: gtd (ground truth), nd (learned), else the kind."""
        return {"gt": "gtd", "learned": "nd"}.get(self.kind, self.kind)


def parse_noise(spec: str) -> dict[str, float]:
    """'0.2' or 'miss=0.2,fp=0.1,...' -> the noisy detector's rates."""
    spec = spec.strip()
    try:
        if "=" not in spec:
            x = float(spec)
            return {"miss": x, "fp": x, "confuse": x, "jitter": x / 2}
        out = {k: 0.0 for k in NOISE_KEYS}
        for part in spec.split(","):
            k, _, v = part.partition("=")
            k = k.strip()
            if k not in NOISE_KEYS:
                raise ConfigError(
                    f"noisy detector: unknown rate {k!r} (known: {', '.join(NOISE_KEYS)}) in --detector noisy:{spec}"
                )
            out[k] = float(v)
        return out
    except ValueError as e:
        raise ConfigError(f"noisy detector: cannot read {spec!r}; use noisy:0.2 or noisy:miss=0.2,fp=0.1") from e


BALANCE = ("none", "classes", "objects", "objects+classes")
LAYERS = {
    "head": "the last layer's features, averaged over the crop (1280)",
    "stages": "those and the average of each stage's output from 40 channels up (1280 + 744)",
}


@dataclass
class ClassifierConfig:
    """How rho[t,p] is built and trained (the kind, input size, epochs, learning rates, threshold)."""

    kind: str = _f(
        DEFAULT_CLASSIFIER, "a registered classifier kind (palop classifiers), or none", registry="classifiers"
    )
    input_size: int = _f(96, "crops are resized to this, pixels", lo=32, hi=512)
    epochs: int = _f(10, "epochs of fine-tuning (the paper's 10)", lo=1, hi=10_000)
    lr: float = _f(1e-4, "the fine-tuning learning rate (the paper's 1e-4)", above=0)
    batch_size: int = _f(32, "crops a batch", lo=1, hi=65_536)
    threshold: float = _f(0.5, "p holds when the probability is above this (the paper's 0.5)", lo=0, hi=1)
    threads: int = _f(1, "torch threads a training", lo=1, hi=256)
    seed: int = _f(0, "the training's seed", lo=0, hi=2**31 - 1)
    flip: bool = _f(True, "random horizontal flips while training")
    linear_epochs: int = _f(300, "full-batch steps of the linear head", lo=1, hi=100_000)
    linear_lr: float = _f(1e-2, "the linear head's learning rate", above=0)
    linear_weight_decay: float = _f(1e-1, "the linear head's weight decay", lo=0)
    # "none" (each crop alike), "classes" (both values weigh the same), "objects" (each object's crops of
    # a value weigh as one object), "objects+classes" (both)
    balance: str = _f("objects", "how training samples are weighted", choices=BALANCE)
    # extra training copies of each crop, each made smaller, cut and lit differently
    augment: int = _f(1, "augmented copies of each crop", lo=0, hi=16)
    distinct: bool = _f(False, "identical crops of the same object and value count once")
    layers: str = _f("stages", "the linear kind's features", choices=tuple(LAYERS))

    @classmethod
    def from_spec(cls, spec: str) -> ClassifierConfig:
        """A classifier spec, ``KIND`` or ``KIND:key=value,key=value`` (any field of this config),
        e.g. ``efficientnet-lite0-linear:balance=objects,linear_weight_decay=0.1``."""
        kind, _, opts = (spec or DEFAULT_CLASSIFIER).partition(":")
        kw: dict[str, object] = {}
        known = {f.name: f for f in fields(cls)}
        for item in filter(None, (o.strip() for o in opts.split(","))):
            key, eq, value = item.partition("=")
            key = key.strip()
            if not eq or key not in known or key == "kind":
                raise ConfigError(
                    f"classifier spec {spec!r}: {item!r} is not key=value with key one of "
                    f"{', '.join(k for k in known if k != 'kind')} (--classifier, classifier)"
                )
            default = getattr(cls(), key)
            try:
                if isinstance(default, bool):
                    if value.strip().lower() not in ("true", "false", "1", "0"):
                        raise ValueError(value)
                    kw[key] = value.strip().lower() in ("true", "1")
                else:
                    kw[key] = type(default)(value.strip())
            except ValueError:
                raise ConfigError(
                    f"classifier spec {spec!r}: {key} must be a {type(default).__name__}, got {value!r} "
                    "(--classifier, classifier)"
                ) from None
        return cls(kind=kind.strip(), **kw)  # type: ignore[arg-type]

    @classmethod
    def from_flags(
        cls,
        kind: str,
        epochs: int | None = None,
        lr: float | None = None,
        input_size: int | None = None,
        balance: str | None = None,
    ) -> ClassifierConfig:
        """The config that ``--epochs``, ``--lr``, ``--input-size`` and ``--balance`` ask for, for any
        kind: for the linear head (full-batch steps on cached features) ``--epochs`` and ``--lr`` set
        ``linear_epochs`` and ``linear_lr``."""
        from dataclasses import replace

        c = cls.from_spec(kind)
        if input_size is not None:
            c = replace(c, input_size=input_size)
        if balance is not None:
            c = replace(c, balance=balance)
        if c.kind == "efficientnet-lite0-linear":
            return replace(
                c,
                linear_epochs=epochs if epochs is not None else c.linear_epochs,
                linear_lr=lr if lr is not None else c.linear_lr,
            )
        return replace(c, epochs=epochs if epochs is not None else c.epochs, lr=lr if lr is not None else c.lr)

    @property
    def trains(self) -> bool:
        """False for kind ``none``: the Train action only records."""
        return self.kind != "none"

    def validate(self) -> None:
        """Every field in range, the kind registered; the message names the key."""
        validate_tree(self, "classifier")


@dataclass
class TrainConfig:
    """What is scored at the end of a run."""

    # the paper scores the models its Train actions made (pairs it left untrained are trained on what T
    # holds); true: every pair is retrained on all of T at the run's end (the agent's own models kept
    # in models-agent/)
    retrain_final: bool = _f(False, "retrain every pair on all of T at the run's end")


@dataclass
class GroundTruthConfig:
    """The ground-truth sets: G (scored against) and G-train (the offline baseline's training set)."""

    poses: int = _f(600, "random poses G is rendered from", lo=1, hi=1_000_000)
    seed: int = _f(G_SEED, "G's seed; G-train's is this + 1000", lo=0, hi=2**31 - 1)

    @property
    def train_seed(self) -> int:
        """G-train's seed: a disjoint set of the same scene."""
        return self.seed + G_TRAIN_OFFSET


@dataclass
class RunConfig:
    """One agent run: the whole tree, saved resolved in the run directory (``config.json``)."""

    env: EnvConfig = _sub(EnvConfig)
    domain: DomainConfig = _sub(DomainConfig)
    agent: AgentConfig = _sub(AgentConfig)
    detector: DetectorConfig = _sub(DetectorConfig)
    classifier: ClassifierConfig = _sub(ClassifierConfig)
    train: TrainConfig = _sub(TrainConfig)
    groundtruth: GroundTruthConfig = _sub(GroundTruthConfig)

    def __post_init__(self) -> None:
        # the shorthands: RunConfig(detector="noisy:0.2", classifier="none")
        if isinstance(self.detector, str):
            self.detector = DetectorConfig.from_spec(self.detector)
        if isinstance(self.classifier, str):
            self.classifier = ClassifierConfig.from_spec(self.classifier)

    def validate(self) -> None:
        """Every value in range and every registered name known, else ConfigKeyError naming its key path."""
        validate_tree(self)

    def to_dict(self) -> dict[str, Any]:
        """The tree as plain JSON-ready dicts (what config.json holds)."""
        return asdict(self)


def _want(meta: Any, kind: str) -> str:
    parts = []
    if "lo" in meta:
        parts.append(f">= {meta['lo']:g}")
    if "above" in meta:
        parts.append(f"> {meta['above']:g}")
    if "hi" in meta:
        parts.append(f"<= {meta['hi']:g}")
    return f"expected {kind} " + " and ".join(parts)


def validate_tree(node: Any, path: str = "") -> None:
    """Check every field of a config dataclass (and its tables) against its metadata, then the
    cross-field rules; raises :class:`ConfigKeyError` naming the first bad key path."""
    for f in fields(node):
        key = f"{path}.{f.name}" if path else f.name
        v = getattr(node, f.name)
        if is_dataclass(v):
            validate_tree(v, key)
            continue
        meta = f.metadata
        if v is None:
            continue
        if isinstance(v, float) and not math.isfinite(v):
            raise ConfigKeyError(key, f"expected a finite number, got {v!r}")
        kind = "an integer" if isinstance(v, int) else "a number"
        if "lo" in meta and v < meta["lo"] or "hi" in meta and v > meta["hi"] or "above" in meta and v <= meta["above"]:
            raise ConfigKeyError(key, f"{_want(meta, kind)}, got {v!r}")
        if "choices" in meta and v not in meta["choices"]:
            raise ConfigKeyError(key, f"expected one of {', '.join(map(repr, meta['choices']))}, got {v!r}")
        if "registry" in meta and not (meta["registry"] == "classifiers" and v == "none"):
            from .. import registry

            try:
                getattr(registry, meta["registry"].upper()).entry(v)
            except ConfigError as e:
                raise ConfigKeyError(key, str(e)) from None
    _cross_checks(node, path)


def _cross_checks(node: Any, path: str) -> None:
    if isinstance(node, ObserveConfig) and not node.near < node.far:
        raise ConfigKeyError(f"{path}.near", f"expected below far ({node.far:g}), got {node.near:g}")
    if isinstance(node, LabelConfig) and node.rebalance != 0 and node.rebalance < 1:
        raise ConfigKeyError(f"{path}.rebalance", f"expected 0 (off) or a ratio >= 1, got {node.rebalance:g}")
    if isinstance(node, AgentConfig) and node.refine.far <= node.observe.near:
        raise ConfigKeyError(
            f"{path}.refine.far", f"expected above observe.near ({node.observe.near:g}), got {node.refine.far:g}"
        )
    if isinstance(node, EnvConfig) and node.scene is not None:
        if not node.scene or "/" in node.scene or node.scene.startswith("."):
            raise ConfigKeyError(f"{path}.scene", f"expected a scene name, got {node.scene!r}")
    if isinstance(node, DetectorConfig):
        _check_detector(node, path)


def _check_detector(d: DetectorConfig, path: str) -> None:
    o = d.options
    if d.kind == "noisy":
        for k, v in o.items():
            if k not in (*NOISE_KEYS, "seed", "min_pixels"):
                raise ConfigKeyError(f"{path}.options.{k}", f"not a noisy detector option ({', '.join(NOISE_KEYS)})")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ConfigKeyError(f"{path}.options.{k}", f"expected a number >= 0, got {v!r}")
            if k in ("miss", "confuse") and v > 1:
                raise ConfigKeyError(f"{path}.options.{k}", f"expected a rate within [0, 1], got {v!r}")
    elif d.kind == "learned":
        for k, v in o.items():
            if k not in ("weights", "score"):
                raise ConfigKeyError(
                    f"{path}.options.{k}", "the learned detector takes weights (a file) and score (its threshold)"
                )
            if k == "weights" and (not isinstance(v, str) or not v):
                raise ConfigKeyError(f"{path}.options.weights", f"expected a file name, got {v!r}")
            if k == "score" and (isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1):
                raise ConfigKeyError(f"{path}.options.score", f"expected a score threshold within (0, 1), got {v!r}")
