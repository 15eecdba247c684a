"""Procedural houses: 120 seeded scenes of four room kinds, split 80 / 20 / 20.

A scene is data (:class:`SceneSpec`): room size, walls and door, furniture boxes, and placed
objects with their initial property values. :mod:`palop.sim.house` turns it into a MuJoCo model.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError, UnknownNameError
from .catalog import PLACEMENT, ROOM_KINDS, ROOM_TYPES, TYPE_PROPERTIES
from .models import ObjectModel, build_object

__all__ = [
    "SceneSpec",
    "PlacedObject",
    "Furniture",
    "scene_names",
    "heldout_names",
    "scene_split",
    "generate_scene",
    "SPLITS",
]

SPLITS = ("train", "val", "test", "heldout")
WALL_H, WALL_T = 2.5, 0.1


@dataclass
class Furniture:
    """A box of furniture: name, centre, half extents, colour."""

    name: str
    center: tuple[float, float, float]
    half: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    surface: bool = False  # objects may stand on it


@dataclass
class PlacedObject:
    """An object placed in a scene: id, type, pose, model, initial property values."""

    id: str
    type: str
    pos: tuple[float, float, float]
    yaw: float
    model: ObjectModel
    props: dict[str, bool] = field(default_factory=dict)


@dataclass
class SceneSpec:
    """A generated scene: room size, colours, light, door, furniture, objects."""

    name: str
    kind: str
    seed: int
    split: str
    size: tuple[float, float]
    wall_rgba: tuple[float, float, float, float]
    floor_rgba: tuple[float, float, float, float]
    light: tuple[float, float, float]
    door: tuple[float, float, float]  # x, y, yaw of the door on its wall
    furniture: list[Furniture] = field(default_factory=list)
    objects: list[PlacedObject] = field(default_factory=list)


MAX_INDEX = 99_999  # scenes KIND_30 ... KIND_99999 are the held-out layouts no development has seen


def scene_names() -> list[str]:
    """The 120 scene names of the paper's split, 30 a room kind (indices 0-29)."""
    return [f"{k}_{i:02d}" for k in ROOM_KINDS for i in range(30)]


def heldout_names(per_kind: int = 5, start: int = 30) -> list[str]:
    """Held-out scenes: ``per_kind`` layouts a room kind from index ``start`` (>= 30) on, each generated
    anew from its name like the 120, never used to develop palop."""
    if start < 30 or per_kind < 0 or start + per_kind - 1 > MAX_INDEX:
        raise ConfigError(f"held-out scenes have indices 30..{MAX_INDEX}")
    return [f"{k}_{i:02d}" for k in ROOM_KINDS for i in range(start, start + per_kind)]


def scene_split(name: str) -> str:
    """20 train, 5 validation and 5 test scenes a kind (80 / 20 / 20, test even over the kinds); any
    index from 30 up is a held-out layout (``heldout``)."""
    kind, idx = _parse(name)
    return "train" if idx < 20 else ("val" if idx < 25 else ("test" if idx < 30 else "heldout"))


def _parse(name: str) -> tuple[str, int]:
    try:
        kind, num = name.rsplit("_", 1)
        idx = int(num)
        if kind in ROOM_KINDS and 0 <= idx <= MAX_INDEX and num == f"{idx:02d}":
            return kind, idx
    except ValueError:
        pass
    raise UnknownNameError("scene", name, scene_names()[::30] + ["... (palop sim scenes)", "KIND_30 and up: held out"])


def _rgb(rng, lo=0.3, hi=0.95):
    c = rng.uniform(lo, hi, 3)
    return (float(c[0]), float(c[1]), float(c[2]), 1.0)


class _Layout:
    """Footprints taken on the floor and on surfaces, for rejection sampling."""

    def __init__(self, w: float, d: float) -> None:
        self.w, self.d = w, d
        self.rects: list[tuple[float, float, float, float]] = []

    def free(self, x0, y0, x1, y1, margin=0.05) -> bool:
        if x0 < -self.w / 2 + 0.02 or x1 > self.w / 2 - 0.02 or y0 < -self.d / 2 + 0.02 or y1 > self.d / 2 - 0.02:
            return False
        return all(
            x1 + margin <= a or x0 - margin >= c or y1 + margin <= b or y0 - margin >= e for a, b, c, e in self.rects
        )

    def take(self, x0, y0, x1, y1) -> None:
        self.rects.append((x0, y0, x1, y1))


