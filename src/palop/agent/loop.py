"""Algorithm 1: extend the domain, plan, pop an action, apply its schema effects, execute it, sense, replan.

The agent stands on the Environment interface only. Its parts: :class:`Knowledge` (the symbolic
state, objects, merges), :class:`Navigator` (map, lattice, frontiers), :class:`Executor` (one
routine per learning action; base actions through the environment's binding). Each high-level
action of a plan is executed as low-level operations (each one environment step, one iteration of
the budget); sensing after each one updates the map, the anchors and the dataset (labels from the
agent's own actions), and after each high-level action puts the true values back into the state
(sufficient_obs from the real counts, explored_for only after real exploration, property values
from "already ..." answers), and the agent replans.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..config import AgentConfig
from ..learn.datasets import Dataset
from ..pddl import Pair, compile_learning_domain
from ..pddl.ast import And, Domain
from ..pddl.semantics import Universe, apply_action
from ..perception import Anchorer
from ..perception.detector import DetectorLike
from ..planning import Plan, make_planner
from ..rundir import RunDir
from . import sensing
from .executor import Executor, OutOfBudget
from .knowledge import Knowledge
from .navigation import Navigator
from .refine import Refiner, RefineState
from .state import Counters

__all__ = ["Agent", "Trainer", "RecordingTrainer", "OutOfBudget"]


class Trainer(Protocol):
    """The Train action's hand-over point: fit rho[t,p] on T[t,p] and say what was done."""

    name: str

    def train(self, pair: Pair, dataset: Dataset, run_dir: Path) -> dict:
        """Train the pair's classifier; the dict has at least ``trained`` (bool)."""
        ...


class RecordingTrainer:
    """A Trainer that records what would be trained, and trains nothing."""

    name = "record"

    def train(self, pair: Pair, dataset: Dataset, run_dir: Path) -> dict:
        return {
            "pair": str(pair),
            "trained": False,
            "positives": dataset.count(pair.type, pair.prop, True),
            "negatives": dataset.count(pair.type, pair.prop, False),
        }


