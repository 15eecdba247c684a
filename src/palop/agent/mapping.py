"""Mapping and navigation: an occupancy grid built online from depth, A* on the agent's lattice, frontiers.

The agent moves like AI2-THOR's: 0.25 m steps ahead, back, left and right relative to its heading.
While its heading is at the lattice angle (the start heading, modulo 90 degrees) every move lands on
the lattice, so navigation plans over lattice nodes and each edge is one MoveX operation. Unknown
cells are optimistically free for paths (a move that fails marks the edge blocked); goals must be
cells seen free.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from ..perception.geometry import backproject

__all__ = ["OccupancyMap", "Lattice", "UNKNOWN", "FREE", "OCCUPIED"]

UNKNOWN, FREE, OCCUPIED = 0, 1, 2


class OccupancyMap:
    """A 2D grid around the start position: unknown, free (floor seen) or occupied (something 6 cm-1.9 m high)."""

    def __init__(
        self,
        origin: tuple[float, float],
        size: float = 24.0,
        res: float = 0.05,
        floor: float = 0.06,
        top: float = 1.9,
        agent_radius: float = 0.2,
        stride: int = 3,
    ) -> None:
        self.res, self.n = res, int(size / res)
        self.x0, self.y0 = origin[0] - size / 2, origin[1] - size / 2
        self.grid = np.zeros((self.n, self.n), np.uint8)
        self.hits = np.zeros((self.n, self.n), np.int16)
        self.floor, self.top, self.stride = floor, top, stride
        self.radius = agent_radius
        self._blocked: np.ndarray | None = None

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """The grid cell of a world point."""
        return int((x - self.x0) / self.res), int((y - self.y0) / self.res)

    def inside(self, i: int, j: int) -> bool:
        """True when the cell is on the grid."""
        return 0 <= i < self.n and 0 <= j < self.n

    def update(self, obs) -> None:
        """Fold one frame's depth in: floor points free cells, points 6 cm-1.9 m high occupy them (with evidence counts)."""
        if obs.depth is None:
            return
        pts = backproject(obs.depth, obs.K, obs.cam_to_world, None, stride=self.stride)
        # the cells' two indices as two flat arrays (reductions along one axis of an (N, 2) array are
        # several times slower; the same numbers)
        ci = ((pts[:, 0] - self.x0) / self.res).astype(np.int64)
        cj = ((pts[:, 1] - self.y0) / self.res).astype(np.int64)
        ok = (ci >= 0) & (ci < self.n) & (cj >= 0) & (cj < self.n)
        ci, cj, z = ci[ok], cj[ok], pts[ok, 2]
        self._blocked = None
        if not len(ci):
            return
        # only the window of the grid the frame's points fall in can change
        i0, j0 = int(ci.min()), int(cj.min())
        ci -= i0
        cj -= j0
        grid = self.grid[i0 : i0 + int(ci.max()) + 1, j0 : j0 + int(cj.max()) + 1]  # views: written through
        hits = self.hits[i0 : i0 + grid.shape[0], j0 : j0 + grid.shape[1]]
        fl = z < self.floor
        obst = (z >= self.floor) & (z <= self.top)
        free_now = np.zeros_like(grid, bool)
        free_now[ci[fl], cj[fl]] = True
        occ_now = np.zeros_like(grid, bool)
        occ_now[ci[obst], cj[obst]] = True
        # evidence: an obstacle seen twice stays; floor seen where an obstacle was seen once clears it
        hits[occ_now] = np.minimum(hits[occ_now] + 1, 50)
        clear = free_now & ~occ_now
        hits[clear] = np.maximum(hits[clear] - 1, 0)
        grid[clear & (hits == 0)] = FREE
        grid[occ_now] = OCCUPIED

    def mark_free(self, x: float, y: float, r: float) -> None:
        """Mark a disc free (where the agent stands)."""
        self._disc(x, y, r, FREE)

    def mark_occupied(self, x: float, y: float, r: float = 0.05) -> None:
        """Mark a disc occupied for good (a move the environment refused)."""
        self._disc(x, y, r, OCCUPIED)
        i, j = self.cell(x, y)
        if self.inside(i, j):
            self.hits[i, j] = 50

    def _disc(self, x, y, r, value) -> None:
        i, j = self.cell(x, y)
        k = int(math.ceil(r / self.res))
        for di in range(-k, k + 1):
            for dj in range(-k, k + 1):
                if di * di + dj * dj <= k * k and self.inside(i + di, j + dj):
                    self.grid[i + di, j + dj] = value
        self._blocked = None

    def blocked(self) -> np.ndarray:
        """Cells where the agent's centre cannot be: occupied cells grown by the agent's radius."""
        if self._blocked is None:
            occ = self.grid == OCCUPIED
            k = int(math.ceil(self.radius / self.res))
            out = np.zeros_like(occ)
            n = self.n
            for di in range(-k, k + 1):
                for dj in range(-k, k + 1):
                    if di * di + dj * dj > k * k:
                        continue
                    src = occ[max(di, 0) : n + min(di, 0), max(dj, 0) : n + min(dj, 0)]
                    out[max(-di, 0) : n + min(-di, 0), max(-dj, 0) : n + min(-dj, 0)] |= src
            self._blocked = out
        return self._blocked

    def frontier(self) -> np.ndarray:
        """Free cells next to an unknown cell."""
        g = self.grid
        unk = g == UNKNOWN
        near = np.zeros_like(unk)
        near[1:, :] |= unk[:-1, :]
        near[:-1, :] |= unk[1:, :]
        near[:, 1:] |= unk[:, :-1]
        near[:, :-1] |= unk[:, 1:]
        return (g == FREE) & near

    def known_fraction(self) -> float:
        """The share of cells seen (free or occupied)."""
        return float((self.grid != UNKNOWN).mean())


