"""The config tree: one run's environment, domain, agent, detector and classifier, each default once.

``RunConfig`` is what ``palop run`` builds from its flags, what an experiment's TOML ``[run]`` tables
load into (a nested ``[run.agent]`` table and so on), and what every run directory saves as
``config.json``, resolved, so a run can be read and resumed without the command that made it.
``validate()`` names the bad key and the flag or TOML key to change; :func:`from_dict` refuses
unknown keys and wrong value types, saying where.
"""

from __future__ import annotations

from dataclasses import MISSING, asdict, dataclass, field, fields, is_dataclass
from typing import Any, get_type_hints

from .errors import ConfigError

__all__ = [
    "AgentConfig",
    "EnvConfig",
    "DomainConfig",
    "RunConfig",
    "from_dict",
    "DEFAULT_CLASSIFIER",
    "DEFAULT_ITERATIONS",
    "DEFAULT_SUFFICIENT",
]

DEFAULT_CLASSIFIER = "efficientnet-lite0-linear"
DEFAULT_ITERATIONS = 2000  # the paper's budget a run
DEFAULT_SUFFICIENT = 50  # samples of (t, v) that suffice, unless the environment recommends another


@dataclass
class AgentConfig:
    """How the agent behaves (Algorithm 1 and its executor); nothing here names a domain."""

    iterations: int = DEFAULT_ITERATIONS
    seed: int = 0
    planner: str = "palop"
    plan_timeout: float = 20.0
    sufficient: int | None = None  # samples of (t, v) that make sufficient_obs(t, v) true; None: see resolve()
    min_sightings: int = 3  # sightings before an anchor enters the problem
    close_distance: float = 1.3  # the proximity predicate holds within this of the object's side, metres
    observe_views: int = 8  # viewpoints an observe(o, t, v) visits
    observe_frames: int = 3  # frames at each viewpoint: centred, turned 30 degrees left and right
    observe_near: float = 0.45  # observe's viewpoints lie this far from the object's side at least, metres
    observe_far: float = 1.4  # ... and at most
    observe_budget: int = 120  # low-level operations an observe may spend
    # how observe picks its viewpoints: "spread" (the paper's rule: fixed viewpoints spread by angle
    # around the object) or "novel" (those farthest, in distance and bearing, from the views T[t,v]
    # already holds: what the data lack)
    observe_viewpoints: str = "spread"
    # how observe takes its frames at a viewpoint after the centred one: "turn" (turned 30 degrees
    # left, then right: the lattice's headings, the camera's tilt unchanged) or "jitter" (turned by
    # 10-30 degrees to alternate sides and tilted by up to observe_tilt degrees, both drawn at random
    # (seeded by the run's seed and the iteration), as G's random poses vary; back to the centred
    # pose after the last frame)
    observe_look: str = "turn"
    observe_tilt: float = 15.0  # with observe_look = "jitter": the largest tilt, degrees
    # after the goal holds, what is left of the budget: "none" (the paper's: the episode ends),
    # "unsure" (revisit objects of known value the learned classifiers are most wrong or unsure
    # about, from viewpoints the data lack, up to refine_far away, and retrain) or "cycle" (the same
    # visits, least visited first: the control); palop.agent.refine
    refine: str = "none"
    # G draws every property of an object at random, the agent's plans leave each object as they
    # found it or with the property off: halfway through each observe (and refine visit) of an
    # object whose type has other learned properties, set each of them to its other value by acting,
    # so T[t,p] holds both values of p beside both values of the others (off: the paper's)
    mix_others: bool = False
    # the agent's plans leave each object in one value for the rest of the run, so passive labels pile
    # that value up while the other has the sufficient few views of one observe: after each plan
    # step, an object within reach whose pair is done and whose current value has at least
    # `rebalance` times the other's views in T[t,p] is set to the other value by acting (at most one
    # an action; 0: off, the paper's)
    rebalance: float = 0.0
    # the plans learn a pair from the first object of its type they reach, and passive labels only
    # label objects of known value, so a second object of the type never enters T: after each plan
    # step, an object within reach whose pair is done but whose value the agent does not know is set
    # by acting to the value T[t,p] has fewer views of (once an object and property), and refine
    # visits take such objects before the known ones (off: the paper's)
    other_objects: bool = False
    refine_views: int = 3  # viewpoints a refine visit goes to
    refine_far: float = 2.5  # ... at most this far from the object's side, metres
    # which pairs a plan is for: "plan" (the paper's: every pair's goal at once, in whatever order the
    # planner puts them) or "nearest" (one pair at a time, kept until done: the pair whose nearest
    # known object is closest; pairs with no object known yet, that need exploring, last)
    pair_order: str = "plan"
    explore_budget: int = 250  # low-level operations an explore_for may spend
    nav_budget: int = 80  # low-level operations one navigation may spend
    map_radius: float = 0.15  # obstacles grown by this for paths (optimistic: the environment refuses a bad move)
    passive_labels: bool = True  # label every frame in which an object of known value is seen
    # label an object's known value from each pose once (position and heading, to the millimetre):
    # a view seen again from the same pose is the same picture, so T[t,v] and `sufficient` count
    # distinct views. Off (the paper's): only a passive label equal to the object's last one is skipped
    distinct_views: bool = False
    max_failures: int = 3  # failed actions on an object before the agent gives it up
    max_repeats: int = 4  # the same action on an object this often in a row, no sample added: a loop
    record_frames: int = 1  # keep every k-th frame, small, for `palop view` (0: none)
    frame_size: int = 128  # the recorded frames' width, pixels

    def resolve(self, recommended: dict[str, Any] | None = None) -> AgentConfig:
        """Fill what is unset: the environment's recommendation (``Environment.agent_settings``), else
        palop's default. A small world of easy pairs (grid) recommends fewer samples a value."""
        from dataclasses import replace

        rec = recommended or {}
        return replace(
            self,
            sufficient=self.sufficient
            if self.sufficient is not None
            else int(rec.get("sufficient", DEFAULT_SUFFICIENT)),
        )

    def validate(self) -> None:
        """Raise ConfigError naming the first bad value and its flag."""
        if self.sufficient is not None and self.sufficient < 1:
            raise ConfigError(f"sufficient must be at least 1, got {self.sufficient} (--sufficient)")
        for name, low, flag in (
            ("iterations", 1, "--iterations"),
            ("observe_views", 1, "[run.agent] observe_views"),
            ("observe_frames", 1, "[run.agent] observe_frames"),
            ("min_sightings", 1, "[run.agent] min_sightings"),
            ("max_failures", 1, "[run.agent] max_failures"),
            ("max_repeats", 2, "[run.agent] max_repeats"),
            ("record_frames", 0, "[run.agent] record_frames"),
            ("frame_size", 16, "[run.agent] frame_size"),
            ("observe_budget", 1, "[run.agent] observe_budget"),
            ("explore_budget", 1, "[run.agent] explore_budget"),
            ("nav_budget", 1, "[run.agent] nav_budget"),
        ):
            if getattr(self, name) < low:
                raise ConfigError(f"{name} must be at least {low}, got {getattr(self, name)} ({flag})")
        if self.seed < 0:
            raise ConfigError(f"seed must be 0 or more, got {self.seed} (--seed)")
        from .planning.base import PLANNERS

        PLANNERS.entry(self.planner)  # an unknown planner fails here, before a run directory exists
        if not 0 <= self.observe_near < self.observe_far:
            raise ConfigError(
                f"[run.agent] observe_near must be >= 0 and below observe_far, got {self.observe_near}, {self.observe_far}"
            )
        if self.observe_look not in ("turn", "jitter"):
            raise ConfigError(f"[run.agent] observe_look must be 'turn' or 'jitter', got {self.observe_look!r}")
        if self.rebalance != 0 and self.rebalance < 1:
            raise ConfigError(
                f"[run.agent] rebalance must be 0 (off) or at least 1 (a ratio of views), got {self.rebalance}"
            )
        if not 0 <= self.observe_tilt <= 45:
            raise ConfigError(f"[run.agent] observe_tilt must be within 0-45 degrees, got {self.observe_tilt}")
        if self.observe_viewpoints not in ("spread", "novel"):
            raise ConfigError(
                f"[run.agent] observe_viewpoints must be 'spread' or 'novel', got {self.observe_viewpoints!r}"
            )
        if self.refine not in ("none", "unsure", "cycle"):
            raise ConfigError(f"[run.agent] refine must be 'none', 'unsure' or 'cycle', got {self.refine!r}")
        if self.refine_views < 1 or self.refine_far <= self.observe_near:
            raise ConfigError(
                f"[run.agent] refine_views must be at least 1 and refine_far above observe_near, "
                f"got {self.refine_views}, {self.refine_far}"
            )
        if self.pair_order not in ("plan", "nearest"):
            raise ConfigError(f"[run.agent] pair_order must be 'plan' or 'nearest', got {self.pair_order!r}")
        if self.plan_timeout <= 0 or self.close_distance <= 0 or self.map_radius < 0:
            raise ConfigError("plan_timeout and close_distance must be positive, map_radius not negative")