class Agent:
    """One episode of Algorithm 1 on one environment.

    Args:
        env: any :class:`~palop.envs.Environment` (its ``binding`` carries out base actions).
        base_domain: the base domain; it is compiled here for ``pairs``.
        close_to: the base domain's proximity predicate.
        audit: ``audit(obs, detection, prop) -> bool | None``, the true value for the label audit.
        trace: a writable text file for the trace (one JSON object a line).
        executor: the Executor class (a seam: a subclass changes how actions are carried out).
    """

    def __init__(
        self,
        env,
        base_domain: Domain,
        pairs: list[Pair],
        config: AgentConfig,
        run_dir: Path,
        run_name: str,
        dataset: Dataset,
        detector: DetectorLike,
        trainer: Trainer | None = None,
        segment: int = 0,
        start_iteration: int = 0,
        scene: str | None = None,
        close_to: str = "close_to",
        encoding: str = "fast",
        explored_for: str = "pair",
        progress: Callable[[dict], None] | None = None,
        audit: Callable | None = None,
        trace: Any = None,
        executor: type[Executor] = Executor,
        frames: Any = None,
    ) -> None:
        from ..config import validate_tree

        config = config.resolve(getattr(env, "agent_settings", {}))
        validate_tree(config, "agent")
        self.sufficient: int = config.sufficient
        self.env, self.cfg, self.run_dir, self.run = env, config, Path(run_dir), run_name
        self.scene = scene
        self.pairs = list(pairs)
        self.c = compile_learning_domain(
            base_domain,
            self.pairs,
            encoding=encoding,  # type: ignore[arg-type]
            explored_for=explored_for,
            close_to=close_to,
        )  # type: ignore[arg-type]
        self.aux = set(self.c.added.get("auxiliary_actions", []))
        self.derived = self.c.derived_predicates()
        self.planner = make_planner(config.planning.planner)
        self.detector = detector
        self.trainer: Trainer = trainer or RecordingTrainer()
        self.ds = dataset
        self.segment = segment
        self.progress = progress
        self.audit = audit
        self.frames = frames  # a FrameRecorder (palop.agent.frames) or None
        self.types = {p.type for p in self.pairs}
        self.props_of: dict[str, list[str]] = {}
        for p in self.pairs:
            self.props_of.setdefault(p.type, []).append(p.prop)
        self.anchorer = Anchorer(min_sightings=config.planning.min_sightings)
        self.k = Knowledge(self.c, alias=self.anchorer.alias)
        self.x = executor(self)
        self.n = Counters(iteration=start_iteration)
        self.budget_end = start_iteration + config.budget.iterations
        self.repeat: tuple[str, int] = ("", 0)  # the last action and how often in a row it added nothing
        self.last_label_pose: dict[tuple[str, str], tuple] = {}
        self.labelled_views: set[tuple] = set()  # (object, property, value, pose): distinct_views
        self.map_explored = False
        self.last_crop: dict[str, tuple[int, np.ndarray]] = {}
        self.beliefs: dict[str, float] = {}
        self.trained: dict[str, dict] = {}
        self.refined = RefineState()  # what the refine phase (AgentConfig.refine) did
        self.obs: Any = None
        self.nav: Navigator = None  # type: ignore[assignment]  # made by run_loop at the episode's start
        self.sightings: list = []
        if trace is None:
            from ..safeio import open_nofollow

            trace = open_nofollow(RunDir(self.run_dir).trace, "a", buffering=1)  # a kill loses no line
        self.trace_fh = trace
        self.focus: int | None = None  # pair_order = "nearest": the index of the pair plans are for
        self.goal_parts = self._goal_parts()  # the goal's part for each pair (pair_order = "nearest")

    # --- the Body the navigator moves -----------------------------------------------------------
    @property
    def iteration(self) -> int:
        """Operations spent so far (across segments of a resumed run)."""
        return self.n.iteration

    def op(self, action: dict | str):
        """One low-level operation: one environment step, one iteration."""
        if self.n.iteration >= self.budget_end:
            raise OutOfBudget()
        self.obs = self.env.step(action)
        self.n.iteration += 1
        self.sense(self.obs)
        return self.obs

    def sensed(self, const: str):
        """The sighting of ``const`` (following merges) in the last frame, or None."""
        const = self.k.resolve(const)
        return next((s for s in self.sightings if s.anchor.name == const), None)

    def anchor(self, const: str):
        """The anchor behind a constant (its position, extent and sightings)."""
        return self.anchorer.by_name(const)

    def count(self, what: str) -> None:
        """Count an event (a failure, an escape, a merge reset) in the summary's failures."""
        self.n.failures[what] = self.n.failures.get(what, 0) + 1

    # --- the control loop -------------------------------------------------------------------------
    def pair_done(self, p: Pair) -> bool:
        """True when the pair's goal disjunct holds (learned, or explored for)."""
        return self.k.pair_done(p.type, p.prop)

    def run_loop(self, resume: dict | None = None) -> dict:
        """Run until the goal holds, the budget is spent, or the planner gives up; returns the summary.

        ``resume`` is a checkpoint (:mod:`palop.agent.checkpoint`): the episode continues from it (the
        environment's state, the map, anchors, knowledge and counters come back) instead of starting anew.
        """
        from .checkpoint import agent_state, restore_agent, save_checkpoint

        t0 = time.perf_counter()
        self.checkpoint_path = RunDir(self.run_dir).checkpoint

        last = [-math.inf]

        def checkpoint(force: bool = True) -> None:
            # a checkpoint costs tens of milliseconds (the state, a sync of the crops): after a high-level
            # action only every checkpoint_s seconds; a resume from an older one redoes the actions after
            # it and comes to the same state (benchmarks/resume.py)
            now = time.perf_counter()
            if not force and now - last[0] < self.cfg.checkpoint_s:
                return
            if self.frames is not None:  # the frames up to the checkpoint are kept with it
                self.frames.flush()
            self.ds.sync()  # the samples up to the checkpoint reach the disk before it does
            save_checkpoint(self.checkpoint_path, agent_state(self))
            last[0] = time.perf_counter()

        self.save_checkpoint = checkpoint
        stop = "budget"
        if resume is not None:
            self.env.reset(seed=self.cfg.seed, scene=self.scene)
            self.obs = self.env.set_state(resume["env"])
            restore_agent(self, resume)
            counters = resume["counters"]
            counters.iteration = self.n.iteration
            self.n = counters
        else:
            self.obs = self.env.reset(seed=self.cfg.seed + 1000 * self.segment, scene=self.scene)
            self.nav = Navigator(
                self, self.obs.pose[:2], self.obs.pose[2], self.cfg.budget.navigate, self.cfg.navigate.map_radius
            )
            self.sense(self.obs)
        try:
            if resume is None:
                self.nav.scan()
                self.nav.visited.add((float(self.obs.pose[0]), float(self.obs.pose[1])))
            while True:
                if all(self.pair_done(p) for p in self.pairs):
                    stop = "goal"
                    if self.cfg.refine.mode != "none":  # what is left of the budget: where the classifiers are unsure
                        Refiner(self).run()
                    break
                if self.n.iteration >= self.budget_end:
                    break
                self.k.sanitize()
                prob = self.c.problem(self.k.objects, self.k.state)
                focus = self.focus_pair() if self.cfg.planning.pair_order == "nearest" else None
                t = time.perf_counter()
                if focus is not None:  # a plan for the focused pair's goal alone; else for every pair's
                    r = self.planner.plan(
                        self.c.domain, replace(prob, goal=And((self.goal_parts[focus],))), self.cfg.planning.timeout
                    )
                    if not isinstance(r, Plan) or all(name in self.aux for name, _ in r.steps):
                        # no plan for it alone, or nothing left to do for it: a plan for every pair
                        self.focus = None
                        r = self.planner.plan(self.c.domain, prob, self.cfg.planning.timeout)
                else:
                    r = self.planner.plan(self.c.domain, prob, self.cfg.planning.timeout)
                self.n.plan_seconds += time.perf_counter() - t
                self.n.plans += 1
                if not isinstance(r, Plan):
                    stop = f"planner: {r}"
                    self._trace({"event": "no_plan", "result": str(r)})
                    break
                trained = {k: v.get("iteration") for k, v in self.trained.items()}
                self.step_plan(r)
                if self.cfg.refine.after_train:  # observation where the new classifiers are unsure
                    for p in self.pairs:
                        if str(p) in self.trained and self.trained[str(p)].get("iteration") != trained.get(str(p)):
                            Refiner(self).after_train(p)
        except OutOfBudget:
            stop = "goal" if stop == "goal" else "budget"  # the goal held before refining spent the rest
        summary = self.summary(stop, time.perf_counter() - t0)
        if hasattr(self.env, "get_state"):  # the episode's end: a resume of a finished run has nothing left
            self.save_checkpoint()
        self._save_map()
        self._trace({"event": "end", **summary})
        return summary

    def _goal_parts(self) -> list:
        """For each pair, in ``self.pairs``' order, the goal's part that is that pair's (the part whose
        atoms name the pair's type and positive value constants); [] when the goal is not so made."""
        goal = self.c.goal
        parts = list(goal.parts) if isinstance(goal, And) else [goal]

        def atoms(c) -> list:
            return [c] if hasattr(c, "pred") else [a for x in getattr(c, "parts", ()) for a in atoms(x)]

        out = []
        for p in self.pairs:
            key = (self.c.type_const[p.type], self.c.value(p.prop, True))
            mine = [g for g in parts if any(tuple(a.args[:2]) == key for a in atoms(g))]
            if len(mine) != 1:
                return []
            out.append(mine[0])
        return out

    def focus_pair(self) -> int | None:
        """``pair_order = "nearest"``: the index of the pair the next plan is for, kept until the pair is
        done; then the open pair whose nearest known object (not given up) is closest to the agent;
        pairs with no object known yet come last (their plan explores). None when every pair is done."""
        if not self.goal_parts:  # a goal not one part a pair: plan for all of it
            return None
        if self.focus is not None and not self.pair_done(self.pairs[self.focus]):
            return self.focus
        here = np.asarray(self.obs.pose[:2], float)
        best: tuple[float, int] | None = None
        for i, p in enumerate(self.pairs):
            if self.pair_done(p):
                continue
            d = math.inf
            for o, t in self.k.objects.items():
                if t == p.type and o not in self.k.ignored:
                    try:
                        pos = self.anchorer.by_name(o).position
                    except KeyError:
                        continue
                    d = min(d, float(np.hypot(pos[0] - here[0], pos[1] - here[1])))
            if best is None or (d, i) < best:
                best = (d, i)
        self.focus = None if best is None else best[1]
        if self.focus is not None:
            self._trace({"event": "focus", "iteration": self.n.iteration, "pair": str(self.pairs[self.focus])})
        return self.focus

    def _save_map(self) -> None:
        m = self.nav.map
        conf = [a for a in self.anchorer.anchors if a.name in self.k.objects]
        from ..safeio import atomic_write

        atomic_write(
            RunDir(self.run_dir).map(self.segment),
            lambda fh: np.savez_compressed(
                fh,
                grid=m.grid,
                res=m.res,
                x0=m.x0,
                y0=m.y0,
                path=np.array(self.nav.path),
                anchor_names=np.array([a.name for a in conf]),
                anchor_pos=np.array([a.position for a in conf]).reshape(-1, 3),
            ),
        )

    def step_plan(self, r: Plan) -> None:
        """Pop the plan's first real action (auxiliary steps before it are applied symbolically)."""
        k = self.k
        before = set(k.state)
        u = Universe(self.c.domain, self.c.problem(k.objects, k.state).objects)
        op = None
        s = frozenset(k.state | self.c.derived_facts(k.state))
        for name, args in r.steps:
            s = apply_action(self.c.domain.actions[name], tuple(args), s, u)
            if name not in self.aux:
                op = (name, tuple(args))
                break
        k.state = {f for f in s if f[0] not in self.derived}
        if op is None:  # only auxiliary steps: the goal holds once they are applied
            return
        step = self.c.map_plan([op])[0]
        it0, n0 = self.n.iteration, len(self.ds)
        outcome = self.x.execute(step.name, step.args)
        self.n.actions[step.name] = self.n.actions.get(step.name, 0) + 1
        outcome = self._guard_loop(step, outcome, len(self.ds) - n0)
        if self.cfg.label.rebalance or self.cfg.label.other_objects:
            done = self.x.rebalance()
            if done is not None:
                outcome += f"; {done}"
        sensing.sense_symbolic(self)
        added, removed = sorted(k.state - before), sorted(before - k.state)
        self._trace(
            {
                "event": "action",
                "iteration": self.n.iteration,
                "ops": self.n.iteration - it0,
                "plan": [str(x) for x in self.c.map_plan(r.steps)][:12],
                "plan_length": len(r.steps),
                "action": str(step),
                "outcome": outcome,
                "added": [" ".join(f) for f in added],
                "removed": [" ".join(f) for f in removed],
                "samples_added": len(self.ds) - n0,
                "pose": [round(float(v), 3) for v in self.obs.pose],
            }
        )
        if hasattr(self.env, "get_state"):  # every checkpoint_s seconds, before progress is reported
            self.save_checkpoint(force=False)
        if self.progress:
            self.progress(
                {
                    "iteration": self.n.iteration,
                    "budget": self.budget_end,
                    "action": str(step),
                    "outcome": outcome,
                    "samples": len(self.ds),
                    "objects": len(k.objects),
                    "done": sum(self.pair_done(p) for p in self.pairs),
                    "pairs": len(self.pairs),
                }
            )

    def _guard_loop(self, step, outcome: str, samples: int) -> str:
        """The same action on the same object, again and again, with nothing learned: give the object up.

        With a learned detector the state can be undone between two plans (a duplicate anchor of
        the object merges into it, which makes its values unknown again), and the plan starts with
        the same action each time; without this guard that loop spends the whole budget.
        """
        key = str(step)
        n = self.repeat[1] + 1 if key == self.repeat[0] and samples == 0 else (1 if samples == 0 else 0)
        self.repeat = (key, n)
        const = self.k.resolve(step.args[0]) if step.args else None
        if n < self.cfg.planning.max_repeats or not self.x.object_arg(step.name) or const not in self.k.objects:
            return outcome
        self.repeat = ("", 0)
        self.count("loop")
        self.k.ignore(const)
        return f"{outcome}; {n} times in a row without a sample: gave up on {const}"

    def _trace(self, rec: dict) -> None:
        rec = {"segment": self.segment, "time": round(time.time(), 3), **rec}
        self.trace_fh.write(json.dumps(rec) + "\n")

    def close(self) -> None:
        """Close the trace file."""
        if self.trace_fh and not self.trace_fh.closed:
            self.trace_fh.close()

    # --- sensing (palop.agent.sensing) --------------------------------------------------------------
    def sense(self, obs) -> None:
        """After each operation: map, detections, anchors, objects, crops, passive labels."""
        sensing.sense(self, obs)

    def label(self, s, source: str, props: list[str] | None = None) -> int:
        """Save crops of a sighted object for each property whose value the agent knows."""
        return sensing.label(self, s, source, props)

    # --- the summary ------------------------------------------------------------------------------
    def summary(self, stop: str, seconds: float) -> dict:
        """What the episode did: counts, objects, pairs, the label audit, the config."""
        counts = {}
        for p in self.pairs:
            pos, neg = self.ds.count(p.type, p.prop, True), self.ds.count(p.type, p.prop, False)
            if pos or neg:
                counts[str(p)] = {"positive": pos, "negative": neg}
        ok, audited = self.ds.label_accuracy()
        return {
            "stop": stop,
            "iterations": self.n.iteration,
            "seconds": round(seconds, 2),
            "plans": self.n.plans,
            "plan_seconds": round(self.n.plan_seconds, 3),
            "train_seconds": round(self.n.train_seconds, 3),
            "beliefs": len(self.beliefs),
            "actions": self.n.actions,
            "failures": self.n.failures,
            "objects": dict(sorted(self.k.objects.items())),
            "ignored": sorted(self.k.ignored),
            "merged": len(self.k.merges),
            "samples": len(self.ds),
            "pairs": counts,
            "pairs_done": sum(self.pair_done(p) for p in self.pairs),
            "learned": sorted(str(p) for p in self.pairs if self.k.learned(p.type, p.prop)),
            "map_known": round(self.nav.map.known_fraction(), 4),
            "map_explored": self.map_explored,
            "label_accuracy": (ok / audited) if audited else None,
            "labels_audited": audited,
            "trained": self.trained,
            "refined": self.refined.report(),
            "config": asdict(self.cfg),
        }
