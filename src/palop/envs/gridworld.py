"""The grid world: one room of lamps, crates and vases, rendered in first person with numpy alone.

It is palop's second, tiny environment: a layout on the floor plane (walls, pillars, objects made of
axis-aligned boxes) and a ray caster that gives what the household simulator gives (RGB, depth in
metres along the optical axis, instance masks, intrinsics, the camera pose, OpenCV convention),
with the same agent moves (0.25 m steps, 30-degree turns, looking up and down). Properties show as
colour or shape: a lit lamp's shade glows yellow, an opened crate loses its lid (it stands up at the
back and the dark inside shows), a painted crate is red and a painted vase blue.

No MuJoCo and no torch: a step at 128 x 128 takes a few milliseconds, which makes this world the fast
seam for tests of the agent's executor, navigation and knowledge, and the example of bringing one's
own environment.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ..errors import ConfigError, UnknownNameError
from ..sim.motion import MOVES, WorldSettings, camera_to_world, instance_at, intrinsics, move, start_pose

__all__ = [
    "GridConfig",
    "GridWorld",
    "GridObject",
    "generate_layout",
    "PROPERTIES",
    "OBJECT_ACTIONS",
    "grid_scene_names",
]

PROPERTIES = {"lamp": ("lit",), "crate": ("opened", "painted"), "vase": ("painted",)}
OBJECT_ACTIONS = {
    "SwitchOn": ("lit", True),
    "SwitchOff": ("lit", False),
    "Unlatch": ("opened", True),
    "Latch": ("opened", False),
    "Paint": ("painted", True),
    "Scrub": ("painted", False),
}
ALREADY = {
    ("lit", True): "already on",
    ("lit", False): "already off",
    ("opened", True): "already open",
    ("opened", False): "already latched",
    ("painted", True): "already painted",
    ("painted", False): "already clean",
}
HALF = {"lamp": 0.17, "crate": 0.27, "vase": 0.11}  # footprint half-widths, metres
WALL_H = 2.4
_SCENE = re.compile(r"grid_(\d{1,6})")


def grid_scene_names(n: int = 20) -> list[str]:
    """The first ``n`` grid scenes (any ``grid_K`` is a valid, deterministic scene)."""
    return [f"grid_{i}" for i in range(n)]


@dataclass
class GridConfig(WorldSettings):
    """Grid-world settings, named as the household simulator's (AI2-THOR's) where they mean the same."""

    MAX_SIDE: ClassVar[int] = 1024
    width: int = 128
    height: int = 128
    cameraHeight: float = 1.2


@dataclass
class GridObject:
    """One object of the grid world: id, type, where it stands, its property values."""

    id: str
    type: str
    x: float
    y: float
    props: dict[str, bool] = field(default_factory=dict)

    @property
    def half(self) -> float:
        """The object's footprint half-width (metres): what the agent bumps into."""
        return HALF[self.type]

    def parts(self) -> list[tuple[tuple[float, ...], tuple[float, ...], tuple[float, float, float], bool]]:
        """Boxes (lo, hi, colour, glows) that draw the object in its current state."""
        x, y = self.x, self.y

        def box(hx, hy, z0, z1, rgb, glow=False, dx=0.0, dy=0.0):
            return (x + dx - hx, y + dy - hy, z0), (x + dx + hx, y + dy + hy, z1), rgb, glow

        if self.type == "lamp":
            shade = (1.0, 0.86, 0.25) if self.props["lit"] else (0.30, 0.32, 0.42)
            return [
                box(0.15, 0.15, 0.0, 0.05, (0.2, 0.2, 0.22)),
                box(0.03, 0.03, 0.05, 0.9, (0.25, 0.25, 0.27)),
                box(0.17, 0.17, 0.9, 1.12, shade, glow=self.props["lit"]),
            ]
        if self.type == "crate":
            body = (0.78, 0.18, 0.16) if self.props["painted"] else (0.55, 0.38, 0.20)
            lid = tuple(0.75 * c for c in body)
            parts = [box(0.25, 0.25, 0.0, 0.4, body)]
            if self.props["opened"]:  # the lid stands at the back, the dark inside shows
                parts += [box(0.21, 0.21, 0.4, 0.41, (0.07, 0.05, 0.04)), box(0.27, 0.025, 0.4, 0.9, lid, dy=0.245)]
            else:
                parts.append(box(0.27, 0.27, 0.4, 0.45, lid))
            return parts  # type: ignore[return-value]
        body = (0.15, 0.35, 0.85) if self.props["painted"] else (0.86, 0.80, 0.68)
        return [box(0.11, 0.11, 0.0, 0.45, body), box(0.06, 0.06, 0.45, 0.6, body)]


