import math

import numpy as np
import pytest

from palop.agent.mapping import FREE, OCCUPIED, Lattice, OccupancyMap
from palop.sim.gl import choose_backend

choose_backend()


def test_lattice_roundtrip_and_moves():
    lat = Lattice((0.3, -0.2), 30.0, 0.25)
    for n in [(0, 0), (3, -2), (-5, 7)]:
        assert lat.node(*lat.world(n)) == n
    # heading along the lattice angle: +i is ahead, +j is to the left
    assert lat.move_action(30.0, (0, 0), (1, 0)) == "MoveAhead"
    assert lat.move_action(30.0, (0, 0), (0, 1)) == "MoveLeft"
    assert lat.move_action(30.0, (0, 0), (-1, 0)) == "MoveBack"
    assert lat.move_action(120.0, (0, 0), (1, 0)) == "MoveRight"
    assert lat.aligned(300.0) and not lat.aligned(0.0)


def test_astar_goes_around_a_wall():
    m = OccupancyMap((0.0, 0.0), size=6.0)
    m.grid[:] = FREE
    for y in np.arange(-1.5, 1.0, 0.05):  # a wall at x = 0.5 with a gap above y = 1.0
        m.mark_occupied(0.5, y)
    lat = Lattice((0.0, 0.0), 0.0)
    path = lat.astar(m, (0, 0), {(4, 0)})
    assert path is not None and path[0] == (0, 0) and path[-1] == (4, 0)
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(path, path[1:]))
    assert all(lat.passable(m, n) for n in path)
    assert max(n[1] for n in path) * 0.25 >= 1.0  # through the gap
    lat.blocked_edges.add(((0, 0), (0, 1)))  # a move that failed is not tried again
    p2 = lat.astar(m, (0, 0), {(0, 2)})
    assert p2 is not None and p2[1] != (0, 1) and len(p2) > 3


def test_map_from_a_simulated_scan():
    pytest.importorskip("mujoco")
    from palop.envs import make

    env = make("household", scene="bathroom_25", width=128, height=128)
    obs = env.reset(seed=0)
    m = OccupancyMap(obs.pose[:2])
    for _ in range(4):
        m.update(obs)
        obs = env.step({"action": "RotateLeft", "degrees": 90})
    sim = env.sim
    free = np.argwhere(m.grid == FREE)
    occ = np.argwhere(m.grid == OCCUPIED)
    assert len(free) > 200 and len(occ) > 50 and m.frontier().any()
    # cells seen free are free in the simulator (up to a cell at the edges of furniture)
    xs = m.x0 + (free[:, 0] + 0.5) * m.res
    ys = m.y0 + (free[:, 1] + 0.5) * m.res
    w, d = sim.spec.size
    inside = (np.abs(xs) < w / 2 + 0.05) & (np.abs(ys) < d / 2 + 0.05)
    assert inside.mean() > 0.99
    env.close()


def _open_navigator():
    import types

    from palop.agent.mapping import FREE
    from palop.agent.navigation import Navigator

    body = types.SimpleNamespace(anchor=lambda c: types.SimpleNamespace(position=(0.0, 0.0, 0.5), extent=0.4))
    nav = Navigator(body, (0.0, 0.0), 0.0, 80)
    nav.map.grid[:] = FREE  # an empty room seen whole
    nav.map._blocked = None
    return nav


class _Pocket:
    """A body at the closed end of a corridor that runs due east (heading 0), 0.25 m a move: every
    move that leaves the corridor, or goes west of its end, is refused."""

    def __init__(self, yaw: float) -> None:
        import types

        self.obs = types.SimpleNamespace(pose=(0.0, 0.0, yaw, 30.0), success=True)
        self.iteration, self.events = 0, []

    def op(self, action):
        import types

        x, y, yaw, h = self.obs.pose
        self.iteration += 1
        turn = {"RotateLeft": 30.0, "RotateRight": -30.0}.get(action)
        if turn is not None:
            self.obs = types.SimpleNamespace(pose=(x, y, (yaw + turn) % 360, h), success=True)
            return self.obs
        heading = math.radians(yaw + {"MoveAhead": 0, "MoveLeft": 90, "MoveBack": 180, "MoveRight": 270}[action])
        nx, ny = x + 0.25 * math.cos(heading), y + 0.25 * math.sin(heading)
        ok = abs(ny) < 0.01 and nx > -0.01
        self.obs = types.SimpleNamespace(pose=(nx, ny, yaw, h) if ok else (x, y, yaw, h), success=ok)
        return self.obs

    def count(self, what):
        self.events.append(what)