@dataclass
class Lattice:
    """Nodes origin + i*g*u + j*g*v, u along the lattice angle, v 90 degrees to its left."""

    origin: tuple[float, float]
    angle: float  # degrees
    step: float = 0.25
    blocked_edges: set = field(default_factory=set)

    def world(self, node: tuple[int, int]) -> tuple[float, float]:
        """The world point of a lattice node."""
        a = math.radians(self.angle)
        i, j = node
        return (
            self.origin[0] + self.step * (i * math.cos(a) - j * math.sin(a)),
            self.origin[1] + self.step * (i * math.sin(a) + j * math.cos(a)),
        )

    def node(self, x: float, y: float) -> tuple[int, int]:
        """The lattice node nearest a world point."""
        a = math.radians(self.angle)
        dx, dy = x - self.origin[0], y - self.origin[1]
        return (
            round((dx * math.cos(a) + dy * math.sin(a)) / self.step),
            round((-dx * math.sin(a) + dy * math.cos(a)) / self.step),
        )

    def aligned(self, yaw: float) -> bool:
        """True when the heading is the lattice's angle modulo 90 degrees (moves stay on the lattice)."""
        return abs(((yaw - self.angle) % 90 + 45) % 90 - 45) < 1e-6

    def move_action(self, yaw: float, a: tuple[int, int], b: tuple[int, int]) -> str:
        """The MoveX operation that takes the agent (heading ``yaw``, aligned) from node a to its neighbour b."""
        di, dj = b[0] - a[0], b[1] - a[1]
        phi = self.angle + math.degrees(math.atan2(dj, di))
        rel = round(((phi - yaw) % 360) / 90) % 4
        return ("MoveAhead", "MoveLeft", "MoveBack", "MoveRight")[rel]

    def passable(self, m: OccupancyMap, node: tuple[int, int]) -> bool:
        """True when the node's cell is on the map and not blocked (obstacles grown by the agent's radius)."""
        i, j = m.cell(*self.world(node))
        return m.inside(i, j) and not m.blocked()[i, j]

    def astar(
        self, m: OccupancyMap, start: tuple[int, int], goals: set[tuple[int, int]], max_expansions: int = 20000
    ) -> list[tuple[int, int]] | None:
        """Shortest 4-connected path from start to any goal; unknown cells cost a little more."""
        if not goals:
            return None
        if start in goals:
            return [start]
        gl = list(goals)
        garr = np.array(gl)
        few = len(gl) <= 32  # the heuristic in plain Python (the same integer, as a float) for few goals

        def h(n):
            if few:
                return float(min(abs(gi - n[0]) + abs(gj - n[1]) for gi, gj in gl))
            return float(np.min(np.abs(garr[:, 0] - n[0]) + np.abs(garr[:, 1] - n[1])))

        # passable() and the cell under a node, as world() and cell() compute them (the same floats),
        # with the map's blocked cells read once: the map does not change while a path is searched
        grid, blocked = m.grid, m.blocked()
        a = math.radians(self.angle)
        cos_a, sin_a = math.cos(a), math.sin(a)
        ox, oy, step_m = self.origin[0], self.origin[1], self.step
        x0, y0, res, size = m.x0, m.y0, m.res, m.n
        edges = self.blocked_edges
        openq = [(h(start), 0.0, start)]
        came: dict = {start: None}
        cost = {start: 0.0}
        exp = 0
        while openq and exp < max_expansions:
            _, g, n = heapq.heappop(openq)
            if g > cost.get(n, math.inf):
                continue
            exp += 1
            if n in goals:
                path = [n]
                while came[path[-1]] is not None:
                    path.append(came[path[-1]])
                return path[::-1]
            for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                nb = (n[0] + d[0], n[1] + d[1])
                if (n, nb) in edges:
                    continue
                i, j = nb
                ci = int((ox + step_m * (i * cos_a - j * sin_a) - x0) / res)
                cj = int((oy + step_m * (i * sin_a + j * cos_a) - y0) / res)
                if not (0 <= ci < size and 0 <= cj < size) or blocked[ci, cj]:
                    continue
                ng = g + (1.0 if grid[ci, cj] == FREE else 1.5)
                if ng < cost.get(nb, math.inf):
                    cost[nb], came[nb] = ng, n
                    heapq.heappush(openq, (ng + h(nb), ng, nb))
        return None

    def nodes_near(
        self, m: OccupancyMap, x: float, y: float, rmin: float, rmax: float, known_free: bool = True
    ) -> list[tuple[int, int]]:
        """Passable nodes at rmin-rmax from a point (only cells seen free when ``known_free``)."""
        c = self.node(x, y)
        k = int(math.ceil(rmax / self.step)) + 1
        out = []
        blocked = m.blocked()
        for di in range(-k, k + 1):
            for dj in range(-k, k + 1):
                n = (c[0] + di, c[1] + dj)
                wx, wy = self.world(n)
                d = math.hypot(wx - x, wy - y)
                if not rmin <= d <= rmax:
                    continue
                i, j = m.cell(wx, wy)
                if not m.inside(i, j) or blocked[i, j] or (known_free and m.grid[i, j] != FREE):
                    continue
                out.append(n)
        return out
