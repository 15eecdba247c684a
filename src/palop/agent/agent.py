"""Algorithm 1: extend the domain, plan, pop an action, apply its schema effects, execute it, sense, replan.

The agent stands on the Environment interface only. Its symbolic state ``s`` holds facts of the
compiled learning domain; each high-level action of a plan is executed as low-level operations
(each one environment step, one iteration of the budget) by the executor methods ``_exec_*``;
sensing after each one updates the map, the anchors, the dataset (labels from the agent's own
actions), and after each high-level action puts the true values back into ``s`` (sufficient_obs
from the real counts, explored_for only after real exploration, property values from failed
"already ..." actions), and the agent replans.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import ConfigError, PalopError
from ..learn.datasets import Dataset
from ..pddl import Pair, compile_learning_domain
from ..pddl.ast import Fact
from ..pddl.semantics import Universe, apply_action
from ..perception import Anchorer, Detector, make_detector
from ..planning import Plan, make_planner
from .mapping import Lattice, OccupancyMap

__all__ = ["AgentConfig", "Agent", "RecordingTrainer", "OutOfBudget"]

ENV_ACTION = {"open": "OpenObject", "close": "CloseObject", "toggle_on": "ToggleObjectOn",
              "toggle_off": "ToggleObjectOff", "dirty": "DirtyObject", "clean": "CleanObject",
              "fill": "FillObjectWithLiquid", "empty": "EmptyLiquidFromObject"}
# base action -> (property, value it sets)
SETS = {"open": ("is_open", True), "close": ("is_open", False), "toggle_on": ("toggled", True),
        "toggle_off": ("toggled", False), "dirty": ("dirty", True), "clean": ("dirty", False),
        "fill": ("filled", True), "empty": ("filled", False)}
DERIVED = {"all_viewed", "done", "free_close_to"}
PROPS = {p for p, _ in SETS.values()}


class OutOfBudget(Exception):
    """The iteration budget is spent (raised inside a low-level loop, caught by the main loop)."""


@dataclass
class AgentConfig:
    scene: str = "kitchen_25"
    seed: int = 0
    iterations: int = 2000
    detector: str = "gt"
    planner: str = "palop"
    encoding: str = "fast"
    explored_for: str = "pair"
    sufficient: int = 50          # samples of (t, v) that make sufficient_obs(t, v) true
    min_sightings: int = 3        # sightings before an anchor enters the problem
    close_distance: float = 1.3   # close_to(o): o's estimated centre within this of the agent, metres
    observe_views: int = 8        # viewpoints an observe(o, t, v) visits
    observe_frames: int = 3       # frames at each viewpoint: centred, turned 30 degrees left and right
    observe_budget: int = 120     # low-level operations an observe may spend
    explore_budget: int = 250     # low-level operations an explore_for may spend
    nav_budget: int = 80          # low-level operations one navigation may spend
    map_radius: float = 0.15      # obstacles grown by this for paths (optimistic: the environment refuses a bad move)
    passive_labels: bool = True   # label every frame in which an object of known value is seen
    max_failures: int = 3         # failed actions on an object before the agent gives it up
    max_repeats: int = 4          # the same action on an object this often in a row, no sample added: a loop
    plan_timeout: float = 20.0
    width: int = 224
    height: int = 224
    fov: float = 90.0

    def validate(self) -> None:
        if self.iterations < 1:
            raise ConfigError(f"iterations must be at least 1, got {self.iterations} (--iterations)")
        if self.sufficient < 1:
            raise ConfigError(f"sufficient must be at least 1, got {self.sufficient} (--sufficient)")
        if self.observe_views < 1 or self.min_sightings < 1:
            raise ConfigError("observe_views and min_sightings must be at least 1")
        if self.max_repeats < 2:
            raise ConfigError(f"max_repeats must be at least 2, got {self.max_repeats}")


class RecordingTrainer:
    """The Train action's hand-over point: records what would be trained (the learning stage plugs in here)."""

    name = "record"

    def train(self, pair: Pair, dataset: Dataset, run_dir: Path) -> dict:
        return {"pair": str(pair), "trained": False, "positives": dataset.count(pair.type, pair.prop, True),
                "negatives": dataset.count(pair.type, pair.prop, False)}


@dataclass
class _Counters:
    iteration: int = 0
    plans: int = 0
    plan_seconds: float = 0.0
    train_seconds: float = 0.0
    actions: dict[str, int] = field(default_factory=dict)
    failures: dict[str, int] = field(default_factory=dict)


