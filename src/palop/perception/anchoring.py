"""Anchoring: detections to symbolic constants.

A detection matches the nearest anchor of its type in 3D within a size-dependent threshold, and
updates that anchor's running position estimate; otherwise it makes a new anchor. An anchor becomes
a constant of the planning problem after ``min_sightings`` sightings (3, as in the paper's code), so
a single false detection does not create an object.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .detector import Detection
from .geometry import backproject, order_stats

__all__ = ["Anchor", "Anchorer", "Sighting"]


@dataclass
class Anchor:
    """One object as the agent believes it: type, position, extent, sightings, whether confirmed."""

    name: str
    type: str
    position: np.ndarray
    extent: float  # a radius, metres
    sightings: int = 1
    last_seen: int = 0
    confirmed: bool = False
    box: np.ndarray = field(default_factory=lambda: np.zeros(6))  # x0, y0, z0, x1, y1, z1 of the points seen last
    union: np.ndarray = field(default_factory=lambda: np.zeros(6))  # the box around all its sightings
    merged_into: str | None = None
    looks: int = 0  # frames in which its place was in view, unoccluded and near enough to be seen
    truths: dict[int, int] = field(default_factory=dict)  # audit only: instance index -> count


@dataclass
class Sighting:
    """A detection joined to its anchor in one frame."""

    detection: Detection
    anchor: Anchor
    position: np.ndarray
    distance: float  # from the camera, metres


class Anchorer:
    """Joins detections over frames into anchors, confirms, drops and merges them."""

    def __init__(
        self,
        min_sightings: int = 3,
        base_threshold: float = 0.25,
        max_threshold: float = 1.0,
        min_hit_rate: float = 0.4,
        look_range: float = 2.5,
    ) -> None:
        self.min_sightings = min_sightings
        self.min_hit_rate, self.look_range = min_hit_rate, look_range
        self.base, self.max = base_threshold, max_threshold
        self.anchors: list[Anchor] = []
        self._count: dict[str, int] = {}
        self.merged: list[tuple[Anchor, Anchor]] = []
        self.dropped: list[Anchor] = []
        self.retired: dict[str, Anchor] = {}
        self.alias: dict[str, str] = {}  # merged anchor -> the one it joined

    def threshold(self, a: Anchor, extent: float) -> float:
        """How far a detection may lie from an anchor to join it, growing with the object's size."""
        return float(min(self.max, max(self.base, 0.1 + 1.0 * max(a.extent, extent))))

    def confirmed(self) -> list[Anchor]:
        """Anchors confirmed and not merged into another."""
        return [a for a in self.anchors if a.confirmed and a.merged_into is None]

    def by_name(self, name: str) -> Anchor:
        """The anchor of a name (following merges); one pruned or dropped is still found (its last estimate)."""
        name = self.alias.get(name, name)
        for a in self.anchors:
            if a.name == name:
                return a
        if name in self.retired:
            return self.retired[name]
        raise KeyError(f"no anchor {name!r}")

    def update(self, detections: list[Detection], obs, step: int) -> tuple[list[Sighting], list[Anchor]]:
        """Match this frame's detections; returns the sightings and the anchors confirmed just now."""
        cam = obs.cam_to_world[:3, 3]
        located = []
        for d in detections:
            pixels = int(np.count_nonzero(d.mask))
            # the pixels are searched for inside the detection's box when the box holds them all
            x0, y0, x1, y1 = (int(v) for v in d.box)
            inside = min(x0, y0) >= 0 and np.count_nonzero(d.mask[y0:y1, x0:x1]) == pixels
            window = (x0, y0, x1, y1) if inside else None
            pts = backproject(obs.depth, obs.K, obs.cam_to_world, d.mask, stride=max(1, pixels // 400), box=window)
            if len(pts) < 3:
                continue
            c, (lo, hi) = order_stats(pts, (5, 95))  # np.median and np.percentile, one sort
            _, (ext,) = order_stats(np.linalg.norm(pts[:, :2] - c[:2], axis=1), (90,))
            located.append((d, c, float(ext) + 0.02, np.concatenate([lo, hi])))
        pairs = []
        for k, (d, c, ext, box) in enumerate(located):
            for j, a in enumerate(self.anchors):
                if a.type == d.type and a.merged_into is None:
                    dist = float(np.linalg.norm(a.position - c))
                    # near enough for its size, or one inside the other's footprint (a large object seen
                    # from close by shows only a part of itself, whose centre moves with the view)
                    if (
                        dist <= self.threshold(a, ext)
                        or _inside(a.position, box, 0.05)
                        or _inside(c, a.box, 0.05)
                        or (a.sightings >= 3 and _inside(c, a.union, 0.02))
                    ):
                        pairs.append((dist, k, j))
        pairs.sort()
        used_d, used_a, match = set(), set(), {}
        for _dist, k, j in pairs:
            if k not in used_d and j not in used_a:
                used_d.add(k)
                used_a.add(j)
                match[k] = j
        sightings, new = [], []
        for k, (d, c, ext, box) in enumerate(located):
            if k in match:
                a = self.anchors[match[k]]
                w = 1.0 / (a.sightings + 1)
                a.position = (1 - w) * a.position + w * c
                a.extent = max(a.extent * 0.9 + ext * 0.1, ext * 0.5)
                a.sightings += 1
                a.last_seen = step
                a.box = box
                a.union = np.concatenate([np.minimum(a.union[:3], box[:3]), np.maximum(a.union[3:], box[3:])])
            else:
                n = self._count.get(d.type, 0)
                self._count[d.type] = n + 1
                a = Anchor(f"{d.type}_{n}", d.type, c.copy(), ext, 1, step, box=box, union=box.copy())
                self.anchors.append(a)
            if d.truth is not None:
                a.truths[d.truth] = a.truths.get(d.truth, 0) + 1
            sightings.append(Sighting(d, a, c, float(np.linalg.norm(c - cam))))
        self._count_looks(obs, {s.anchor.name for s in sightings})
        for s in sightings:
            a = s.anchor
            # confirmed after a few sightings, and only if seen in most frames that looked at its place:
            # a detector's type confusion or a false box does not come back there frame after frame
            if not a.confirmed and a.sightings >= self.min_sightings and self.hit_rate(a) >= self.min_hit_rate:
                a.confirmed = True
                new.append(a)
        self.dropped = [
            a for a in self.anchors if a.confirmed and a.looks >= 10 and self.hit_rate(a) < self.min_hit_rate / 2
        ]
        for a in self.dropped:  # once confirmed, but mostly not there when looked at again
            a.confirmed = False
        keep = []
        for a in self.anchors:
            if a.confirmed or a.looks < 10 or self.hit_rate(a) >= self.min_hit_rate / 2:
                keep.append(a)
            elif a.sightings >= self.min_sightings:  # it had a name the agent may still hold
                self.retired[a.name] = a
        self.anchors = keep
        self.merged = self._merge(sightings)
        return sightings, [a for a in new if a.merged_into is None]

    @staticmethod
    def hit_rate(a: Anchor) -> float:
        """The share of the frames looking at the anchor's place that saw it."""
        return a.sightings / max(a.looks, a.sightings, 1)

    def _count_looks(self, obs, seen: set[str]) -> None:
        """Each anchor whose centre projects into this frame, within range and not hidden behind something
        nearer (by the depth image), was looked at; those sighted count as looked at too."""
        if not self.anchors or obs.depth is None:
            return
        P = np.array([a.position for a in self.anchors])
        T = obs.cam_to_world
        pc = (P - T[:3, 3]) @ T[:3, :3]  # world -> camera (rotation is orthonormal)
        z = pc[:, 2]
        h, w = obs.depth.shape
        with np.errstate(divide="ignore", invalid="ignore"):
            u = obs.K[0, 0] * pc[:, 0] / z + obs.K[0, 2]
            v = obs.K[1, 1] * pc[:, 1] / z + obs.K[1, 2]
        ok = (z > 0.2) & (z < self.look_range) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        for k in np.nonzero(ok)[0]:
            a = self.anchors[k]
            if a.name in seen:
                a.looks += 1
                continue
            d = float(obs.depth[int(v[k]), int(u[k])])
            if d >= z[k] - max(0.15, a.extent):  # nothing in front of it
                a.looks += 1
        for a in self.anchors:
            if a.name in seen and a.looks < a.sightings:
                a.looks = a.sightings

    def _merge(self, sightings: list[Sighting]) -> list[tuple[Anchor, Anchor]]:
        """One object split into two anchors (a fridge seen with its door shut, then open): when one's
        centre lies inside the box around all the other's sightings, the younger joins the older."""
        out = []
        seen = {s.anchor.name for s in sightings}
        live = [a for a in self.anchors if a.merged_into is None]
        for a in live:
            if a.name not in seen or a.merged_into is not None:
                continue
            for b in live:
                if b is a or b.type != a.type or b.merged_into is not None:
                    continue
                if _inside(a.position, b.union, 0.02) or _inside(b.position, a.union, 0.02):
                    keep, drop = (a, b) if self.anchors.index(a) < self.anchors.index(b) else (b, a)
                    w = drop.sightings / (keep.sightings + drop.sightings)
                    keep.position = (1 - w) * keep.position + w * drop.position
                    keep.union = np.concatenate(
                        [np.minimum(keep.union[:3], drop.union[:3]), np.maximum(keep.union[3:], drop.union[3:])]
                    )
                    keep.sightings += drop.sightings
                    for k, v in drop.truths.items():
                        keep.truths[k] = keep.truths.get(k, 0) + v
                    keep.confirmed = keep.confirmed or drop.confirmed
                    drop.merged_into = keep.name
                    out.append((keep, drop))
        for keep, drop in out:
            self.alias[drop.name] = keep.name
            for src, dst in list(self.alias.items()):
                if dst == drop.name:
                    self.alias[src] = keep.name
        for s in sightings:
            if s.anchor.merged_into is not None:
                s.anchor = self.by_name(s.anchor.name)
        for keep, drop in out:
            self.retired[drop.name] = keep
        self.anchors = [a for a in self.anchors if a.merged_into is None]
        return out


def _inside(p: np.ndarray, box: np.ndarray, margin: float) -> bool:
    """Whether 3D point p lies in box (x0, y0, z0, x1, y1, z1) grown by margin."""
    return bool(np.all(p >= box[:3] - margin) and np.all(p <= box[3:] + margin))
