"""Goal-agenda planning with memoised sub-plans, the core of the fast replanning path.

The goal of a learning problem is a conjunction of one atom a pair. For each goal atom, backward
relevance gives a small sub-task (the actions that can matter for it). Sub-goals are solved in
turn, each from the state the previous sub-plans lead to, by greedy best-first search with the
additive heuristic on its sub-task alone. A sub-plan depends only on the state restricted to the
atoms of its sub-task, so it is memoised under that projection: between two replanning calls
only the sub-goals whose atoms changed are searched again.

Sound by construction (a sub-plan's preconditions and effects lie inside its sub-task) and checked
at the end; when a sub-goal cannot be reached from the serialised state, or a goal atom is undone,
:meth:`AgendaPlanner.plan` returns None and the caller searches the whole task.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections import OrderedDict

from ..pddl.ast import Fact
from .grounding import GroundAction, GroundingTimeout, _relevant

__all__ = ["AgendaPlanner"]


class _SubTask:
    def __init__(self, actions: list[GroundAction], goal: Fact) -> None:
        self.actions = actions
        self.goal = goal
        self.atoms = frozenset(f for a in actions for f in (*a.pre_pos, *a.pre_neg, *a.add, *a.delete)) | {goal}
        self.by_pre: dict[Fact, list[int]] = {}
        for i, a in enumerate(actions):
            for f in a.pre_pos:
                self.by_pre.setdefault(f, []).append(i)
        self.no_pre = [i for i, a in enumerate(actions) if not a.pre_pos]
        self.index = {id(a): i for i, a in enumerate(actions)}

    def applicable(self, s: frozenset[Fact]) -> list[int]:
        out = []
        for i, a in enumerate(self.actions):
            if all(f in s for f in a.pre_pos) and not any(f in s for f in a.pre_neg):
                out.append(i)
        return out

    def h_add(self, s: frozenset[Fact]) -> float:
        """Additive heuristic (negative preconditions relaxed away)."""
        if self.goal in s:
            return 0.0
        inf = float("inf")
        cost: dict[Fact, float] = {}
        missing = [len(a.pre_pos) for a in self.actions]
        heap: list[tuple[float, int, Fact]] = []
        tie = itertools.count()

        def fire(i: int) -> None:
            a = self.actions[i]
            c = 1.0 + sum(cost[f] for f in a.pre_pos)
            for f in a.add:
                if c < cost.get(f, inf):
                    cost[f] = c
                    heapq.heappush(heap, (c, next(tie), f))

        for f in s:
            cost[f] = 0.0
            heapq.heappush(heap, (0.0, next(tie), f))
        for i in self.no_pre:
            fire(i)
        done: set[Fact] = set()
        while heap:
            c, _, f = heapq.heappop(heap)
            if f in done:
                continue
            done.add(f)
            if f == self.goal:
                return c
            for i in self.by_pre.get(f, ()):
                missing[i] -= 1
                if missing[i] == 0:
                    fire(i)
        return inf

    def search(
        self, s0: frozenset[Fact], max_expansions: int = 20000, deadline: float = float("inf")
    ) -> list[int] | None:
        """Greedy best-first search with h_add; None when the sub-goal is unreachable."""
        h0 = self.h_add(s0)
        if h0 == float("inf"):
            return None
        tie = itertools.count()
        open_: list[tuple[float, int, int, frozenset[Fact]]] = [(h0, 0, next(tie), s0)]
        parent: dict[frozenset[Fact], tuple[frozenset[Fact], int] | None] = {s0: None}
        expansions = 0
        while open_ and expansions < max_expansions:
            _, g, _, s = heapq.heappop(open_)
            if self.goal in s:
                path = []
                while parent[s] is not None:
                    prev, i = parent[s]  # type: ignore[misc]
                    path.append(i)
                    s = prev
                return path[::-1]
            expansions += 1
            if time.perf_counter() > deadline:  # each expansion may cost milliseconds on a big task
                return None
            for k, i in enumerate(self.applicable(s)):
                if k % 32 == 31 and time.perf_counter() > deadline:
                    return None
                a = self.actions[i]
                t = (s - set(a.delete)) | set(a.add)
                if t in parent:
                    continue
                parent[t] = (s, i)
                h = self.h_add(t)
                if h < float("inf"):
                    heapq.heappush(open_, (h, g + 1, next(tie), t))
        return None


def _forward_relevant(st: _SubTask, s: frozenset[Fact]) -> _SubTask:
    """The sub-task cut to achievers that lie "forward" of the state.

    An achiever of an atom is kept only when its preconditions are reached (h_max) before the
    atom itself. This drops cycles such as going to some object only to move away from it.
    """
    inf = float("inf")
    deletable = {f for a in st.actions for f in a.delete}
    # an action needing an atom false that is true and never deleted can never apply
    dead = [any(f in s and f not in deletable for f in a.pre_neg) for a in st.actions]
    hmax: dict[Fact, float] = {f: 0.0 for f in s}
    missing = [len(a.pre_pos) if not dead[i] else -1 for i, a in enumerate(st.actions)]
    layer = [f for f in s]
    cost_a = [inf] * len(st.actions)
    for i in st.no_pre:
        if not dead[i]:
            cost_a[i] = 0.0
    frontier = [i for i in st.no_pre if not dead[i]]
    level = 0.0
    seen_layer = set(layer)
    while layer or frontier:
        for f in layer:
            for i in st.by_pre.get(f, ()):
                missing[i] -= 1
                if missing[i] == 0:
                    cost_a[i] = level
                    frontier.append(i)
        layer = []
        for i in frontier:
            for f in st.actions[i].add:
                if f not in hmax:
                    hmax[f] = level + 1
                    if f not in seen_layer:
                        seen_layer.add(f)
                        layer.append(f)
        frontier = []
        level += 1
    keep: set[int] = set()
    need_true, need_false = {st.goal}, set()
    stack: list[tuple[Fact, bool]] = [(st.goal, True)]
    by_add: dict[Fact, list[int]] = {}
    by_del: dict[Fact, list[int]] = {}
    for i, a in enumerate(st.actions):
        for f in a.add:
            by_add.setdefault(f, []).append(i)
        for f in a.delete:
            by_del.setdefault(f, []).append(i)
    while stack:
        f, pos = stack.pop()
        if pos and f in s:
            continue
        if not pos and f not in s:
            continue
        for i in (by_add if pos else by_del).get(f, ()):
            if i in keep or cost_a[i] == inf:
                continue
            if pos and cost_a[i] >= hmax.get(f, inf):
                continue
            keep.add(i)
            a = st.actions[i]
            for g in a.pre_pos:
                if g not in need_true:
                    need_true.add(g)
                    stack.append((g, True))
            for g in a.pre_neg:
                if g not in need_false:
                    need_false.add(g)
                    stack.append((g, False))
    return _SubTask([st.actions[i] for i in sorted(keep)], st.goal)


class AgendaPlanner:
    """Serialised, memoised planning over one grounded task."""

    def __init__(self, actions: list[GroundAction], goal: list[Fact], memo_size: int = 4096) -> None:
        self.actions = actions
        self.goal = list(goal)
        self.index = {id(a): i for i, a in enumerate(actions)}
        self.subtasks: dict[Fact, _SubTask] = {}  # built on first need (each is a relevance pass)
        self.memo: OrderedDict[tuple, tuple[GroundAction, ...]] = OrderedDict()
        self.memo_size = memo_size
        self.stats = {"searches": 0, "memo_hits": 0, "search_s": 0.0}

    def plan(self, init: frozenset[Fact], deadline: float = float("inf")) -> list[GroundAction] | None:
        """A plan from ``init``, or None (serialisation failed or the deadline passed)."""
        s = frozenset(init)
        out: list[GroundAction] = []
        for g in self.goal:
            if g in s:
                continue
            if time.perf_counter() > deadline:
                return None
            st = self.subtasks.get(g)
            if st is None:
                try:
                    st = self.subtasks[g] = _SubTask(_relevant(self.actions, [g], deadline), g)
                except GroundingTimeout:
                    return None
            proj = s & st.atoms
            key = (g, proj)
            sub = self.memo.get(key)
            if sub is None:
                t0 = time.perf_counter()
                cut = _forward_relevant(st, proj)
                idx = cut.search(proj, deadline=deadline)
                if idx is not None:
                    idx = [st.index[id(cut.actions[i])] for i in idx]
                elif time.perf_counter() < deadline:
                    idx = st.search(proj, deadline=deadline)
                self.stats["searches"] += 1
                self.stats["search_s"] += time.perf_counter() - t0
                if idx is None:
                    return None
                sub = tuple(st.actions[i] for i in idx)
                self.memo[key] = sub
                if len(self.memo) > self.memo_size:
                    self.memo.popitem(last=False)
            else:
                self.stats["memo_hits"] += 1
                self.memo.move_to_end(key)
            for a in sub:
                if not all(f in s for f in a.pre_pos) or any(f in s for f in a.pre_neg):
                    return None  # cannot happen for a sound sub-task; checked all the same
                s = (s - set(a.delete)) | set(a.add)
            out.extend(sub)
        if not all(g in s for g in self.goal):
            return None
        return out
