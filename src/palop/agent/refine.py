"""After the goal: spend what is left of the budget where the learned classifiers are unsure.

The paper's agent stops once every pair is learned (or explored for); in most scenes that leaves
part of the budget unspent. With ``AgentConfig.refine`` set, the agent goes on: it picks an object
whose value of a learned pair's property it knows, and one of the two values; for the value the
object does not have, it first sets it by acting (a plan for ``known(o, v)``, as the main loop:
the agent's own action is what makes the label); then it walks to viewpoints around the object that
add what the pair's data lack (distance and bearing, up to ``refine_far`` from the object, where
views of the offline kind are taken), looks at it (centred and turned aside: partial views),
labels the crops, and retrains the pair on the grown data before it picks again.

Which (object, value) comes next:

* ``"unsure"``: the one the current classifier is most wrong or unsure about on views it was not
  trained on: the mean cross-entropy of the value over the object's latest crops of it that came in
  after the pair was last trained (frames of every walk label objects of known value), else over
  the crops of its last visit, scored before they were trained on, else a coin's (ln 2: a value
  the agent would have to set, never seen since); divided by one plus the visits it has had, so no
  object takes the whole budget;
* ``"cycle"``: the least visited (the control: the same visits, no classifier in the choice).

With ``other_objects``, the objects of the pair's type whose value the agent does not know
(T holds only the objects its plans acted on) are candidates too, with both values to set, and
``"cycle"`` takes them before known ones of as many visits. Ties go to the object nearest the agent. A value the agent cannot set is not tried again. Every visit is one ``refine`` trace event and a checkpoint;
a resumed run goes on with the same visit counts and scores.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..pddl import Pair

if TYPE_CHECKING:
    from .state import AgentState

__all__ = ["Refiner", "RefineState"]

_RECENT = 6  # an object's latest crops that score it before its first visit
_EPS = 1e-4
_COIN = math.log(2)  # the cross-entropy of a coin: the score of a value nothing held out tells of
_STEPS = 6  # actions a refine visit may take to set the value it is for


@dataclass
class RefineState:
    """What refining did so far (kept in the checkpoint): visits and scores per (pair, object)."""

    visits: dict[str, int] = field(default_factory=dict)
    loss: dict[str, float] = field(default_factory=dict)
    unreachable: set[str] = field(default_factory=set)  # values the agent could not set by acting
    rounds: int = 0
    iterations: int = 0
    samples: int = 0
    retrained: int = 0
    flips: int = 0  # visits that first set the other value by acting

    def report(self) -> dict:
        return {
            "visits": self.rounds,
            "iterations": self.iterations,
            "samples": self.samples,
            "retrained": self.retrained,
            "flips": self.flips,
            "objects": len(self.visits),
        }


def _xent(q: float, value: bool) -> float:
    q = min(max(q, _EPS), 1 - _EPS)
    return -math.log(q if value else 1 - q)


class Refiner:
    """Runs the refine phase of an :class:`~palop.agent.state.AgentState` until its budget is spent."""

    def __init__(self, agent: AgentState) -> None:
        self.a = agent
        self.st: RefineState = agent.refined

    def candidates(self) -> list[tuple[str, Pair, str, bool]]:
        """(key, pair, object, value) for every learned pair with a model, every object of its type
        whose value the agent knows (not given up; with ``other_objects``, every object of the type),
        and both values: the one it has, and the other, which the agent sets first by acting (a plan
        for ``known(o, v)``)."""
        a, k = self.a, self.a.k
        models = getattr(a.trainer, "models", {})
        others = a.cfg.label.other_objects
        out = []
        for p in a.pairs:
            if f"{p.type}:{p.prop}" not in models or not k.learned(p.type, p.prop):
                continue
            for o, t in sorted(k.objects.items()):
                if t != p.type or o in k.ignored or (k.known_value(o, p.prop) is None and not others):
                    continue
                for v in (True, False):
                    key = f"{p}|{o}|{v}"
                    if key not in self.st.unreachable:
                        out.append((key, p, o, v))
        return out

    def set_value(self, pair: Pair, const: str, value: bool) -> bool:
        """Make the object's value ``value`` by acting: plans for ``known(o, v)`` with the learning
        domain, one action at a time (as the main loop), at most ``_STEPS`` actions."""
        from dataclasses import replace

        from ..pddl.ast import And, Atom
        from ..planning import Plan

        a, k = self.a, self.a.k
        goal = And((Atom("known", (const, a.c.value(pair.prop, value))),))
        for _ in range(_STEPS):
            if k.known_value(const, pair.prop) == value:
                return True
            if const not in k.objects:
                return False
            k.sanitize()
            t = time.perf_counter()
            r = a.planner.plan(a.c.domain, replace(a.c.problem(k.objects, k.state), goal=goal), a.cfg.planning.timeout)
            a.n.plan_seconds += time.perf_counter() - t
            a.n.plans += 1
            if not isinstance(r, Plan) or all(name in a.aux for name, _ in r.steps):
                return False
            a.step_plan(r)
        return k.known_value(const, pair.prop) == value

    def held_out_loss(self, pair: Pair, const: str, value: bool) -> float | None:
        """The classifier's mean cross-entropy on the object's latest crops of the value that came in
        after the pair was last trained (passive labels of every frame: held out from the model);
        None when there are none."""
        from ..learn.train import readable_crops

        a = self.a
        clf = a.trainer.models[f"{pair.type}:{pair.prop}"]  # type: ignore[attr-defined]
        since = int(a.trained.get(str(pair), {}).get("iteration", -1))
        held = a.ds.samples(pair.type, pair.prop)
        mine = [s for s in held if s.step > since and s.positive == value and a.k.resolve(s.const) == const]
        crops, bad = readable_crops(a.ds, [s.file for s in mine[-_RECENT:]])
        keep = [s for i, s in enumerate(mine[-_RECENT:]) if i not in set(bad)]
        if not keep:
            return None
        q = clf.predict_proba(crops, keys=[str(a.ds.root / s.file) for s in keep])
        return float(np.mean([_xent(float(x), value) for x in q]))

    def distance(self, const: str) -> float:
        try:
            pos = self.a.anchorer.by_name(const).position
        except KeyError:
            return math.inf
        here = self.a.obs.pose
        return float(math.hypot(pos[0] - here[0], pos[1] - here[1]))

    def pick(
        self, cands: list[tuple[str, Pair, str, bool]], mode: str | None = None, loss: dict | None = None
    ) -> tuple[str, Pair, str, bool]:
        """The candidate to visit next (``mode``: the config's unless given); ``loss`` (filled for
        ``"unsure"``) gets each candidate's held-out loss, a fresh one else the last visit's."""
        mode, st = mode or self.a.cfg.refine.mode, self.st
        if mode == "unsure":
            loss = {} if loss is None else loss
            for key, p, o, v in cands:
                fresh = self.held_out_loss(p, o, v)
                loss[key] = fresh if fresh is not None else st.loss.get(key, _COIN)

            def score(c) -> tuple:
                n = st.visits.get(c[0], 0)
                return (-round(loss[c[0]] / (1 + n), 9), self.distance(c[2]))

        else:
            others = self.a.cfg.label.other_objects

            def score(c) -> tuple:  # with ``other_objects``: objects of unknown value before known ones
                known = others and self.a.k.known_value(c[2], c[1].prop) is not None
                return (st.visits.get(c[0], 0), known, self.distance(c[2]))

        return min(cands, key=score)

    def visit(self, pair: Pair, const: str, value: bool) -> float | None:
        """Views of the object from where the pair's data have none; the classifier's held-out mean
        cross-entropy on them (scored before they are trained on), None when none was seen."""
        a, nav, cfg, x = self.a, self.a.nav, self.a.cfg, self.a.x
        clf = a.trainer.models[f"{pair.type}:{pair.prop}"]  # type: ignore[attr-defined]
        seen, other = x.views_held(const, pair.type, pair.prop, value)
        picks = nav.novel_viewpoints(const, cfg.refine.views, cfg.observe.near, cfg.refine.far, seen, other)
        losses: list[float] = []
        end = a.iteration + cfg.budget.observe
        mix = cfg.observe.mix_others and bool(x.others(pair.type, pair.prop))
        spots = [nav.lattice.world(n) for n in picks]  # world points: an escape on the way re-lays the lattice
        for i, spot in enumerate(spots):
            node = nav.lattice.node(*spot)
            if a.iteration >= end:
                break
            if mix and i and i >= len(picks) // 2:  # halfway: the other properties' other values
                mix = False
                x.mix_others(const, pair.type, pair.prop)
                const = a.k.resolve(const)
                if const not in a.k.objects:
                    break
            if not nav.navigate({node}, min(cfg.budget.navigate, end - a.iteration)):
                continue
            if not nav.face(const):
                continue
            for s in x.look(const):
                name = a.k.resolve(const)
                if name in a.last_crop:
                    it, crop = a.last_crop[name]
                    q = float(clf.predict_proba([crop], keys=[f"live:{name}:{it}"])[0])
                    losses.append(_xent(q, value))
                a.label(s, "refine", [pair.prop])
        a.k.clear_near()
        return float(np.mean(losses)) if losses else None

    def after_train(self, pair: Pair) -> int:
        """``refine.after_train``: right after ``pair``'s Train action, in the main loop, visit the
        object and value its classifier is most unsure about (the ``"unsure"`` pick over the pair's
        candidates), retrain, and again, while that held-out loss is at least ``refine.confident``,
        fewer than ``after_train`` visits were made and the budget has room to spare (:meth:`spare`:
        the pairs still to learn come first). Returns the visits made."""
        a, cfg = self.a, self.a.cfg.refine
        made = 0
        while made < cfg.after_train and a.iteration < a.budget_end and self.spare() > 0:
            cands = [c for c in self.candidates() if c[1] == pair]
            if not cands:
                break
            loss: dict = {}
            key, p, const, value = self.pick(cands, "unsure", loss)
            if loss[key] < cfg.confident:  # sure of every object and value the agent can show it
                a._trace({"event": "sure", "iteration": a.iteration, "pair": str(pair), "loss": round(loss[key], 4)})
                break
            it0 = a.iteration
            self.round(key, p, const, value, "after_train")
            made += 1
            if a.iteration == it0:  # nothing reachable: no operation spent
                break
        return made

    def spare(self) -> float:
        """Iterations the budget has beyond what the open pairs of the types seen so far are expected
        to take, at the rate the done pairs took (their iterations, visits included, over their
        number). A type not seen yet is not counted: the domain names every type it could hold, and
        most of those pairs end with one exploration, not with views."""
        a = self.a
        start = a.budget_end - a.cfg.budget.iterations
        seen = set(a.k.objects.values())
        done = sum(a.k.pair_done(p.type, p.prop) for p in a.pairs)
        open_ = sum(not a.k.pair_done(p.type, p.prop) and p.type in seen for p in a.pairs)
        per = (a.iteration - start) / max(1, done)
        return (a.budget_end - a.iteration) - open_ * per

    def round(self, key: str, pair: Pair, const: str, value: bool, why: str = "refine") -> None:
        """One visit (the value set first by acting when the object has the other), the pair retrained
        on what it added, traced and checkpointed."""
        a, st = self.a, self.st
        it0, n0 = a.iteration, len(a.ds)
        loss = None
        try:
            flip = a.k.known_value(const, pair.prop) != value
            if flip:
                st.flips += 1
            if not flip or self.set_value(pair, const, value):
                loss = self.visit(pair, const, value)
            elif const in a.k.objects:
                st.unreachable.add(key)
        finally:
            st.visits[key] = st.visits.get(key, 0) + 1
            st.rounds += 1
            st.iterations += a.iteration - it0
            st.samples += len(a.ds) - n0
        if loss is not None:
            st.loss[key] = loss
        outcome = "no view"
        if len(a.ds) > n0:
            info = a.x.train(pair.type, pair.prop)
            st.retrained += 1
            outcome = f"{len(a.ds) - n0} samples; {info}"
        a._trace(
            {
                "event": why,
                "iteration": a.iteration,
                "ops": a.iteration - it0,
                "pair": str(pair),
                "object": const,
                "value": value,
                "flip": flip,
                "held_out_loss": None if loss is None else round(loss, 4),
                "visits": st.visits[key],
                "outcome": outcome,
                "samples_added": len(a.ds) - n0,
            }
        )
        if hasattr(a.env, "get_state"):
            a.save_checkpoint(force=False)
        if a.progress:
            a.progress(
                {
                    "iteration": a.iteration,
                    "budget": a.budget_end,
                    "action": f"{why}({pair}, {const})",
                    "outcome": outcome,
                    "samples": len(a.ds),
                    "objects": len(a.k.objects),
                    "done": sum(a.k.pair_done(p.type, p.prop) for p in a.pairs),
                    "pairs": len(a.pairs),
                }
            )

    def run(self) -> None:
        """Visit, retrain, pick again, until the budget is spent or nothing is left to refine (an
        :class:`~palop.agent.executor.OutOfBudget` from a low-level step ends it, as any routine)."""
        a = self.a
        idle = 0
        while a.iteration < a.budget_end:
            cands = self.candidates()
            if not cands:
                a._trace({"event": "refine_end", "iteration": a.iteration, "why": "no object of known value"})
                return
            key, pair, const, value = self.pick(cands)
            it0 = a.iteration
            self.round(key, pair, const, value)
            idle = idle + 1 if a.iteration == it0 else 0
            if idle >= max(3, len(cands)):  # every object tried without one operation spent: stuck
                a._trace({"event": "refine_end", "iteration": a.iteration, "why": "no viewpoint reachable"})
                return
