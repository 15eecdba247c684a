"""The fast replanning path.

The agent replans after every action, thousands of times a run, and between two calls mostly
only the state changes. This backend grounds each action schema once per (objects of its
parameter types, static facts it checks), prunes by backward relevance to the goal, keeps the
SAS+ text of the task, and writes only the initial state anew before handing the task to Fast
Downward's search. Domains outside its STRIPS fragment fall back to ``fd-translate``.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Hashable

from ..errors import ConfigError, UnsupportedFeatureError
from ..pddl.ast import Domain, Fact, Problem
from ..pddl.semantics import Universe
from .agenda import AgendaPlanner
from .base import Plan, Planner, PlanResult, Timeout, Unsolvable, collector_frozen
from .fast_downward import FF_LAZY, FastDownwardTranslate, run_search
from .grounding import (
    GroundAction,
    GroundingTimeout,
    _ground_action,
    _literals,
    _relevant,
    static_predicates,
    strips_goal,
)
from .sas import SasTask

__all__ = ["IncrementalPlanner"]


class IncrementalPlanner(Planner):
    """Cached grounding + Fast Downward search (lazy greedy, FF with preferred operators)."""

    name = "palop"

    def __init__(
        self, search: list[str] | None = None, cache_size: int = 256, use_agenda: bool = True, fast_path: str = "auto"
    ) -> None:
        if fast_path not in ("auto", "always", "never"):
            raise ConfigError(f"fast_path must be auto, always or never, not {fast_path!r}")
        self.fast_path = fast_path
        self.search = search or FF_LAZY
        self.use_agenda = use_agenda
        self.agenda_share = 0.5
        self.agenda_max_s = 1.0
        self.cache_size = cache_size
        self._schemas: OrderedDict[tuple, list[GroundAction]] = OrderedDict()
        self._tasks: OrderedDict[tuple, SasTask] = OrderedDict()
        self._agendas: OrderedDict[int, AgendaPlanner] = OrderedDict()
        self._domain_info: dict[int, tuple[Domain, set[str], dict[str, set[str]]]] = {}
        self._fallback: FastDownwardTranslate | None = None
        self.stats = {
            "calls": 0,
            "schema_groundings": 0,
            "task_builds": 0,
            "fallbacks": 0,
            "agenda_fallbacks": 0,
            "handed_to_fd": 0,
        }

    def _info(self, domain: Domain) -> tuple[set[str], dict[str, set[str]]]:
        got = self._domain_info.get(id(domain))
        if got is None or got[0] is not domain:
            sp = static_predicates(domain)
            checked = {
                a.name: {at.pred for at, _ in _literals(a.precondition, a.name) if at.pred in sp}
                for a in domain.actions.values()
            }
            got = (domain, sp, checked)
            self._domain_info[id(domain)] = got
        return got[1], got[2]

    def _put(self, cache: OrderedDict, key: Hashable, value) -> None:
        cache[key] = value
        if len(cache) > self.cache_size:
            cache.popitem(last=False)

    def task(self, domain: Domain, problem: Problem, deadline: float = float("inf")) -> SasTask:
        """The SAS task for ``problem`` (cached; exposed for tests and benchmarks).

        Raises:
            GroundingTimeout: grounding passed ``deadline``.
        """
        sp, checked = self._info(domain)
        goal = strips_goal(problem.goal)
        u = Universe(domain, problem.objects)
        static_by_pred: dict[str, list[Fact]] = {}
        for f in problem.init:
            if f[0] in sp:
                static_by_pred.setdefault(f[0], []).append(f)
        parts_keys = []
        grounded: list[GroundAction] = []
        for a in domain.actions.values():
            if time.perf_counter() > deadline:
                raise GroundingTimeout(a.name)
            pools = tuple(tuple(u.of_type(p.type)) for p in a.params)
            stat = frozenset(f for pred in checked[a.name] for f in static_by_pred.get(pred, ()))
            key = (id(domain), a.name, pools, stat)
            got = self._schemas.get(key)
            if got is None:
                got = _ground_action(a, u, stat, sp, deadline)
                self._put(self._schemas, key, got)
                self.stats["schema_groundings"] += 1
            else:
                self._schemas.move_to_end(key)
            parts_keys.append(id(got))
            grounded.extend(got)
        tkey = (tuple(parts_keys), tuple(goal))
        task = self._tasks.get(tkey)
        if task is None:
            task = SasTask(_relevant(grounded, goal, deadline), goal, deadline)
            self._put(self._tasks, tkey, task)
            self.stats["task_builds"] += 1
        else:
            self._tasks.move_to_end(tkey)
        return task

    def _fd(self, domain: Domain, problem: Problem, timeout: float) -> PlanResult:
        if self._fallback is None:
            self._fallback = FastDownwardTranslate()
        return self._fallback.plan(domain, problem, timeout)

    def plan(self, domain: Domain, problem: Problem, timeout: float = 60.0) -> PlanResult:
        """Plan on the fast path for a learning domain; hand any other task to Fast Downward at once.

        The fast path pays off when the same domain is planned for again and again with a changing
        state (the agent's replanning: groundings and the SAS text are cached, the goal agenda
        answers in milliseconds). A one-off task of another shape gains nothing from the cache, and
        Fast Downward's own translator and search (in-process, ``fd-translate``) are the right tool
        for it: ``fast_path="auto"`` (default) decides by the domain's shape, ``"always"`` and
        ``"never"`` force one path.
        """
        t0 = time.perf_counter()
        self.stats["calls"] += 1
        if self.fast_path == "never" or (self.fast_path == "auto" and not _learning_shaped(domain)):
            self.stats["handed_to_fd"] += 1
            return self._fd(domain, problem, timeout)
        with collector_frozen():  # the limit is kept between steps: no full collection may come between
            return self._fast(domain, problem, timeout, t0)

    def _fast(self, domain: Domain, problem: Problem, timeout: float, t0: float) -> PlanResult:
        """The fast path: the cached grounding, the goal agenda, then the full search."""
        try:
            task = self.task(domain, problem, deadline=t0 + timeout)
        except GroundingTimeout:
            return Timeout(time.perf_counter() - t0, self.name)
        except UnsupportedFeatureError:
            self.stats["fallbacks"] += 1
            return self._fd(domain, problem, timeout - (time.perf_counter() - t0))
        if time.perf_counter() - t0 >= timeout:
            return Timeout(time.perf_counter() - t0, self.name)
        goal = strips_goal(problem.goal)
        init = problem.init
        if not all(f in task.atoms for f in goal if f not in init):
            return Unsolvable("a goal atom has no achiever", self.name, time.perf_counter() - t0)
        if all(f in init for f in goal):
            return Plan((), self.name, time.perf_counter() - t0)
        if self.use_agenda:
            ag = self._agendas.get(id(task))
            if ag is None or ag.actions is not task.actions:
                ag = AgendaPlanner(task.actions, goal)
                self._put(self._agendas, id(task), ag)
            # the agenda gets a share of the time, capped (a failing agenda must not cost more when the
            # limit is raised); the full search keeps the rest
            got_plan = ag.plan(init, deadline=t0 + min(timeout * self.agenda_share, self.agenda_max_s))
            if got_plan is not None:
                return Plan(
                    tuple((a.name, a.args) for a in got_plan),
                    self.name,
                    time.perf_counter() - t0,
                    {"method": "agenda", "operators": len(task.actions), **ag.stats},
                )
            self.stats["agenda_fallbacks"] += 1
        sas = task.text(init)
        t_build = time.perf_counter() - t0
        if t_build >= timeout:
            return Timeout(t_build, self.name)
        kind, got = run_search(sas, timeout - t_build, self.search)
        dt = time.perf_counter() - t0
        if kind == "timeout":
            return Timeout(dt, self.name)
        if kind == "unsolvable":
            return Unsolvable(str(got), self.name, dt)
        steps = []
        for line in got:
            line = line.strip()
            if line.startswith("("):
                steps.append(task.step(line.strip("()").split()[0]))
        return Plan(
            tuple(steps),
            self.name,
            dt,
            {"method": "search", "build_s": t_build, "operators": len(task.actions), "variables": len(task.atoms)},
        )


def _learning_shaped(domain: Domain) -> bool:
    """True for a domain palop's compiler made (its reified types and values), the fast path's shape."""
    from ..pddl.compiler import TYPE_META, VALUE_META

    return TYPE_META in domain.types and VALUE_META in domain.types