def _wall_pose(rng, w, d, depth, width, side=None):
    """A pose with the back against a wall, facing into the room: (x, y, yaw, footprint)."""
    side = side if side is not None else int(rng.integers(4))
    gap = 0.03
    w, d = w - 2 * gap, d - 2 * gap
    if side in (0, 1):  # walls at y = -d/2 (facing +y) and y = +d/2 (facing -y)
        x = rng.uniform(-w / 2 + width + 0.1, w / 2 - width - 0.1)
        y = (-d / 2 + depth) if side == 0 else (d / 2 - depth)
        yaw = 90.0 if side == 0 else -90.0
        fp = (x - width, y - depth, x + width, y + depth)
    else:  # walls at x = -w/2 (facing +x) and x = +w/2 (facing -x)
        y = rng.uniform(-d / 2 + width + 0.1, d / 2 - width - 0.1)
        x = (-w / 2 + depth) if side == 2 else (w / 2 - depth)
        yaw = 0.0 if side == 2 else 180.0
        fp = (x - depth, y - width, x + depth, y + width)
    return x, y, yaw, fp


def _furniture(kind: str, rng, w: float, d: float, lay: _Layout) -> list[Furniture]:
    out: list[Furniture] = []

    def against_wall(name, depth, width, height, rgba, surface=True, side=None, tries=50):
        for _ in range(tries):
            x, y, yaw, fp = _wall_pose(rng, w, d, depth, width, side)
            if lay.free(*fp):
                lay.take(*fp)
                hx, hy = (fp[2] - fp[0]) / 2, (fp[3] - fp[1]) / 2
                out.append(Furniture(name, (x, y, height / 2), (hx, hy, height / 2), rgba, surface))
                return

    def island(name, hx, hy, height, rgba, tries=50):
        for _ in range(tries):
            x, y = rng.uniform(-w / 2 + 1.0, w / 2 - 1.0), rng.uniform(-d / 2 + 1.0, d / 2 - 1.0)
            fp = (x - hx, y - hy, x + hx, y + hy)
            if lay.free(*fp, margin=0.6):
                lay.take(*fp)
                out.append(Furniture(name, (x, y, height / 2), (hx, hy, height / 2), rgba, True))
                return

    wood = _rgb(rng, 0.35, 0.7)
    if kind == "kitchen":
        against_wall("counter_a", 0.3, 1.0, 0.9, _rgb(rng, 0.6, 0.95), side=0)
        against_wall("counter_b", 0.3, 0.8, 0.9, _rgb(rng, 0.6, 0.95), side=2)
        island("table", 0.45, 0.35, 0.75, wood)
    elif kind == "livingroom":
        against_wall("tv_stand", 0.25, 0.6, 0.5, wood, side=1)
        against_wall("sofa", 0.4, 0.9, 0.45, _rgb(rng, 0.2, 0.7), surface=False, side=0)
        island("coffee_table", 0.4, 0.25, 0.42, wood)
        against_wall("side_table", 0.22, 0.25, 0.6, wood)
    elif kind == "bedroom":
        against_wall("desk", 0.3, 0.6, 0.75, wood, side=2)
        against_wall("nightstand", 0.22, 0.22, 0.55, wood)
        against_wall("dresser", 0.25, 0.5, 0.8, wood)
    else:
        against_wall("vanity", 0.28, 0.5, 0.85, _rgb(rng, 0.7, 0.95), side=0)
        against_wall("shelf", 0.2, 0.3, 0.9, wood)
        against_wall("bathtub", 0.4, 0.8, 0.5, (0.93, 0.93, 0.95, 1.0), surface=False, side=1)
    return out