@dataclass
class EnvConfig:
    """Which environment (a registered name), which scene, and the environment's own settings."""

    name: str = "household"
    scene: str | None = None  # None: the environment's default scene
    settings: dict[str, Any] = field(default_factory=dict)  # e.g. width, height, fieldOfView

    def validate(self) -> None:
        """The environment must be registered and the scene a plain name."""
        from .envs.registry import ENVIRONMENTS

        ENVIRONMENTS.entry(self.name)
        if self.scene is not None and (not self.scene or "/" in self.scene or self.scene.startswith(".")):
            raise ConfigError(f"scene {self.scene!r} is not a scene name (--scene)")


@dataclass
class DomainConfig:
    """The base domain (a shipped name or a PDDL file), its pairs, and how it is compiled."""

    name: str | None = None  # None: the environment's domain (household for household, ...)
    pairs: str = "all"  # 'all', a pairs file, or TYPE:PROP,TYPE:PROP
    close_to: str | None = None  # the proximity predicate; None: the shipped domain's, else close_to
    encoding: str = "fast"
    explored_for: str = "pair"

    def validate(self) -> None:
        """Encoding and explored_for must be known modes."""
        if self.encoding not in ("fast", "paper"):
            raise ConfigError(f"encoding must be fast or paper, not {self.encoding!r} (--encoding)")
        if self.explored_for not in ("pair", "type"):
            raise ConfigError(f"explored_for must be pair or type, not {self.explored_for!r} (--explored-for)")


