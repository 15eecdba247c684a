"""Ground-truth sets G[t,p], collected as the paper does: random navigation, labels from the simulator.

The agent is put at random free poses of the scene (continuous position and heading, so no frame
coincides with one of the agent's lattice poses), most of them (``aim_fraction``) looking at some
object from 0.5-2 m as a person walking about would; every few poses the property values of all
objects are drawn again, so both values of each pair appear; crops come from the ground-truth
detector and labels from the simulator's state. The result is a :class:`~palop.learn.Dataset`
(``source='gt'``), the same format as an agent's T.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import ConfigError, PalopError
from ..learn.datasets import Dataset
from ..perception import GroundTruthDetector

__all__ = ["collect_gt", "check_disjoint", "SharedFrameError"]


class SharedFrameError(PalopError):
    pass


def collect_gt(scene: str, out: Path, poses: int = 600, seed: int = 7, reshuffle: int = 5, min_pixels: int = 40,
               aim_fraction: float = 0.7,
               max_distance: float = 2.5, types: set[str] | None = None, width: int = 224, height: int = 224,
               fov: float = 90.0, progress: Callable[[int, int, int], None] | None = None, run: str = "gt") -> dict:
    """Collect G for one scene into ``out``; returns counts per (type, prop, value)."""
    from ..envs import make
    from ..sim import TYPE_PROPERTIES

    out = Path(out)
    if out.exists() and (out / "dataset.sqlite").exists():
        raise ConfigError(f"{out} already holds a dataset; choose another --out")
    rng = np.random.default_rng(seed)
    env = make("household", scene=scene, width=width, height=height, fieldOfView=fov)
    ds = Dataset.open(out)
    det = GroundTruthDetector(types, min_pixels=min_pixels)
    try:
        env.reset(seed=seed)
        sim = env.sim
        w, d = sim.spec.size
        for k in range(poses):
            if k % reshuffle == 0:
                for i, o in enumerate(sim.objects):
                    sim.set_properties(i, {p: bool(rng.random() < 0.5) for p in TYPE_PROPERTIES[o.type]})
            aim = bool(rng.random() < aim_fraction)
            tgt = sim.objects[int(rng.integers(len(sim.objects)))]
            for _ in range(200):
                if aim:  # a pose that looks at some object from 0.5-2 m, give or take 30 degrees
                    r, a = rng.uniform(0.5, 2.0), rng.uniform(0, 2 * math.pi)
                    x, y = tgt.center[0] + r * math.cos(a), tgt.center[1] + r * math.sin(a)
                else:
                    x, y = rng.uniform(-w / 2, w / 2), rng.uniform(-d / 2, d / 2)
                if sim.free(x, y):
                    break
            if aim:
                yaw = math.degrees(math.atan2(tgt.center[1] - y, tgt.center[0] - x)) + rng.uniform(-30, 30)
                hor = math.degrees(math.atan2(sim.cfg.cameraHeight - tgt.center[2], math.hypot(tgt.center[0] - x, tgt.center[1] - y)))
                hor = float(np.clip(hor + rng.uniform(-10, 10), -30, 60))
            else:
                yaw, hor = rng.uniform(0, 360), float(rng.choice([0.0, 15.0, 30.0, 45.0]))
            obs = env.step({"action": "Teleport", "position": {"x": float(x), "y": float(y)},
                            "rotation": float(yaw) % 360, "horizon": hor})
            pose = tuple(round(float(v), 4) for v in obs.pose)
            for dt in det.detect(obs):
                o = sim.objects[dt.truth]
                if sim.distance(dt.truth) > max_distance:
                    continue
                x0, y0, x1, y1 = dt.box
                mw, mh = (x1 - x0) * 0.1, (y1 - y0) * 0.1
                box = (max(int(x0 - mw), 0), max(int(y0 - mh), 0), min(int(math.ceil(x1 + mw)), width),
                       min(int(math.ceil(y1 + mh)), height))
                crop = obs.rgb[box[1]:box[3], box[0]:box[2]]
                for p in TYPE_PROPERTIES[o.type]:
                    ds.add(run=run, scene=scene, segment=0, step=k, const=o.id, type=o.type, prop=p,
                           positive=o.props[p], crop=crop, box=box, pose=pose, detector="gt", source="gt",
                           truth=o.props[p])
            if progress:
                progress(k + 1, poses, len(ds))
        return {f"{t}:{p}:{'+' if v else '-'}": n for (t, p, v), n in sorted(ds.counts().items())}
    finally:
        ds.close()
        env.close()


def check_disjoint(g: Dataset, t: Dataset) -> int:
    """Raise :class:`SharedFrameError` if a frame (the same pose in the same scene) is in both; else the number checked."""
    gp = {(s.scene, tuple(round(v, 3) for v in s.pose)) for s in g.samples()}
    shared = [s for s in t.samples() if (s.scene, tuple(round(v, 3) for v in s.pose)) in gp]
    if shared:
        s = shared[0]
        raise SharedFrameError(f"{len(shared)} training samples share a frame with the ground-truth set "
                               f"(first: {s.file} at pose {s.pose})")
    return len(gp)