@dataclass
class Layout:
    """A room: its size (x, y in metres, centred on the origin), pillars and objects."""

    name: str
    size: tuple[float, float]
    pillars: list[tuple[float, float]]
    objects: list[GridObject]


def generate_layout(scene: str) -> Layout:
    """The deterministic layout of ``grid_K``: a 4-6 m room, 0-2 pillars, 4-6 objects of 3 types."""
    m = _SCENE.fullmatch(scene)
    if m is None:
        raise UnknownNameError("grid scene (--scene)", scene, grid_scene_names(5) + ["grid_K for any K"])
    rng = np.random.default_rng(int(m.group(1)) + 7919)
    w, d = (float(rng.integers(8, 13)) / 2 for _ in range(2))
    cand = [
        (x, y) for x in np.arange(-w / 2 + 0.75, w / 2 - 0.7, 0.5) for y in np.arange(-d / 2 + 0.75, d / 2 - 0.7, 0.5)
    ]
    order = rng.permutation(len(cand))
    types = ["lamp", "crate", "vase"] + [str(t) for t in rng.choice(["lamp", "crate", "vase"], int(rng.integers(1, 4)))]
    placed: list[tuple[float, float]] = []
    pillars: list[tuple[float, float]] = []
    objects: list[GridObject] = []
    n_pillars = int(rng.integers(0, 3))
    for k in order:
        x, y = (float(v) for v in cand[k])
        if any(math.hypot(x - px, y - py) < 1.25 for px, py in placed):
            continue
        placed.append((x, y))
        if len(pillars) < n_pillars:
            pillars.append((x, y))
            continue
        t = types[len(objects)]
        props = {p: bool(rng.integers(2)) for p in PROPERTIES[t]}
        objects.append(GridObject(f"{t}_{len(objects)}", t, x, y, props))
        if len(objects) == len(types):
            break
    return Layout(scene, (w, d), pillars, objects)


@dataclass
class GridFrame:
    """One rendering: RGB, depth (metres along the optical axis, 0 where nothing), instance indices."""

    rgb: np.ndarray
    depth: np.ndarray
    instance: np.ndarray
    K: np.ndarray
    cam_to_world: np.ndarray