@pytest.mark.parametrize("yaw", [0.0, 30.0, 60.0, 300.0, 330.0])
def test_escape_tries_every_heading_out_of_a_pocket(yaw):
    """Boxed in on the map, the escape finds the one free move whatever heading the agent faces
    (before: the moves at two of the three 30-degree offsets only, so from 300 or 30 degrees, say,
    a way out due east was never tried and every later approach failed as unreachable)."""
    from palop.agent.navigation import Navigator

    body = _Pocket(yaw)
    nav = Navigator(body, (0.0, 0.0), yaw, 80)
    assert nav._escape()
    assert body.obs.pose[0] == pytest.approx(0.25) and body.events == ["escape"]
    # the next escape of the same navigation goes on along the corridor, not back to where it began
    assert nav._escape(avoid=[(0.0, 0.0), (0.25, 0.0)])
    assert body.obs.pose[0] == pytest.approx(0.5)
    # at the corridor's end, with the only way out where an escape began: no escape
    closed = Navigator(_Pocket(yaw), (0.0, 0.0), yaw, 80)
    assert not closed._escape(avoid=[(0.25, 0.0)])


def test_novel_viewpoints_go_where_the_views_held_are_not():
    import math

    nav = _open_navigator()

    def where(n):
        x, y = nav.lattice.world(n)
        return math.hypot(x, y), math.atan2(y, x)

    spread = nav.viewpoints("o", 8, 0.45, 1.4)
    fresh = nav.novel_viewpoints("o", 8, 0.45, 1.4, [])
    assert len(spread) == len(fresh) == 8
    # one pick a sector of bearing, as the paper's rule: every 45-degree sector holds one
    assert sorted(int((where(n)[1] + math.pi) // (math.pi / 4)) % 8 for n in fresh) == list(range(8))
    # the data hold close views from every side: the picks go far
    held = [(0.7, a * math.pi / 4) for a in range(-4, 4)]
    far = nav.novel_viewpoints("o", 8, 0.45, 1.4, held)
    assert min(where(n)[0] for n in far) >= 1.2 > max(d for d, _ in held)
    # far views held of other cups: the picks come close
    close = nav.novel_viewpoints("o", 8, 0.45, 1.4, [], [1.5] * 20)
    assert sum(where(n)[0] < 1.0 for n in close) >= 4 and sum(where(n)[0] < 1.0 for n in far) == 0


def test_close_to_holds_at_every_node_approach_picks_for_a_large_object():
    """go_close_to of a bed: approach's nodes lie 0.5-1.1 m from its side, up to 1.6 m from its centre;
    the proximity predicate (close_distance 1.3 m) is measured from the side, so each of them counts."""
    import types

    from palop.config import AgentConfig

    nav = _open_navigator()
    bed = types.SimpleNamespace(position=(0.0, 0.0, 0.4), extent=1.0)
    nav.body.anchor = lambda c: bed
    close = AgentConfig().navigate.close_distance
    goals = nav.lattice.nodes_near(nav.map, 0.0, 0.0, 0.5 + 0.5 * bed.extent, 1.1 + 0.5 * bed.extent)
    assert goals
    centre, side = [], []
    for n in goals:
        x, y = nav.lattice.world(n)
        nav.body.obs = types.SimpleNamespace(pose=(x, y, 0.0, 30.0))
        centre.append(nav.distance("bed_0"))
        side.append(nav.side_distance("bed_0"))
    assert max(side) <= close < max(centre)  # measured from the centre, most of them were "unreachable"
    assert sum(c > close for c in centre) > len(goals) / 3
    nav.body.obs = types.SimpleNamespace(pose=(0.2, 0.0, 0.0, 30.0))  # standing over it: zero, not negative
    assert nav.side_distance("bed_0") == 0.0


def test_navigate_to_goals_that_lie_in_obstacles_gives_up_without_moving():
    """Every goal node inside an obstacle on the map: no path and no escape can reach one, so the
    navigation ends at once (before: it escaped, moving the agent away, up to four times a goal)."""
    from palop.agent.mapping import FREE
    from palop.agent.navigation import Navigator

    body = _Pocket(0.0)
    nav = Navigator(body, (0.0, 0.0), 0.0, 80)
    nav.map.grid[:] = FREE
    goal = (4, 0)
    nav.map.mark_occupied(*nav.lattice.world(goal))
    assert not nav.lattice.passable(nav.map, goal)
    assert not nav.navigate({goal}, 80)
    assert body.iteration == 0 and body.events == []
    nav.map.grid[:] = FREE
    nav.map._blocked = None
    assert nav.navigate({(3, 0)}, 80) and body.obs.pose[0] == pytest.approx(0.75)  # a free one is reached


def test_a_frontier_found_unreachable_stays_skipped_on_the_lattice_an_escape_lays():
    """explore_for blocks a frontier it could not reach; an escape then lays a new lattice (another
    origin, its own blocked edges): the frontier must stay skipped there too (before: it came back,
    and the agent escaped back and forth in a corner for hundreds of operations)."""
    import math
    import types

    from palop.agent.mapping import UNKNOWN, Lattice

    nav = _open_navigator()
    nav.body.obs = types.SimpleNamespace(pose=(0.0, 0.0, 0.0, 30.0))
    i, j = nav.map.cell(1.5, 0.0)
    nav.map.grid[i:, :] = UNKNOWN  # the map unknown beyond x = 1.5 m: a frontier along it
    first = nav.frontier_goals()
    assert first and all(abs(nav.lattice.world(n)[0] - 1.5) < 0.2 for n in first)
    nav.block(first)
    nav.lattice = Lattice((0.1, 0.07), 0.0)  # an escape moved the agent and laid a new lattice
    later = nav.frontier_goals()
    blocked = [Lattice((0.0, 0.0), 0.0).world(n) for n in first]
    assert later and all(
        min(math.hypot(x - bx, y - by) for bx, by in blocked) > 0.2 for x, y in map(nav.lattice.world, later)
    )


def test_a_frame_changes_the_map_as_on_the_whole_grid():
    """update works on the window of the grid the frame's points fall in: the same grid and evidence
    counts as the rule applied to the whole grid."""
    from types import SimpleNamespace

    rng = np.random.default_rng(5)
    m = OccupancyMap((0.0, 0.0), size=8.0, stride=1)
    grid, hits = m.grid.copy(), m.hits.copy()
    K = np.array([[40.0, 0, 16], [0, 40.0, 16], [0, 0, 1]])
    for k in range(30):
        # a camera 1 m up, looking down at the floor and at boxes, moved about
        a = rng.uniform(0, 2 * math.pi)
        T = np.eye(4)
        T[:3, :3] = np.array([[math.cos(a), 0, math.sin(a)], [math.sin(a), 0, -math.cos(a)], [0, -1, 0]])
        T[:3, :3] = T[:3, :3] @ np.array(
            [[1, 0, 0], [0, math.cos(0.6), math.sin(0.6)], [0, -math.sin(0.6), math.cos(0.6)]]
        )
        T[:3, 3] = (*rng.uniform(-2, 2, 2), 1.0)
        depth = rng.uniform(0.3, 6.0, (32, 32)).astype(np.float32)
        obs = SimpleNamespace(depth=depth, K=K, cam_to_world=T)
        m.update(obs)
        # the rule on the whole grid
        from palop.perception.geometry import backproject

        pts = backproject(depth, K, T, None, stride=1)
        ij = ((pts[:, :2] - (m.x0, m.y0)) / m.res).astype(np.int64)
        ok = (ij >= 0).all(axis=1) & (ij < m.n).all(axis=1)
        ij, z = ij[ok], pts[ok, 2]
        free_now = np.zeros_like(grid, bool)
        free_now[tuple(ij[z < m.floor].T)] = True
        occ_now = np.zeros_like(grid, bool)
        occ_now[tuple(ij[(z >= m.floor) & (z <= m.top)].T)] = True
        hits[occ_now] = np.minimum(hits[occ_now] + 1, 50)
        clear = free_now & ~occ_now
        hits[clear] = np.maximum(hits[clear] - 1, 0)
        grid[clear & (hits == 0)] = FREE
        grid[occ_now] = OCCUPIED
        assert np.array_equal(m.grid, grid) and np.array_equal(m.hits, hits), k
    assert (m.grid == OCCUPIED).any() and (m.grid == FREE).any()
