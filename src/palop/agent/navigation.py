"""Navigation: turning, looking, A* on the lattice, escapes, approaching and facing anchored objects.

The navigator moves the agent with the low-level moves every environment understands
(:data:`palop.envs.base.NAVIGATION`), each one operation of the budget, through a :class:`Body`:
the loop that counts iterations and senses after every step. It keeps the occupancy map and the
lattice; it knows nothing of domains or properties.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from .mapping import Lattice, OccupancyMap

__all__ = ["Navigator", "Body"]

#: the four moves, as offsets from the heading (degrees counter-clockwise; yaw 0 faces +x)
_MOVES = (("MoveAhead", 0.0), ("MoveLeft", 90.0), ("MoveRight", -90.0), ("MoveBack", 180.0))
_ESCAPES = 4  # escapes one navigation may make before it gives up


class Body(Protocol):
    """What the navigator needs from the loop: one operation, the last observation, sightings."""

    @property
    def obs(self) -> Any:
        """The last observation."""
        ...

    @property
    def iteration(self) -> int:
        """Operations spent so far."""
        ...

    def op(self, action: dict | str) -> object:
        """Execute one low-level operation (one iteration) and sense."""
        ...

    def sensed(self, const: str) -> object | None:
        """The sighting of ``const`` in the last frame, if any."""
        ...

    def anchor(self, const: str) -> object:
        """The anchor of ``const`` (position, extent)."""
        ...

    def count(self, what: str) -> None:
        """Count a navigation event (escape, relattice) in the run's failures."""
        ...