class GridWorld:
    """The world's state and physics: the agent's pose, the objects' properties, moves and actions."""

    def __init__(self, scene: str, config: GridConfig | None = None) -> None:
        self.cfg = config or GridConfig()
        self.cfg.validate()
        self.layout = generate_layout(scene)
        self.objects = self.layout.objects
        self.initial = [dict(o.props) for o in self.objects]
        self.by_id = {o.id: i for i, o in enumerate(self.objects)}
        self.pose = np.zeros(4)  # x, y, yaw (deg), horizon (deg, down positive)
        w, d = self.layout.size
        t = 0.1
        walls = [
            ((-w / 2 - t, -d / 2 - t, 0), (w / 2 + t, -d / 2, WALL_H)),
            ((-w / 2 - t, d / 2, 0), (w / 2 + t, d / 2 + t, WALL_H)),
            ((-w / 2 - t, -d / 2, 0), (-w / 2, d / 2, WALL_H)),
            ((w / 2, -d / 2, 0), (w / 2 + t, d / 2, WALL_H)),
        ]
        pillars = [((x - 0.25, y - 0.25, 0), (x + 0.25, y + 0.25, WALL_H)) for x, y in self.layout.pillars]
        self._static = [(lo, hi, (0.80, 0.78, 0.70), False) for lo, hi in walls] + [
            (lo, hi, (0.45, 0.47, 0.52), False) for lo, hi in pillars
        ]

    # --- state ----------------------------------------------------------------------------------
    @property
    def size(self) -> tuple[float, float]:
        """The room's width and depth, metres."""
        return self.layout.size

    def set_properties(self, i: int, props: dict[str, bool]) -> None:
        """Set an object's property values directly (ground truth and tests, not the agent)."""
        o = self.objects[i]
        for k, v in props.items():
            if k not in o.props:
                raise ConfigError(f"{o.id} ({o.type}) has no property {k!r}")
            o.props[k] = bool(v)

    def reset(self, seed: int = 0) -> None:
        """The layout's initial property values, the agent on a free lattice cell drawn from ``seed``
        (:func:`~palop.sim.motion.start_pose`: never in a pocket the agent cannot leave)."""
        for o, p in zip(self.objects, self.initial):
            o.props = dict(p)
        pose = start_pose(self.layout.size, self.cfg.gridSize, self.free, seed)
        if pose is None:
            raise ConfigError(f"layout {self.layout.name!r} has no free cell for the agent")
        self.pose[:] = pose

    def free(self, x: float, y: float) -> bool:
        """True when the agent (a disc of agentRadius) fits at (x, y)."""
        r = self.cfg.agentRadius
        w, d = self.layout.size
        if abs(x) > w / 2 - r or abs(y) > d / 2 - r:
            return False
        boxes = [(px, py, 0.25) for px, py in self.layout.pillars] + [(o.x, o.y, o.half) for o in self.objects]
        for bx, by, h in boxes:
            dx, dy = max(abs(x - bx) - h, 0.0), max(abs(y - by) - h, 0.0)
            if math.hypot(dx, dy) < r:
                return False
        return True

    def distance(self, i: int) -> float:
        """Horizontal distance from the agent to the nearest side of object i."""
        o = self.objects[i]
        return max(0.0, math.hypot(o.x - self.pose[0], o.y - self.pose[1]) - o.half)

    # --- camera ---------------------------------------------------------------------------------
    def intrinsics(self) -> np.ndarray:
        """The pinhole camera matrix K for the configured size and field of view."""
        return intrinsics(self.cfg.width, self.cfg.height, self.cfg.fieldOfView)

    def cam_to_world(self) -> np.ndarray:
        """OpenCV convention: x right, y down, z forward (as the household simulator's)."""
        return camera_to_world(self.pose, self.cfg.cameraHeight)

    def _rays(self) -> np.ndarray:
        """Camera-frame ray directions (z = 1) through every pixel centre, (h, w, 3); computed once."""
        if getattr(self, "_ray_cache", None) is None:
            K, h, w = self.intrinsics(), self.cfg.height, self.cfg.width
            vs, us = np.mgrid[0:h, 0:w]
            self._ray_cache = np.stack(
                [(us + 0.5 - K[0, 2]) / K[0, 0], (vs + 0.5 - K[1, 2]) / K[1, 1], np.ones((h, w))], axis=-1
            ).astype(np.float32)
        return self._ray_cache

    def render(self) -> GridFrame:
        """Ray-cast the room (walls, floor, ceiling), then each box within its screen rectangle (z-buffer)."""
        K, T = self.intrinsics(), self.cam_to_world()
        h, w = self.cfg.height, self.cfg.width
        R, eye = T[:3, :3].astype(np.float32), T[:3, 3].astype(np.float32)
        d = self._rays() @ R.T  # world directions; the ray parameter is the depth (camera z = 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / np.where(np.abs(d) < 1e-9, 1e-9, d)
        wd, dd = self.layout.size
        room_lo = np.array([-wd / 2, -dd / 2, 0.0], np.float32)
        room_hi = np.array([wd / 2, dd / 2, WALL_H], np.float32)
        far = np.maximum((room_lo - eye) * inv, (room_hi - eye) * inv)
        axis = far.argmin(-1)
        depth = far.min(-1)
        hit = eye + d * depth[..., None]
        checker = (np.floor(hit[..., 0] * 2) + np.floor(hit[..., 1] * 2)) % 2
        rgb = np.empty((h, w, 3), np.float32)
        rgb[:] = np.array([0.80, 0.78, 0.70], np.float32) * np.array([0.8, 0.65, 1.0], np.float32)[axis][..., None]
        floor = (axis == 2) & (d[..., 2] < 0)
        rgb[floor] = np.where(checker[floor] > 0, 0.56, 0.62)[:, None]
        rgb[(axis == 2) & (d[..., 2] > 0)] = 0.9
        inst = np.full((h, w), -1, np.int32)
        boxes: list[tuple] = [(lo, hi, (0.45, 0.47, 0.52), False, -1) for lo, hi, _, _ in self._static[4:]]
        for i, o in enumerate(self.objects):
            boxes += [(lo, hi, rgb_, glow, i) for lo, hi, rgb_, glow in o.parts()]
        for lo, hi, colour, glow, owner in boxes:
            lo_, hi_ = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
            rect = self._screen_rect(lo_, hi_, K, R, eye)
            if rect is None:
                continue
            r0, r1, c0, c1 = rect
            sl = (slice(r0, r1), slice(c0, c1))
            t1, t2 = (lo_ - eye) * inv[sl], (hi_ - eye) * inv[sl]
            near = np.minimum(t1, t2)
            tn, tf = near.max(-1), np.maximum(t1, t2).min(-1)
            front = (tf >= tn) & (tn > 1e-4) & (tn < depth[sl])
            if not front.any():
                continue
            shade = 1.0 if glow else np.array([0.8, 0.65, 1.0], np.float32)[near.argmax(-1)]
            depth[sl] = np.where(front, tn, depth[sl])
            rgb[sl] = np.where(
                front[..., None],
                np.asarray(colour, np.float32) * np.asarray(shade)[..., None]
                if not glow
                else np.asarray(colour, np.float32),
                rgb[sl],
            )
            inst[sl] = np.where(front, owner, inst[sl])
        img = (np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8)
        return GridFrame(img, depth.astype(np.float32), inst, K, T)

    def _screen_rect(self, lo, hi, K, R, eye) -> tuple[int, int, int, int] | None:
        """The pixel rectangle a box covers (rows r0:r1, columns c0:c1), or None when out of view."""
        h, w = self.cfg.height, self.cfg.width
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], np.float32
        )
        pc = (corners - eye) @ R  # camera frame
        if (pc[:, 2] <= 0.01).all():
            return None
        if (pc[:, 2] <= 0.01).any():  # straddles the camera plane: test the whole frame
            return 0, h, 0, w
        u = K[0, 0] * pc[:, 0] / pc[:, 2] + K[0, 2]
        v = K[1, 1] * pc[:, 1] / pc[:, 2] + K[1, 2]
        c0, c1 = max(int(math.floor(u.min())), 0), min(int(math.ceil(u.max())) + 1, w)
        r0, r1 = max(int(math.floor(v.min())), 0), min(int(math.ceil(v.max())) + 1, h)
        if c0 >= c1 or r0 >= r1:
            return None
        return r0, r1, c0, c1

    # --- actions --------------------------------------------------------------------------------
    def act(self, action: str, frame: GridFrame | None, **kw) -> tuple[bool, str]:
        """Execute one action; returns (success, error message). Unknown names are the caller's to refuse."""
        if action in MOVES:
            return move(self.pose, action, kw, self.cfg, self.free)
        return self._object_action(action, frame, kw)

    def _object_action(self, action: str, frame: GridFrame | None, kw: dict) -> tuple[bool, str]:
        prop, value = OBJECT_ACTIONS[action]
        if "objectId" in kw:
            i = self.by_id.get(kw["objectId"])
            if i is None:
                return False, f"no object {kw['objectId']!r} in this scene"
        else:
            i = self.object_at(frame, float(kw["x"]), float(kw["y"]))
            if i is None:
                return False, f"no object at x={float(kw['x']):.2f}, y={float(kw['y']):.2f}"
        o = self.objects[i]
        if prop not in o.props:
            return False, f"{o.id} cannot do that ({o.type} has no {prop})"
        if frame is None or int((frame.instance == i).sum()) < self.cfg.minVisiblePixels:
            return False, f"{o.id} is not visible"
        if self.distance(i) > self.cfg.visibilityDistance:
            return False, f"{o.id} is too far ({self.distance(i):.2f} m > {self.cfg.visibilityDistance} m)"
        if o.props[prop] == value:
            return False, f"{o.id} is {ALREADY[(prop, value)]}"
        o.props[prop] = value
        return True, ""

    def object_at(self, frame: GridFrame | None, x: float, y: float, radius: int = 3) -> int | None:
        """The object under the screen point (x, y) in [0, 1] (or the most frequent a few pixels around)."""
        return instance_at(frame.instance if frame is not None else None, x, y, radius)

    def metadata(self, frame: GridFrame | None = None) -> list[dict]:
        """Objects' ground truth, in the household simulator's keys."""
        out = []
        for i, o in enumerate(self.objects):
            vis = (
                frame is not None
                and int((frame.instance == i).sum()) >= self.cfg.minVisiblePixels
                and self.distance(i) <= self.cfg.visibilityDistance
            )
            top = max(p[1][2] for p in o.parts())
            out.append(
                {
                    "objectId": o.id,
                    "objectType": o.type,
                    "position": [o.x, o.y, top / 2],
                    "yaw": 0.0,
                    "halfExtent": [o.half, o.half, top / 2],
                    "properties": dict(o.props),
                    "visible": bool(vis),
                    "distance": self.distance(i),
                }
            )
        return out