def generate_scene(name: str) -> SceneSpec:
    """The deterministic scene of a name (its kind and index give the seed)."""
    kind, idx = _parse(name)
    seed = zlib.crc32(name.encode())
    rng = np.random.default_rng(seed)
    w, d = float(rng.uniform(4.0, 5.5)), float(rng.uniform(4.0, 5.5))
    spec = SceneSpec(
        name,
        kind,
        seed,
        scene_split(name),
        (w, d),
        _rgb(rng, 0.6, 0.95),
        _rgb(rng, 0.35, 0.8),
        (float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5)), float(rng.uniform(0.55, 0.9))),
        (0.0, 0.0, 0.0),
    )
    lay = _Layout(w, d)
    # a door on one wall (to the rest of the house), with its swing area kept free
    dx = float(rng.uniform(-w / 2 + 0.8, w / 2 - 0.8))
    spec.door = (dx, d / 2, 0.0) if rng.random() < 0.5 else (dx, -d / 2, 0.0)
    dy = spec.door[1]
    lay.take(dx - 0.5, dy - 0.9 if dy > 0 else dy, dx + 0.5, dy if dy > 0 else dy + 0.9)
    spec.furniture = _furniture(kind, rng, w, d, lay)
    required, optional = ROOM_TYPES[kind]
    types = list(required) + [t for t in optional if rng.random() < 0.5]
    # a few second instances so that some types have several objects
    types += [t for t in required if PLACEMENT[t] == "surface" and rng.random() < 0.3]
    surfaces = [f for f in spec.furniture if f.surface]
    surf_layouts = {f.name: _Layout(2 * f.half[0], 2 * f.half[1]) for f in surfaces}
    counts: dict[str, int] = {}
    for t in types:
        k = counts.get(t, 0)
        counts[t] = k + 1
        oid = f"{t}_{k}"
        model = build_object(oid, t, rng)
        placed = _place(t, model, rng, w, d, lay, surfaces, surf_layouts, spec)
        if placed is None:
            continue
        pos, yaw = placed
        props = {p: bool(rng.random() < 0.5) for p in TYPE_PROPERTIES[t]}
        spec.objects.append(PlacedObject(oid, t, pos, yaw, model, props))
    return spec


def _place(t, model, rng, w, d, lay, surfaces, surf_layouts, spec):
    hx, hy, hz = model.half_extent
    where = PLACEMENT[t]
    for _ in range(60):
        if where == "wall":
            x, y, yaw, fp = _wall_pose(rng, w, d, hx + 0.01, hy)
            if lay.free(*fp):
                lay.take(*fp)
                return (float(x), float(y), 0.0), float(yaw)
        elif where == "floor":
            x, y = rng.uniform(-w / 2 + 0.4, w / 2 - 0.4), rng.uniform(-d / 2 + 0.4, d / 2 - 0.4)
            r = max(hx, hy)
            fp = (x - r, y - r, x + r, y + r)
            if lay.free(*fp, margin=0.35):
                lay.take(*fp)
                return (float(x), float(y), 0.0), float(np.degrees(np.arctan2(-y, -x)))
        elif where == "wallmount":
            height = {"mirror": 1.4, "showerhead": 1.9, "showercurtain": 1.95}.get(t, 1.5)
            x, y, yaw, fp = _wall_pose(rng, w, d, 0.05, hy)
            # wall-mounted things keep a small footprint (nothing stands right under a showerhead)
            if t == "mirror" or lay.free(*fp, margin=0.0):
                if t != "mirror":
                    lay.take(*fp)
                return (float(x), float(y), height), float(yaw)
        else:
            if not surfaces:
                return None
            pool = [f for f in surfaces if f.name in ("tv_stand", "dresser", "desk")] if t == "television" else surfaces
            f = (pool or surfaces)[int(rng.integers(len(pool or surfaces)))]
            sl = surf_layouts[f.name]
            # face the room: the yaw from the furniture towards the room's centre, in steps of 90
            yaw = round(float(np.degrees(np.arctan2(-f.center[1], -f.center[0]))) / 90) * 90.0
            ex, ey = (hx, hy) if int(yaw) % 180 == 0 else (hy, hx)
            if 2 * ex > sl.w - 0.02 or 2 * ey > sl.d - 0.02:
                continue
            lx = rng.uniform(-sl.w / 2 + ex + 0.01, sl.w / 2 - ex - 0.01)
            ly = rng.uniform(-sl.d / 2 + ey + 0.01, sl.d / 2 - ey - 0.01)
            if sl.free(lx - ex, ly - ey, lx + ex, ly + ey, margin=0.03):
                sl.take(lx - ex, ly - ey, lx + ex, ly + ey)
                return (float(f.center[0] + lx), float(f.center[1] + ly), float(2 * f.half[2])), yaw
    return None