@dataclass
class RunConfig:
    """One agent run: the whole tree, saved resolved in the run directory."""

    env: EnvConfig = field(default_factory=EnvConfig)
    domain: DomainConfig = field(default_factory=DomainConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    detector: str = "gt"  # a detector spec: gt, noisy:RATE, learned[:WEIGHTS], or registered
    classifier: str = DEFAULT_CLASSIFIER  # what the Train action trains; 'none' records only

    def validate(self) -> None:
        """Validate every table; unknown registry names get "did you mean"."""
        self.env.validate()
        self.domain.validate()
        self.agent.validate()
        from .perception.detector import DETECTORS

        DETECTORS.entry(self.detector.partition(":")[0])
        if self.classifier != "none":
            from .learn.classifiers import ClassifierConfig

            ClassifierConfig.from_spec(self.classifier).validate()

    def to_dict(self) -> dict[str, Any]:
        """The tree as plain JSON-ready dicts (what config.json holds)."""
        return asdict(self)


def from_dict(cls: type, data: dict[str, Any], where: str = "config") -> Any:
    """Build dataclass ``cls`` from a dict, refusing unknown keys and wrong value types.

    ``where`` names the place for messages (``experiments/x.toml [run.agent]``).
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a table, got {type(data).__name__}")
    hints = get_type_hints(cls)
    names = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(names))
    if unknown:
        import difflib

        hint = difflib.get_close_matches(unknown[0], list(names), n=1)
        raise ConfigError(
            f"{where}: unknown key {unknown[0]!r}"
            + (f" (did you mean {hint[0]!r}?)" if hint else "")
            + f"; keys: {', '.join(names)}"
        )
    kw: dict[str, Any] = {}
    for k, v in data.items():
        t = hints[k]
        if is_dataclass(t):
            kw[k] = from_dict(t, v, f"{where}.{k}")  # type: ignore[arg-type]
        else:
            kw[k] = _check_type(v, t, f"{where}: {k}")
    for f in fields(cls):
        if f.name not in kw and f.default is MISSING and f.default_factory is MISSING:  # type: ignore[misc]
            raise ConfigError(f"{where}: missing key {f.name!r}")
    return cls(**kw)


def _check_type(v: Any, t: Any, where: str) -> Any:
    """Accept ``v`` for annotation ``t`` (int for float too; None only where the type allows it)."""
    args = getattr(t, "__args__", ())
    if t is Any:
        return v
    if args and type(None) in args:
        if v is None:
            return None
        t = next(a for a in args if a is not type(None))
    origin = getattr(t, "__origin__", t)
    if origin is float and isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v)
    if origin is int and isinstance(v, bool):
        raise ConfigError(f"{where} must be an integer, got {v!r}")
    if isinstance(origin, type) and not isinstance(v, origin):
        want = {
            int: "an integer",
            float: "a number",
            str: "a string",
            bool: "true or false",
            dict: "a table",
            list: "a list",
        }.get(origin, origin.__name__)
        raise ConfigError(f"{where} must be {want}, got {v!r}")
    return v