class Agent:
    def __init__(self, env, base_domain, pairs: list[Pair], config: AgentConfig, run_dir: Path, run_name: str,
                 dataset: Dataset, detector: Detector | None = None, trainer=None, segment: int = 0,
                 start_iteration: int = 0, progress: Callable[[dict], None] | None = None,
                 audit: Callable | None = None) -> None:
        config.validate()
        self.env, self.cfg, self.run_dir, self.run = env, config, Path(run_dir), run_name
        self.pairs = list(pairs)
        self.c = compile_learning_domain(base_domain, self.pairs, encoding=config.encoding,  # type: ignore[arg-type]
                                         explored_for=config.explored_for)  # type: ignore[arg-type]
        self.actions = self.c.domain.actions
        self.aux = set(self.c.added.get("auxiliary_actions", []))
        self.planner = make_planner(config.planner)
        self.detector = detector or make_detector(config.detector)
        self.trainer = trainer or RecordingTrainer()
        self.ds = dataset
        self.segment = segment
        self.progress = progress
        self.audit = audit
        self.types = {p.type for p in self.pairs}
        self.props_of: dict[str, list[str]] = {}
        for p in self.pairs:
            self.props_of.setdefault(p.type, []).append(p.prop)
        self.anchorer = Anchorer(min_sightings=config.min_sightings)
        self.state: set[Fact] = set()
        self.objects: dict[str, str] = {}   # constant -> type, the problem's objects
        self.ignored: set[str] = set()
        self.fail_count: dict[str, int] = {}
        self.repeat: tuple[str, int] = ("", 0)  # the last action and how often in a row it added nothing
        self.acted: dict[tuple[str, str], bool] = {}  # (object, property) -> the value the agent's own action set
        self.n = _Counters(iteration=start_iteration)
        self.budget_end = start_iteration + config.iterations
        self.last_label_pose: dict[tuple[str, str], tuple] = {}
        self.map_explored = False
        self.visited: set = set()
        self.tentative: str | None = None
        self._last_lattice = None
        self.last_crop: dict[str, tuple[int, np.ndarray]] = {}
        self.beliefs: dict[str, float] = {}
        self.merges: list[tuple[str, str, int]] = []
        self.trained: dict[str, dict] = {}
        self.obs = None
        self.sightings: list = []
        self.path: list[tuple[float, float]] = []
        self.trace_fh = open(self.run_dir / "trace.jsonl", "a", buffering=1)

    # ------------------------------------------------------------------------------------------
    # the control loop
    # ------------------------------------------------------------------------------------------
    def pair_done(self, p: Pair) -> bool:
        tc, vp, vn = self.c.type_const[p.type], self.c.value(p.prop, True), self.c.value(p.prop, False)
        if ("learned", tc, vp, vn) in self.state:
            return True
        if self.c.explored_for == "type":
            return ("explored_for", tc) in self.state
        return ("explored_for", tc, vp) in self.state or ("explored_for", tc, vn) in self.state

    def run_loop(self) -> dict:
        t0 = time.perf_counter()
        self.obs = self.env.reset(seed=self.cfg.seed + 1000 * self.segment, scene=self.cfg.scene)
        self.origin = self.obs.pose[:2]
        self.map = OccupancyMap(self.origin, agent_radius=self.cfg.map_radius)
        self.lattice = Lattice(self.origin, self.obs.pose[2] % 90, step=0.25)
        self._sense(self.obs)
        stop = "budget"
        try:
            self._scan()
            self.visited.add((float(self.obs.pose[0]), float(self.obs.pose[1])))
            while True:
                if all(self.pair_done(p) for p in self.pairs):
                    stop = "goal"
                    break
                if self.n.iteration >= self.budget_end:
                    break
                self._sanitize()
                prob = self.c.problem(self.objects, self.state)
                t = time.perf_counter()
                r = self.planner.plan(self.c.domain, prob, self.cfg.plan_timeout)
                self.n.plan_seconds += time.perf_counter() - t
                self.n.plans += 1
                if not isinstance(r, Plan):
                    stop = f"planner: {r}"
                    self._trace({"event": "no_plan", "result": str(r)})
                    break
                self._step_plan(r)
        except OutOfBudget:
            stop = "budget"
        summary = self.summary(stop, time.perf_counter() - t0)
        conf = [a for a in self.anchorer.anchors if a.name in self.objects]
        np.savez_compressed(self.run_dir / f"map-{self.segment}.npz", grid=self.map.grid, res=self.map.res,
                            x0=self.map.x0, y0=self.map.y0, path=np.array(self.path),
                            anchor_names=np.array([a.name for a in conf]),
                            anchor_pos=np.array([a.position for a in conf]).reshape(-1, 3))
        self._trace({"event": "end", **summary})
        return summary

    def _step_plan(self, r: Plan) -> None:
        """Pop the plan's first real action (auxiliary steps before it are applied symbolically)."""
        before = set(self.state)
        u = Universe(self.c.domain, self.c.problem(self.objects, self.state).objects)
        op = None
        s = frozenset(self.state | self.c.derived_facts(self.state))
        for name, args in r.steps:
            s = apply_action(self.actions[name], tuple(args), s, u)
            if name not in self.aux:
                op = (name, tuple(args))
                break
        if op is None:  # only auxiliary steps: the goal holds once they are applied
            self.state = {f for f in s if f[0] not in DERIVED}
            return
        self.state = {f for f in s if f[0] not in DERIVED}
        step = self.c.map_plan([op])[0]
        it0, n0 = self.n.iteration, len(self.ds)
        outcome = self._execute(step.name, step.args, op)
        self.n.actions[step.name] = self.n.actions.get(step.name, 0) + 1
        outcome = self._guard_loop(step, outcome, len(self.ds) - n0)
        self._sense_symbolic()
        added, removed = sorted(self.state - before), sorted(before - self.state)
        self._trace({"event": "action", "iteration": self.n.iteration, "ops": self.n.iteration - it0,
                     "plan": [str(x) for x in self.c.map_plan(r.steps)][:12], "plan_length": len(r.steps),
                     "action": str(step), "outcome": outcome, "added": [" ".join(f) for f in added],
                     "removed": [" ".join(f) for f in removed], "samples_added": len(self.ds) - n0,
                     "pose": [round(float(v), 3) for v in self.obs.pose]})
        if self.progress:
            self.progress({"iteration": self.n.iteration, "budget": self.budget_end, "action": str(step),
                           "outcome": outcome, "samples": len(self.ds), "objects": len(self.objects),
                           "done": sum(self.pair_done(p) for p in self.pairs), "pairs": len(self.pairs)})

    def _guard_loop(self, step, outcome: str, samples: int) -> str:
        """The same action on the same object, again and again, with nothing learned: give the object up.

        With a learned detector the state can be undone between two plans (a duplicate anchor of
        the object merges into it, which makes its values unknown again), and the plan starts with
        the same action each time; without this guard that loop spends the whole budget.
        """
        key = str(step)
        n = self.repeat[1] + 1 if key == self.repeat[0] and samples == 0 else (1 if samples == 0 else 0)
        self.repeat = (key, n)
        const = self._resolve(step.args[0]) if step.args else None
        if n < self.cfg.max_repeats or step.name not in ("go_close_to", "observe", *SETS) or const not in self.objects:
            return outcome
        self.repeat = ("", 0)
        self.n.failures["loop"] = self.n.failures.get("loop", 0) + 1
        self._ignore(const)
        return f"{outcome}; {n} times in a row without a sample: gave up on {const}"

    def _trace(self, rec: dict) -> None:
        rec = {"segment": self.segment, "time": round(time.time(), 3), **rec}
        self.trace_fh.write(json.dumps(rec) + "\n")

    def close(self) -> None:
        if self.trace_fh and not self.trace_fh.closed:
            self.trace_fh.close()

    # ------------------------------------------------------------------------------------------
    # sensing
    # ------------------------------------------------------------------------------------------
    def _op(self, action: dict | str):
        """One low-level operation: one environment step, one iteration."""
        if self.n.iteration >= self.budget_end:
            raise OutOfBudget()
        self.obs = self.env.step(action)
        self.n.iteration += 1
        self._sense(self.obs)
        return self.obs

    def _sense(self, obs) -> None:
        self.map.update(obs)
        self.map.mark_free(obs.pose[0], obs.pose[1], 0.15)
        self.path.append((float(obs.pose[0]), float(obs.pose[1])))
        dets = [d for d in self.detector.detect(obs) if d.type in self.types]
        self.sightings, new = self.anchorer.update(dets, obs, self.n.iteration)
        for keep, drop in self.anchorer.merged:
            self._merge(keep.name, drop.name)
        for a in self.anchorer.dropped:  # confirmed once, but not there when looked at again
            if a.name in self.objects:
                self.n.failures["anchor dropped"] = self.n.failures.get("anchor dropped", 0) + 1
                self._ignore(a.name)
                self.ignored.discard(a.name)
        for a in new:
            self.objects[a.name] = a.type
            self.state.add(("has_type", a.name, self.c.type_const[a.type]))
        for s in self.sightings:
            if s.anchor.name in self.objects:
                x0, y0, x1, y1 = _expand(s.detection.box, obs.rgb.shape, 0.1)
                self.last_crop[s.anchor.name] = (self.n.iteration, obs.rgb[y0:y1, x0:x1].copy())
        if self.cfg.passive_labels:
            for s in self.sightings:
                self._label(s, "passive")

    def _merge(self, keep: str, drop: str) -> None:
        """Two constants were one object: the younger goes. When the agent knew or did something to
        the younger, what it believed of the object's properties is unknown again (the two may
        disagree); a younger it knew nothing of (most often an anchor never confirmed, which a
        learned detector makes a few times a second) leaves the older's knowledge as it was."""
        self.merges.append((keep, drop, self.n.iteration))
        conflict = any(f[1] == drop for f in self.state if f[0] == "known" or f[0] in PROPS) or \
            any(k[0] == drop for k in self.acted)
        if drop in self.objects:
            self.objects.pop(drop)
            self.state = {f for f in self.state if drop not in f[1:]}
            if keep not in self.objects and keep not in self.ignored:
                self.objects[keep] = self.anchorer.by_name(keep).type
                self.state.add(("has_type", keep, self.c.type_const[self.objects[keep]]))
        if conflict:
            self.n.failures["merge reset"] = self.n.failures.get("merge reset", 0) + 1
            self.state = {f for f in self.state if not (f[0] == "known" and f[1] == keep)
                          and not (f[0] in PROPS and f[1] == keep)}
            self.acted = {k: v for k, v in self.acted.items() if k[0] != keep}
        self.acted = {k: v for k, v in self.acted.items() if k[0] != drop}
        self.last_crop.pop(drop, None)

    def _sensed(self, const: str):
        const = self._resolve(const)
        return next((s for s in self.sightings if s.anchor.name == const), None)

    def _known_value(self, const: str, prop: str) -> bool | None:
        if ("known", const, self.c.value(prop, True)) in self.state:
            return True
        if ("known", const, self.c.value(prop, False)) in self.state:
            return False
        return None

    def _label(self, s, source: str, props: list[str] | None = None) -> int:
        """Save crops of a sighted object for each property whose value the agent knows."""
        a = s.anchor
        if a.name not in self.objects or a.name in self.ignored or a.name == self.tentative:
            return 0
        pose = tuple(round(float(v), 3) for v in self.obs.pose)
        added = 0
        for prop in props or self.props_of.get(a.type, []):
            val = self._known_value(a.name, prop)
            if val is None:
                continue
            key = (a.name, prop)
            if source == "passive" and self.last_label_pose.get(key) == (pose, val):
                continue  # the same view of the same state: not a new sample
            self.last_label_pose[key] = (pose, val)
            d = s.detection
            x0, y0, x1, y1 = _expand(d.box, self.obs.rgb.shape, 0.1)
            crop = self.obs.rgb[y0:y1, x0:x1]
            truth = self.audit(self.obs, d, prop) if self.audit else None
            sid = self.ds.add(run=self.run, scene=self.cfg.scene, segment=self.segment, step=self.n.iteration,
                              const=a.name, type=a.type, prop=prop, positive=val, crop=crop, box=(x0, y0, x1, y1),
                              pose=pose, detector=self.detector.name, source=source, truth=truth)
            added += sid is not None
        return added

    def _sense_symbolic(self) -> None:
        """After a high-level action: the real counts decide sufficient_obs.

        explored_for(t, v) records that exploring could not make T[t,v] sufficient; when later
        sightings make it sufficient after all (labels come from every frame), the atom is withdrawn
        and the pair is open again, so the agent goes on to collect the other value and train.
        """
        for p in self.pairs:
            tc = self.c.type_const[p.type]
            for pos in (True, False):
                v = self.c.value(p.prop, pos)
                f = ("sufficient_obs", tc, v)
                if self.ds.count(p.type, p.prop, pos) >= self.cfg.sufficient:
                    self.state.add(f)
                    if self.c.explored_for == "pair":
                        self.state.discard(("explored_for", tc, v))
                else:
                    self.state.discard(f)
        self._believe()

    def _believe(self) -> None:
        """Learned classifiers in sensing: for an object whose value the agent does not know, a trained
        rho[t,p] sets its belief p(o) from the latest crop (not known(o, .), so it never labels data)."""
        models = getattr(self.trainer, "models", {})
        for p in self.pairs:
            clf = models.get(f"{p.type}:{p.prop}")
            if clf is None:
                continue
            for o, t in self.objects.items():
                if t != p.type or self._known_value(o, p.prop) is not None or o not in self.last_crop:
                    continue
                if (o, p.prop) in self.acted:
                    continue  # the agent set this value itself: what it did outranks what it sees
                it, crop = self.last_crop[o]
                if it < self.n.iteration - 50:
                    continue  # not seen lately
                q = float(clf.predict_proba([crop], keys=[f"live:{o}:{it}"])[0])
                self.beliefs[f"{o}:{p.prop}"] = q
                if q > clf.cfg.threshold:
                    self.state.add((p.prop, o))
                else:
                    self.state.discard((p.prop, o))

    # ------------------------------------------------------------------------------------------
    # the executor
    # ------------------------------------------------------------------------------------------
    def _resolve(self, const: str) -> str:
        return self.anchorer.alias.get(const, const)

    def _sanitize(self) -> None:
        """Facts about constants that left the problem (merged, given up) go with them."""
        known = set(self.objects) | set(self.c.type_const.values()) | set(self.c.value_const.values())
        self.state = {f for f in self.state if all(a in known for a in f[1:])}

    def _execute(self, name: str, args: tuple[str, ...], raw) -> str:
        if args and name in ("go_close_to", "observe") or name in SETS:
            args = (self._resolve(args[0]), *args[1:])
            if args[0] not in self.objects:
                return f"skipped ({args[0]} is no longer an object)"
        try:
            if name == "go_close_to":
                return self._exec_go_close_to(args[0])
            if name in SETS:
                return self._exec_object_action(name, args[0])
            if name == "observe":
                return self._exec_observe(args[0], args[1], args[2])
            if name == "explore_for":
                return self._exec_explore_for(args[0], args[1])
            if name == "train":
                return self._exec_train(args[0], args[1])
        except OutOfBudget:
            raise
        raise PalopError(f"the executor has no routine for {name!r}")

    def _fail(self, const: str, why: str) -> str:
        k = self.fail_count.get(const, 0) + 1
        self.fail_count[const] = k
        self.n.failures[why.split(":")[0]] = self.n.failures.get(why.split(":")[0], 0) + 1
        if k >= self.cfg.max_failures:
            self._ignore(const)
            return f"failed ({why}); gave up on {const}"
        return f"failed ({why})"

    def _ignore(self, const: str) -> None:
        self.ignored.add(const)
        self.objects.pop(const, None)
        self.state = {f for f in self.state if const not in f[1:]}

    # --- navigation ---------------------------------------------------------------------------
    def _turn_to(self, yaw: float) -> None:
        while True:
            cur = self.obs.pose[2]
            d = ((yaw - cur + 180) % 360) - 180
            if abs(d) < 15:
                return
            self._op("RotateLeft" if d > 0 else "RotateRight")

    def _look(self, horizon: float) -> None:
        target = max(-30.0, min(60.0, 30.0 * round(horizon / 30.0)))
        while abs(self.obs.pose[3] - target) > 1:
            if not self._op("LookDown" if self.obs.pose[3] < target else "LookUp").success:
                return

    def _align(self) -> None:
        """Turn to the nearest lattice heading (moves then stay on the lattice), camera 30 degrees down."""
        while not self.lattice.aligned(self.obs.pose[2]):
            d = ((self.obs.pose[2] - self.lattice.angle) % 90)
            self._op("RotateRight" if d <= 45 else "RotateLeft")
        self._look(30.0)

    def _navigate(self, goals: set, budget: int, stop: Callable[[], bool] | None = None) -> bool:
        """Follow A* paths to any goal node, replanning after each step; False when unreachable."""
        end = self.n.iteration + budget
        escapes = 0
        self._align()
        while self.n.iteration < end:
            here = self.lattice.node(self.obs.pose[0], self.obs.pose[1])
            if here in goals:
                return True
            goals = {g for g in goals if self.lattice.passable(self.map, g)}
            path = self.lattice.astar(self.map, here, goals)
            if path is None:
                # no way on this lattice (the start heading's lattice can be boxed in by furniture):
                # try the lattices turned by 30 and 60 degrees through where the agent stands
                new = self._relattice(goals)
                if new is None:
                    if escapes >= 2 or not self._escape():
                        return False
                    escapes += 1
                    new = {self.lattice.node(*old.world(g)) for g in goals} if (old := self._last_lattice) else goals
                goals = new
                self._align()
                continue
            if len(path) < 2:
                return here in goals
            nxt = path[1]
            act = self.lattice.move_action(self.obs.pose[2], here, nxt)
            obs = self._op(act)
            if not obs.success:
                self.lattice.blocked_edges.add((here, nxt))
                self.map.mark_occupied(*self.lattice.world(nxt))
            if stop is not None and stop():
                return True
        return False

    def _escape(self) -> bool:
        """Boxed in on the map: try the four moves (and the same after a 30-degree turn) for real."""
        self._last_lattice = self.lattice
        for turn in (None, "RotateLeft"):
            if turn:
                self._op(turn)
            for act in ("MoveAhead", "MoveLeft", "MoveRight", "MoveBack"):
                if self._op(act).success:
                    x, y, yaw = self.obs.pose[0], self.obs.pose[1], self.obs.pose[2]
                    self.map.mark_free(x, y, 0.1)
                    self.lattice = Lattice((x, y), yaw % 90, self.lattice.step)
                    self.n.failures["escape"] = self.n.failures.get("escape", 0) + 1
                    return True
        return False

    def _relattice(self, goals: set) -> set | None:
        x, y = self.obs.pose[0], self.obs.pose[1]
        for k in (1, 2):
            lat = Lattice((x, y), (self.lattice.angle + 30 * k) % 90, self.lattice.step)
            new = {lat.node(*self.lattice.world(g)) for g in goals}
            new = {g for g in new if lat.passable(self.map, g)}
            if new and lat.astar(self.map, (0, 0), new) is not None:
                self.lattice = lat
                self.n.failures["relattice"] = self.n.failures.get("relattice", 0) + 1
                return new
        return None

    def _face(self, const: str) -> bool:
        """Turn and tilt towards an anchored object; True when it is sighted in the frame."""
        a = self.anchorer.by_name(const)
        x, y = self.obs.pose[0], self.obs.pose[1]
        yaw = math.degrees(math.atan2(a.position[1] - y, a.position[0] - x))
        self._turn_to(30.0 * round(yaw / 30.0))
        dist = math.hypot(a.position[0] - x, a.position[1] - y)
        cam_h = float(self.obs.cam_to_world[2, 3])
        self._look(math.degrees(math.atan2(cam_h - a.position[2], max(dist, 0.1))))
        if self._sensed(const) is None:  # try the neighbouring tilts once
            for h in (self.obs.pose[3] + 30, self.obs.pose[3] - 30):
                if -30 <= h <= 60:
                    self._look(h)
                    if self._sensed(const) is not None:
                        return True
            return False
        return True

    def _approach(self, const: str, rmin: float = 0.5, rmax: float = 1.1, tries: int = 3) -> bool:
        a = self.anchorer.by_name(const)
        tried: set = set()
        for _ in range(tries):
            goals = set(self.lattice.nodes_near(self.map, a.position[0], a.position[1],
                                                rmin + 0.5 * a.extent, rmax + 0.5 * a.extent)) - tried
            if not goals:
                goals = set(self.lattice.nodes_near(self.map, a.position[0], a.position[1], rmin, rmax + 0.6,
                                                    known_free=False)) - tried
            if not goals:
                return False
            if not self._navigate(goals, self.cfg.nav_budget):
                return False
            tried.add(self.lattice.node(self.obs.pose[0], self.obs.pose[1]))
            if self._face(const):
                return True
        return False

    def _distance(self, const: str) -> float:
        a = self.anchorer.by_name(const)
        return math.hypot(a.position[0] - self.obs.pose[0], a.position[1] - self.obs.pose[1])

    def _exec_go_close_to(self, const: str) -> str:
        self.state = {f for f in self.state if f[0] != "close_to"}
        if self._approach(const) and self._distance(const) <= self.cfg.close_distance:
            const = self._resolve(const)
            if const in self.objects:
                self.state.add(("close_to", const))
            return "reached"
        return self._fail(const, "unreachable")

    def _exec_object_action(self, name: str, const: str) -> str:
        # the schema's effects are already in the state (Algorithm 1 applies them before executing);
        # until the environment confirms them, frames of this object are not labelled
        self.tentative = const
        try:
            return self._object_action(name, const)
        finally:
            self.tentative = None

    def _object_action(self, name: str, const: str) -> str:
        prop, value = SETS[name]
        s = self._sensed(const) if self._face(const) else None
        if s is None and self._approach(const):
            s = self._sensed(const)
        if s is None:
            self._revert(const, prop)
            self.state.discard(("close_to", const))
            return self._fail(const, "not visible")
        ys, xs = np.nonzero(s.detection.mask)
        k = int(np.argmin((ys - ys.mean()) ** 2 + (xs - xs.mean()) ** 2))  # a mask pixel near its centre
        h, w = s.detection.mask.shape
        obs = self._op({"action": ENV_ACTION[name], "x": (xs[k] + 0.5) / w, "y": (ys[k] + 0.5) / h})
        if obs.success:
            self.acted[(const, prop)] = value
            return "done"
        if "already" in obs.error:
            self.acted[(const, prop)] = value
            return "already (" + obs.error.split("already", 1)[1].strip() + ")"  # the value is now known
        self._revert(const, prop)
        self.state.discard(("close_to", const))
        return self._fail(const, obs.error)

    def _revert(self, const: str, prop: str) -> None:
        """An action that did not happen: the property's value is unknown again."""
        self.acted.pop((const, prop), None)
        if (prop, const) in self.state:
            self.state.discard((prop, const))
        for pos in (True, False):
            self.state.discard(("known", const, self.c.value(prop, pos)))

    def _exec_observe(self, const: str, type_name: str, value: str) -> str:
        prop = value[4:] if value.startswith("not_") else value
        a = self.anchorer.by_name(const)
        end = self.n.iteration + self.cfg.observe_budget
        got = 0
        # viewpoints spread by angle around the object, at varied distance
        cands = self.lattice.nodes_near(self.map, a.position[0], a.position[1], 0.45 + 0.5 * a.extent,
                                        1.4 + 0.5 * a.extent)
        if not cands:
            return self._fail(const, "no viewpoint")
        ang = {n: math.atan2(self.lattice.world(n)[1] - a.position[1], self.lattice.world(n)[0] - a.position[0])
               for n in cands}
        order = sorted(cands, key=lambda n: ang[n])
        k = self.cfg.observe_views
        picks = [order[int(i * len(order) / k)] for i in range(min(k, len(order)))]
        for node in picks:
            if self.n.iteration >= end:
                break
            if not self._navigate({node}, min(self.cfg.nav_budget, end - self.n.iteration)):
                continue
            if self._face(const):
                for k in range(self.cfg.observe_frames):  # the object centred, then turned to either side
                    if k:
                        self._op("RotateLeft" if k % 2 else "RotateRight")
                        if k % 2 == 0:  # back past the centre to the other side
                            self._op("RotateRight")
                    s = self._sensed(const)
                    if s is not None:
                        self._label(s, "observe", [prop])  # saved already if passive labelling saw this frame
                        got += 1
            if self.ds.count(type_name, prop, not value.startswith("not_")) >= self.cfg.sufficient:
                break
        self.state = {f for f in self.state if f[0] != "close_to"}
        const = self._resolve(const)
        if const in self.objects and self._distance(const) <= self.cfg.close_distance:
            self.state.add(("close_to", const))
        return f"{got} views"

    def _exec_explore_for(self, type_name: str, value: str) -> str:
        self.state = {f for f in self.state if f[0] != "close_to"}
        if self.map_explored:
            return "explored (map complete)"
        before = {o for o, t in self.objects.items() if t == type_name}
        end = self.n.iteration + self.cfg.explore_budget

        def found() -> bool:
            return any(t == type_name and o not in before for o, t in self.objects.items())

        while self.n.iteration < end:
            if found():
                self._unset_explored(type_name, value)
                return "found a new " + type_name
            goal = self._frontier_goals()
            if not goal:
                self.map_explored = True
                return "explored (map complete)"
            if not self._navigate(goal, min(self.cfg.nav_budget, end - self.n.iteration), stop=found):
                for g in goal:  # unreachable frontier nodes: do not try them again
                    self.lattice.blocked_edges.update({((g[0] + d[0], g[1] + d[1]), g)
                                                       for d in ((1, 0), (-1, 0), (0, 1), (0, -1))})
                continue
            self.visited.add((float(self.obs.pose[0]), float(self.obs.pose[1])))
            if not found():
                self._scan()
        if found():
            self._unset_explored(type_name, value)
            return "found a new " + type_name
        return "explored (budget spent)"

    def _unset_explored(self, type_name: str, value: str) -> None:
        tc = self.c.type_const[type_name]
        self.state = {f for f in self.state if not (f[0] == "explored_for" and f[1] == tc)}

    def _frontier_goals(self) -> set:
        fr = self.map.frontier()
        ii, jj = np.nonzero(fr)
        if len(ii) == 0:
            return set()
        xs, ys = self.map.x0 + (ii + 0.5) * self.map.res, self.map.y0 + (jj + 0.5) * self.map.res
        nodes = {self.lattice.node(x, y) for x, y in zip(xs, ys)}
        here = self.lattice.node(self.obs.pose[0], self.obs.pose[1])
        # frontiers near a place already visited and scanned are ones that looking does not resolve
        # (under furniture, behind a wall): skip them
        vis = np.array(sorted(self.visited)) if self.visited else np.zeros((0, 2))
        ok = {n for n in nodes if self.lattice.passable(self.map, n) and n != here
              and ((n[0] + 1, n[1]), n) not in self.lattice.blocked_edges
              and (len(vis) == 0 or np.hypot(*(vis - self.lattice.world(n)).T).min() > 0.55)}
        if not ok:
            return set()
        # the nearest dozen by straight distance keeps A* short
        return set(sorted(ok, key=lambda n: abs(n[0] - here[0]) + abs(n[1] - here[1]))[:12])

    def _scan(self) -> None:
        """Look around: four quarter turns (each one operation, as AI2-THOR's RotateLeft(degrees=90))."""
        self._look(30.0)
        for _ in range(4):
            self._op({"action": "RotateLeft", "degrees": 90})

    def _exec_train(self, type_name: str, value: str) -> str:
        prop = value[4:] if value.startswith("not_") else value
        pair = Pair(type_name, prop)
        t0 = time.perf_counter()
        info = self.trainer.train(pair, self.ds, self.run_dir)
        self.n.train_seconds += time.perf_counter() - t0
        self.trained[str(pair)] = info
        return "trained" if info.get("trained") else f"recorded ({self.trainer.name})"

    # ------------------------------------------------------------------------------------------
    def summary(self, stop: str, seconds: float) -> dict:
        counts = {}
        for p in self.pairs:
            pos, neg = self.ds.count(p.type, p.prop, True), self.ds.count(p.type, p.prop, False)
            if pos or neg:
                counts[str(p)] = {"positive": pos, "negative": neg}
        ok, audited = self.ds.label_accuracy()
        return {"stop": stop, "iterations": self.n.iteration, "seconds": round(seconds, 2), "plans": self.n.plans,
                "plan_seconds": round(self.n.plan_seconds, 3),
                "train_seconds": round(self.n.train_seconds, 3), "beliefs": len(self.beliefs), "actions": self.n.actions,
                "failures": self.n.failures, "objects": dict(sorted(self.objects.items())),
                "ignored": sorted(self.ignored), "merged": len(self.merges), "samples": len(self.ds), "pairs": counts,
                "pairs_done": sum(self.pair_done(p) for p in self.pairs),
                "learned": sorted(str(p) for p in self.pairs
                                  if ("learned", self.c.type_const[p.type], self.c.value(p.prop, True),
                                      self.c.value(p.prop, False)) in self.state),
                "map_known": round(self.map.known_fraction(), 4), "map_explored": self.map_explored,
                "label_accuracy": (ok / audited) if audited else None, "labels_audited": audited,
                "trained": self.trained, "config": asdict(self.cfg)}


def _expand(box, shape, margin: float) -> tuple[int, int, int, int]:
    x0, y0, x1, y1 = box
    mw, mh = (x1 - x0) * margin, (y1 - y0) * margin
    h, w = shape[:2]
    return (max(int(x0 - mw), 0), max(int(y0 - mh), 0), min(int(math.ceil(x1 + mw)), w), min(int(math.ceil(y1 + mh)), h))