class Navigator:
    """The occupancy map, the lattice, and the routines that move the agent on them."""

    def __init__(
        self, body: Body, origin: tuple[float, float], yaw: float, nav_budget: int, map_radius: float = 0.15
    ) -> None:
        self.body = body
        self.nav_budget = nav_budget
        self.map = OccupancyMap(origin, agent_radius=map_radius)
        self.lattice = Lattice(origin, yaw % 90, step=0.25)
        self._last_lattice: Lattice | None = None
        self.visited: set[tuple[float, float]] = set()
        # frontier places found unreachable (world points: an escape lays a new lattice, and the
        # old lattice's blocked edges go with it)
        self.unreachable: list[tuple[float, float]] = []
        self._frontier_lattice: Lattice | None = None
        self.path: list[tuple[float, float]] = []

    @property
    def pose(self) -> tuple[float, ...]:
        """The agent's pose: x, y, yaw and horizon (degrees)."""
        return self.body.obs.pose  # type: ignore[attr-defined]

    def sense(self, obs) -> None:
        """Fold one observation into the map and the path."""
        self.map.update(obs)
        self.map.mark_free(obs.pose[0], obs.pose[1], 0.15)
        self.path.append((float(obs.pose[0]), float(obs.pose[1])))

    # --- turning and looking ----------------------------------------------------------------------
    def turn_to(self, yaw: float) -> None:
        """Rotate in 30-degree steps until the heading is within 15 degrees of ``yaw``."""
        while True:
            d = ((yaw - self.pose[2] + 180) % 360) - 180
            if abs(d) < 15:
                return
            self.body.op("RotateLeft" if d > 0 else "RotateRight")

    def look(self, horizon: float) -> None:
        """Tilt the camera to the nearest 30-degree horizon in -30..60."""
        target = max(-30.0, min(60.0, 30.0 * round(horizon / 30.0)))
        while abs(self.pose[3] - target) > 1:
            if not self.body.op("LookDown" if self.pose[3] < target else "LookUp").success:  # type: ignore[attr-defined]
                return

    def align(self) -> None:
        """Turn to the nearest lattice heading (moves then stay on the lattice), camera 30 degrees down."""
        while not self.lattice.aligned(self.pose[2]):
            d = (self.pose[2] - self.lattice.angle) % 90
            self.body.op("RotateRight" if d <= 45 else "RotateLeft")
        self.look(30.0)

    def scan(self) -> None:
        """Look around: four quarter turns (each one operation, as AI2-THOR's RotateLeft(degrees=90))."""
        self.look(30.0)
        for _ in range(4):
            self.body.op({"action": "RotateLeft", "degrees": 90})

    # --- paths --------------------------------------------------------------------------------------
    def here(self) -> tuple[int, int]:
        """The lattice node the agent stands on."""
        return self.lattice.node(self.pose[0], self.pose[1])

    def navigate(self, goals: set, budget: int, stop: Callable[[], bool] | None = None) -> bool:
        """Follow A* paths to any goal node, replanning after each step; False when unreachable.

        ``budget`` counts every operation from the call on (turns and escapes too).
        """
        end = self.body.iteration + budget
        escapes = 0
        trail: list[tuple[float, float]] = []  # where this navigation's escapes started from
        self.align()
        while self.body.iteration < end:
            here = self.here()
            if here in goals:
                return True
            goals = {g for g in goals if self.lattice.passable(self.map, g)}
            if not goals:  # every goal lies in an obstacle on the map: no escape would reach one
                return False
            path = self.lattice.astar(self.map, here, goals)
            if path is None:
                # no way on this lattice (the start heading's lattice can be boxed in by furniture):
                # try the lattices turned by 30 and 60 degrees through where the agent stands
                new = self._relattice(goals)
                if new is None:
                    trail.append((self.pose[0], self.pose[1]))
                    if escapes >= _ESCAPES or not self._escape(avoid=trail):
                        return False
                    escapes += 1
                    old = self._last_lattice
                    new = {self.lattice.node(*old.world(g)) for g in goals} if old else goals
                goals = new
                self.align()
                continue
            if len(path) < 2:
                return here in goals
            nxt = path[1]
            obs = self.body.op(self.lattice.move_action(self.pose[2], here, nxt))
            if not obs.success:  # type: ignore[attr-defined]
                self.lattice.blocked_edges.add((here, nxt))
                self.map.mark_occupied(*self.lattice.world(nxt))
            if stop is not None and stop():
                return True
        return False

    def _escape(self, avoid: Sequence[tuple[float, float]] = ()) -> bool:
        """Boxed in on the map: try the four moves, and the same after one and two 30-degree turns
        (all 12 headings), for real; a move back to where an escape of this navigation started is
        not tried (a narrow way out is followed, not walked back and forth). The way out of a
        pocket is often only the way in."""
        self._last_lattice = self.lattice
        x0, y0 = self.pose[0], self.pose[1]
        for turn in (None, "RotateLeft", "RotateLeft"):
            if turn:
                self.body.op(turn)
            for act, offset in _MOVES:
                h = math.radians(self.pose[2] + offset)
                to = (x0 + self.lattice.step * math.cos(h), y0 + self.lattice.step * math.sin(h))
                if any(math.hypot(to[0] - p[0], to[1] - p[1]) < 0.1 for p in avoid):
                    continue
                if self.body.op(act).success:  # type: ignore[attr-defined]
                    x, y, yaw = self.pose[0], self.pose[1], self.pose[2]
                    self.map.mark_free(x, y, 0.1)
                    self.lattice = Lattice((x, y), yaw % 90, self.lattice.step)
                    self.body.count("escape")
                    return True
        return False

    def _relattice(self, goals: set) -> set | None:
        x, y = self.pose[0], self.pose[1]
        for k in (1, 2):
            lat = Lattice((x, y), (self.lattice.angle + 30 * k) % 90, self.lattice.step)
            new = {lat.node(*self.lattice.world(g)) for g in goals}
            new = {g for g in new if lat.passable(self.map, g)}
            if new and lat.astar(self.map, (0, 0), new) is not None:
                self.lattice = lat
                self.body.count("relattice")
                return new
        return None

    # --- objects --------------------------------------------------------------------------------------
    def distance(self, const: str) -> float:
        """Horizontal distance from the agent to the object's estimated centre."""
        a = self.body.anchor(const)
        return math.hypot(a.position[0] - self.pose[0], a.position[1] - self.pose[1])  # type: ignore[attr-defined]

    def side_distance(self, const: str) -> float:
        """Horizontal distance from the agent to the object's side: to its centre less half its extent.

        The side is where :meth:`approach` and :meth:`viewpoints` measure from, so a node they pick
        0.5-1.1 m from the side of a large object (a bed) is that far from it here too.
        """
        return max(0.0, self.distance(const) - 0.5 * float(self.body.anchor(const).extent))  # type: ignore[attr-defined]

    def face(self, const: str) -> bool:
        """Turn and tilt towards an anchored object; True when it is sighted in the frame."""
        camera_height = float(self.body.obs.cam_to_world[2, 3])  # type: ignore[attr-defined]
        a = self.body.anchor(const)
        x, y = self.pose[0], self.pose[1]
        pos = a.position  # type: ignore[attr-defined]
        self.turn_to(30.0 * round(math.degrees(math.atan2(pos[1] - y, pos[0] - x)) / 30.0))
        dist = math.hypot(pos[0] - x, pos[1] - y)
        self.look(math.degrees(math.atan2(camera_height - pos[2], max(dist, 0.1))))
        if self.body.sensed(const) is None:  # try the neighbouring tilts once
            for h in (self.pose[3] + 30, self.pose[3] - 30):
                if -30 <= h <= 60:
                    self.look(h)
                    if self.body.sensed(const) is not None:
                        return True
            return False
        return True

    def approach(self, const: str, rmin: float = 0.5, rmax: float = 1.1, tries: int = 3) -> bool:
        """Go to a lattice node 0.5-1.1 m from the object's side and face it; True when it is in view."""
        a = self.body.anchor(const)
        pos, ext = a.position, a.extent  # type: ignore[attr-defined]
        tried: set = set()
        for _ in range(tries):
            goals = set(self.lattice.nodes_near(self.map, pos[0], pos[1], rmin + 0.5 * ext, rmax + 0.5 * ext)) - tried
            if not goals:
                goals = (
                    set(self.lattice.nodes_near(self.map, pos[0], pos[1], rmin, rmax + 0.6, known_free=False)) - tried
                )
            if not goals:
                return False
            if not self.navigate(goals, self.nav_budget):
                return False
            tried.add(self.here())
            if self.face(const):
                return True
        return False

    def viewpoints(self, const: str, k: int, near: float = 0.45, far: float = 1.4) -> list[tuple[int, int]]:
        """Up to ``k`` lattice nodes spread by angle around the object, ``near``-``far`` m from its side."""
        a = self.body.anchor(const)
        pos, ext = a.position, a.extent  # type: ignore[attr-defined]
        cands = self.lattice.nodes_near(self.map, pos[0], pos[1], near + 0.5 * ext, far + 0.5 * ext)
        if not cands:
            return []
        ang = {n: math.atan2(self.lattice.world(n)[1] - pos[1], self.lattice.world(n)[0] - pos[0]) for n in cands}
        order = sorted(cands, key=lambda n: ang[n])
        return [order[int(i * len(order) / k)] for i in range(min(k, len(order)))]

    def novel_viewpoints(
        self,
        const: str,
        k: int,
        near: float,
        far: float,
        seen: list[tuple[float, float]],
        seen_other: list[float] = (),  # type: ignore[assignment]
    ) -> list[tuple[int, int]]:
        """Up to ``k`` lattice nodes ``near``-``far`` m from the object's side that add what the data lack.

        ``seen``: (distance, bearing around the object) of the views the data already hold of this
        object; ``seen_other``: distances of views of other objects of its type (a bearing means
        nothing across objects). As the paper's rule, the nodes fall in ``k`` sectors of bearing around
        the object, visited in order (a sweep); in each sector the pick is the node farthest, in
        distance (0.5 m a unit) and bearing (45 degrees a unit), from every view held and every node
        picked before it (ties: the nearer to the object).
        """
        a = self.body.anchor(const)
        pos, ext = a.position, a.extent  # type: ignore[attr-defined]
        cands = self.lattice.nodes_near(self.map, pos[0], pos[1], near + 0.5 * ext, far + 0.5 * ext)
        if not cands:
            return []
        feat = {}
        for n in cands:
            wx, wy = self.lattice.world(n)
            feat[n] = (math.hypot(wx - pos[0], wy - pos[1]), math.atan2(wy - pos[1], wx - pos[0]))

        def gap(f, g, same: bool = True) -> float:
            dd = (f[0] - g[0]) / 0.5
            if not same:
                return abs(dd)
            da = math.atan2(math.sin(f[1] - g[1]), math.cos(f[1] - g[1])) / (math.pi / 4)
            return math.hypot(dd, da)

        nearest = {
            n: min([gap(f, g) for g in seen] + [gap(f, (d, 0.0), False) + 1.0 for d in seen_other] + [1e9])
            for n, f in feat.items()
        }
        # as the paper's rule, k sectors of bearing around the object; in each, the node that adds most
        order = sorted(cands, key=lambda n: feat[n][1])
        m = min(k, len(order))
        picks: list[tuple[int, int]] = []
        for i in range(m):
            sector = order[int(i * len(order) / m) : int((i + 1) * len(order) / m)]
            n = max(sector, key=lambda c: (round(nearest[c], 6), -feat[c][0]))
            picks.append(n)
            for c in cands:
                nearest[c] = min(nearest[c], gap(feat[c], feat[n]))
        return picks

    def frontier_goals(self) -> set:
        """The nearest dozen reachable frontier nodes, skipping those near places already scanned."""
        fr = self.map.frontier()
        ii, jj = np.nonzero(fr)
        if len(ii) == 0:
            return set()
        xs, ys = self.map.x0 + (ii + 0.5) * self.map.res, self.map.y0 + (jj + 0.5) * self.map.res
        nodes = {self.lattice.node(x, y) for x, y in zip(xs, ys)}
        here = self.here()
        # frontiers near a place already visited and scanned are ones that looking does not resolve
        # (under furniture, behind a wall): skip them
        vis = np.array(sorted(self.visited)) if self.visited else np.zeros((0, 2))
        bad = np.array(self.unreachable) if self.unreachable else np.zeros((0, 2))
        ok = {
            n
            for n in nodes
            if self.lattice.passable(self.map, n)
            and n != here
            and ((n[0] + 1, n[1]), n) not in self.lattice.blocked_edges
            and (len(vis) == 0 or np.hypot(*(vis - self.lattice.world(n)).T).min() > 0.55)
            and (len(bad) == 0 or np.hypot(*(bad - self.lattice.world(n)).T).min() > 0.2)
        }
        self._frontier_lattice = self.lattice
        if not ok:
            return set()
        return set(sorted(ok, key=lambda n: abs(n[0] - here[0]) + abs(n[1] - here[1]))[:12])

    def block(self, goals: set) -> None:
        """Unreachable frontier nodes (of the lattice :meth:`frontier_goals` gave them on): do not
        try them again, on this lattice or any later one."""
        lat = self._frontier_lattice or self.lattice
        for g in goals:
            lat.blocked_edges.update({((g[0] + d[0], g[1] + d[1]), g) for d in ((1, 0), (-1, 0), (0, 1), (0, -1))})
            self.unreachable.append(lat.world(g))
