"""The executor: one routine per kind of symbolic action, each carried out as low-level operations.

* a base action that makes the proximity predicate true (``go_close_to``, grid's
  ``approach``): navigation to a pose near the object, facing it;
* any other base action: face the object, send the environment's bound low-level action at the
  object's screen point; what it does to properties comes from the compiled domain;
* ``observe(o, t, v)``: visit viewpoints around the object and label crops;
* ``explore_for(t, v)``: frontier exploration until a new object of type t is found;
* ``train(t, p, not_p)``: the trainer fits rho[t,p].

Routines return an outcome string for the trace; the loop (``loop.py``) decides what follows.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np

from ..errors import PalopError
from ..pddl import Pair
from ..pddl.compiler import LEARNING_ACTIONS

if TYPE_CHECKING:
    from .state import AgentState

__all__ = ["Executor", "OutOfBudget"]


class OutOfBudget(Exception):
    """The iteration budget is spent (raised inside a low-level loop, caught by the main loop)."""


# an environment's answer when the object is out of its reach, unless it names its own (reach_errors)
REACH_ERRORS = ("too far",)


class Executor:
    """Carries out the plan's actions for an :class:`~palop.agent.state.AgentState`."""

    def __init__(self, agent: AgentState) -> None:
        self.a = agent
        self.effects = agent.c.base_effects()
        self.binding = dict(getattr(agent.env, "binding", {}) or {})
        # what the environment answers when an object is out of its reach (Environment.reach_errors)
        self.reach_errors = tuple(w.lower() for w in getattr(agent.env, "reach_errors", REACH_ERRORS))
        self.fail_count: dict[str, int] = {}
        self.others_tried: set[tuple[str, str]] = set()  # (object, property) ``other_objects`` acted on
        self.tentative: str | None = None  # the object of an action whose effect is not yet confirmed

    def object_arg(self, name: str) -> bool:
        """True when the action's first argument is an object of the problem (not a type constant)."""
        return name == "observe" or name in self.effects

    def execute(self, name: str, args: tuple[str, ...]) -> str:
        """Carry out one mapped-back plan step; returns its outcome for the trace."""
        k = self.a.k
        if args and self.object_arg(name):
            args = (k.resolve(args[0]), *args[1:])
            if args[0] not in k.objects:
                return f"skipped ({args[0]} is no longer an object)"
        if name == "observe":
            return self.observe(args[0], args[1], args[2])
        if name == "explore_for":
            return self.explore_for(args[0], args[1])
        if name == "train":
            return self.train(args[0], args[1])
        eff = self.effects.get(name)
        if eff is None:
            raise PalopError(
                f"the executor has no routine for {name!r} (learning actions: {', '.join(LEARNING_ACTIONS)})"
            )
        if eff.proximity:
            return self.go_near(args[0])
        if name not in self.binding:
            raise PalopError(
                f"base action {name!r} has no low-level action in the environment's binding "
                f"({', '.join(sorted(self.binding)) or 'empty'}); add it to {type(self.a.env).__name__}.binding"
            )
        self.tentative = args[0]  # until the environment confirms the effect, frames of it are not labelled
        try:
            return self.object_action(name, args[0])
        finally:
            self.tentative = None

    def fail(self, const: str, why: str) -> str:
        """Count a failure on an object; after ``max_failures`` the object is given up."""
        n = self.fail_count.get(const, 0) + 1
        self.fail_count[const] = n
        self.a.count(why.split(":")[0])
        if n >= self.a.cfg.planning.max_failures:
            self.a.k.ignore(const)
            return f"failed ({why}); gave up on {const}"
        return f"failed ({why})"

    # --- base actions -------------------------------------------------------------------------------
    def go_near(self, const: str) -> str:
        """Approach the object and face it; the proximity predicate holds if it ends within close_distance."""
        k, nav = self.a.k, self.a.nav
        k.clear_near()
        if nav.approach(const) and nav.side_distance(const) <= self.a.cfg.navigate.close_distance:
            const = k.resolve(const)
            k.set_near(const)
            return "reached"
        return self.fail(const, "unreachable")

    def object_action(self, name: str, const: str) -> str:
        # the schema's effects are already in the state (Algorithm 1 applies them before executing)
        """Face the object, send the bound low-level action at a pixel of its mask; an "already" answer also tells the value."""
        k, nav = self.a.k, self.a.nav
        sets = self.effects[name].sets
        s = self.a.sensed(const) if nav.face(const) else None
        if s is None and nav.approach(const):
            s = self.a.sensed(const)
        if s is None:
            self._undo(const, sets)
            return self.fail(const, "not visible")
        obs = self.a.op({**self.binding[name], **_aim(s.detection.mask)})
        nearer = ""
        if not obs.success and self.out_of_reach(obs.error) and nav.approach(const, 0.3, 0.8):
            # out of the environment's reach (a large object's centre is farther than its side): go nearer, once
            nearer = ", after going nearer"  # in the outcome, so `palop trace` counts the retries
            s = self.a.sensed(const)
            if s is not None:
                obs = self.a.op({**self.binding[name], **_aim(s.detection.mask)})
        if obs.success:
            for prop, value in sets:
                k.set_by_action(const, prop, value)
            return "done" + nearer
        if "already" in obs.error:  # the effect held already: the value is now known
            for prop, value in sets:
                k.set_by_action(const, prop, value)
            return "already (" + obs.error.split("already", 1)[1].strip() + ")" + nearer
        self._undo(const, sets)
        return self.fail(const, obs.error)

    def out_of_reach(self, error: str) -> bool:
        """True when a failed action's answer says the object was out of the environment's reach."""
        text = (error or "").lower()
        return any(w in text for w in getattr(self, "reach_errors", REACH_ERRORS))

    def _undo(self, const: str, sets) -> None:
        for prop, _ in sets:
            self.a.k.revert(const, prop)
        self.a.k.state.discard((self.a.c.close_to, const))

    # --- learning actions ---------------------------------------------------------------------------
    def observe(self, const: str, type_name: str, value: str) -> str:
        """Visit viewpoints around the object and label its crops until T[t,v] is sufficient or the budget is spent."""
        a, k, nav, cfg = self.a, self.a.k, self.a.nav, self.a.cfg
        prop = value[4:] if value.startswith("not_") else value
        end = a.iteration + cfg.budget.observe
        got = 0
        positive = not value.startswith("not_")

        def enough() -> bool:
            return a.ds.count(type_name, prop, positive) >= a.sufficient

        if cfg.observe.viewpoints == "novel":
            seen, other = self.views_held(const, type_name, prop, positive)
            picks = nav.novel_viewpoints(const, cfg.observe.views, cfg.observe.near, cfg.observe.far, seen, other)
        else:
            picks = nav.viewpoints(const, cfg.observe.views, cfg.observe.near, cfg.observe.far)
        if not picks:
            return self.fail(const, "no viewpoint")
        mix = cfg.observe.mix_others and bool(self.others(type_name, prop))
        have = a.ds.count(type_name, prop, positive)
        half = have + max(1, (a.sufficient - have + 1) // 2)  # halfway from here to sufficient

        def halfway() -> bool:
            return mix and a.ds.count(type_name, prop, positive) >= half

        spots = [nav.lattice.world(n) for n in picks]  # world points: an escape on the way re-lays the lattice
        for spot in spots:
            node = nav.lattice.node(*spot)
            if a.iteration >= end or enough():  # passive labels may have made T[t,v] sufficient on the way
                break
            if halfway():
                mix = False
                self.mix_others(const, type_name, prop)
                const = k.resolve(const)
                if const not in k.objects or const in k.ignored:
                    break
            if not nav.navigate({node}, min(cfg.budget.navigate, end - a.iteration)):
                continue
            if nav.face(const):
                for s in self.look(const, stop=lambda: enough() or halfway()):
                    a.label(s, "observe", [prop])  # saved already if passive labelling saw this frame
                    got += 1
        k.clear_near()
        const = k.resolve(const)
        if const in k.objects and nav.side_distance(const) <= cfg.navigate.close_distance:
            k.set_near(const)
        return f"{got} views"

    def others(self, type_name: str, prop: str) -> list[str]:
        """The type's other learned properties (those ``mix_others`` sets)."""
        return [q for q in self.a.props_of.get(type_name, []) if q != prop]

    def setter(self, type_name: str, prop: str, value: bool) -> str | None:
        """A base action with a low-level binding that sets ``prop`` to ``value`` on an object of the type."""
        base = self.a.c.base
        for name, eff in self.effects.items():
            act = base.actions.get(name)
            if eff.proximity or eff.sets != ((prop, value),) or name not in self.binding or act is None:
                continue
            if act.params and base.is_subtype(type_name, act.params[0].type):
                return name
        return None

    def mix_others(self, const: str, type_name: str, prop: str) -> int:
        """Set each of the object's other learned properties to its other value by acting (one whose
        value is unknown: to true; an "already" answer tells it held), so the views that follow show
        ``prop``'s value beside the others' other values. Returns how many were set."""
        a, k = self.a, self.a.k
        done = 0
        for q in self.others(type_name, prop):
            const = k.resolve(const)
            if const not in k.objects or const in k.ignored:
                break
            have = k.known_value(const, q)
            name = self.setter(type_name, q, True if have is None else not have)
            if name is None:
                continue
            self.tentative = const  # frames before the environment confirms it are not labelled
            try:
                outcome = self.object_action(name, const)
            finally:
                self.tentative = None
            ok = outcome.startswith(("done", "already"))
            a.count("mix others: set" if ok else "mix others: failed")
            done += ok
        return done

    def rebalance(self) -> str | None:
        """After a plan step, one action on an object within reach (``close_distance`` of its side)
        whose pair is done, if it is in view once faced:

        * ``other_objects``: an object whose value the agent does not know (another object of a type
          already learned: T holds only the objects the plans acted on) is set to the value T[t,p]
          has fewer views of; tried once an object and property;
        * ``rebalance``: else, of the objects whose known value has at least ``rebalance`` times the
          other value's views in T[t,p], the most lopsided is set to the other value.

        Passive labels then go on to the object and value T lacks. Returns what was done, or None."""
        a, k, nav, cfg = self.a, self.a.k, self.a.nav, self.a.cfg
        best: tuple[float, str, str, str, bool] | None = None
        for const, type_name in k.objects.items():
            if const in k.ignored:
                continue
            for prop in a.props_of.get(type_name, []):
                if not k.pair_done(type_name, prop):
                    continue
                have = k.known_value(const, prop)
                if have is None:
                    if not cfg.label.other_objects or (const, prop) in self.others_tried:
                        continue
                    ratio = math.inf
                    value = a.ds.count(type_name, prop, True) <= a.ds.count(type_name, prop, False)
                else:
                    if not cfg.label.rebalance:
                        continue
                    ratio = a.ds.count(type_name, prop, have) / max(1, a.ds.count(type_name, prop, not have))
                    if ratio < cfg.label.rebalance:
                        continue
                    value = not have
                if best is not None and ratio <= best[0]:
                    continue
                name = self.setter(type_name, prop, value)
                if name is not None and nav.side_distance(const) <= cfg.navigate.close_distance:
                    best = (ratio, const, prop, name, value)
        if best is None:
            return None
        ratio, const, prop, name, value = best
        other = ratio == math.inf
        what = "set another object" if other else "rebalanced"
        if other:
            self.others_tried.add((const, prop))
        if not nav.face(const) or (s := a.sensed(const)) is None:
            return None
        self.tentative = const  # frames before the environment confirms it are not labelled
        try:
            obs = a.op({**self.binding[name], **_aim(s.detection.mask)})
        finally:
            self.tentative = None
        if obs.success or "already" in obs.error:
            k.set_by_action(const, prop, value)
            a.count(f"{'other objects' if other else 'rebalance'}: set")
            return f"{what} ({name} {const})"
        a.count(f"{'other objects' if other else 'rebalance'}: failed")
        return None

    def look(self, const: str, stop=lambda: False):
        """The object's sightings in ``observe_frames`` frames from here: centred (the agent faces it
        already), then turned to either side (partial views; with ``observe_look = "jitter"`` by
        random turns and tilts, and back to the centred pose at the end); ``stop()`` ends it between
        frames."""
        a = self.a
        jitter = a.cfg.observe.look == "jitter"
        rng = np.random.default_rng([a.cfg.seed, a.iteration]) if jitter else None
        turned = tilted = 0.0  # the jitter's offsets from the centred pose now, degrees
        base = float(a.obs.pose[3])
        for j in range(a.cfg.observe.frames):
            if j:
                if stop():
                    break
                if rng is not None:
                    # whole degrees: the turns back add up to the centred pose exactly (the lattice's heading)
                    yaw = float(rng.integers(10, 31)) * (1 if j % 2 else -1)
                    lo, hi = max(-a.cfg.observe.tilt, -30.0 - base), min(a.cfg.observe.tilt, 60.0 - base)
                    tilt = float(rng.integers(math.ceil(lo), math.floor(hi) + 1)) if hi > lo else 0.0
                    self._turn(yaw - turned, tilt - tilted)
                    turned, tilted = yaw, tilt
                else:
                    a.op("RotateLeft" if j % 2 else "RotateRight")
                    if j % 2 == 0:  # back past the centre to the other side
                        a.op("RotateRight")
            s = a.sensed(const)
            if s is not None:
                yield s
        if turned or tilted:
            self._turn(-turned, -tilted)

    def _turn(self, yaw: float, tilt: float) -> None:
        """Turn by ``yaw`` degrees (left positive) and tilt by ``tilt`` (down positive): an operation each."""
        if abs(yaw) > 1e-6:
            self.a.op({"action": "RotateLeft" if yaw > 0 else "RotateRight", "degrees": abs(yaw)})
        if abs(tilt) > 1e-6:
            self.a.op({"action": "LookDown" if tilt > 0 else "LookUp", "degrees": abs(tilt)})

    def views_held(
        self, const: str, type_name: str, prop: str, positive: bool
    ) -> tuple[list[tuple[float, float]], list[float]]:
        """Where T[t,v]'s views were taken from: (distance, bearing around the object) of the views of
        ``const``, and the distances of the views of other objects of the type (from their anchors now)."""
        a, k = self.a, self.a.k
        seen: list[tuple[float, float]] = []
        other: list[float] = []
        for smp in a.ds.samples(type_name, prop):
            if smp.positive != positive or smp.pose[0] is None:
                continue
            c = k.resolve(smp.const)
            try:
                anc = a.anchorer.by_name(c)
            except KeyError:  # a name the anchorer no longer knows
                continue
            dx, dy = smp.pose[0] - anc.position[0], smp.pose[1] - anc.position[1]
            d = float(np.hypot(dx, dy))
            if c == const:
                seen.append((d, float(np.arctan2(dy, dx))))
            else:
                other.append(d)
        return seen, other

    def explore_for(self, type_name: str, value: str) -> str:
        """Explore frontiers until a new object of the type is anchored, the map is complete, or the budget is spent."""
        a, k, nav, cfg = self.a, self.a.k, self.a.nav, self.a.cfg
        k.clear_near()
        if a.map_explored:
            return "explored (map complete)"
        before = {o for o, t in k.objects.items() if t == type_name}
        end = a.iteration + cfg.budget.explore

        def found() -> bool:
            return any(t == type_name and o not in before for o, t in k.objects.items())

        while a.iteration < end:
            if found():
                k.unset_explored(type_name)
                return "found a new " + type_name
            goal = nav.frontier_goals()
            if not goal:
                a.map_explored = True
                return "explored (map complete)"
            if not nav.navigate(goal, min(cfg.budget.navigate, end - a.iteration), stop=found):
                nav.block(goal)
                continue
            nav.visited.add((float(a.obs.pose[0]), float(a.obs.pose[1])))
            if not found():
                nav.scan()
        if found():
            k.unset_explored(type_name)
            return "found a new " + type_name
        return "explored (budget spent)"

    def train(self, type_name: str, value: str) -> str:
        a = self.a
        prop = value[4:] if value.startswith("not_") else value
        pair = Pair(type_name, prop)
        t0 = time.perf_counter()
        info = a.trainer.train(pair, a.ds, a.run_dir)
        a.n.train_seconds += time.perf_counter() - t0
        a.trained[str(pair)] = {**info, "iteration": a.iteration}  # when: later crops are held out from it
        return "trained" if info.get("trained") else f"recorded ({getattr(a.trainer, 'name', 'trainer')})"


def _aim(mask: np.ndarray) -> dict:
    """The screen point (x, y in 0-1) an object action aims at: a mask pixel near the mask's centre."""
    ys, xs = np.nonzero(mask)
    i = int(np.argmin((ys - ys.mean()) ** 2 + (xs - xs.mean()) ** 2))
    h, w = mask.shape
    return {"x": (xs[i] + 0.5) / w, "y": (ys[i] + 0.5) / h}
