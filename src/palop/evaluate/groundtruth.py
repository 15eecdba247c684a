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
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..config.tree import G_SEED
from ..errors import ConfigError, PalopError
from ..learn.datasets import Dataset
from ..perception import GroundTruthDetector
from ..rundir import RunDir

__all__ = ["collect_gt", "gt_views", "replay_gt", "check_disjoint", "SharedFrameError"]


class SharedFrameError(PalopError):
    """A training sample shares a frame with the ground-truth set: the evaluation would not be fair."""

    pass


COMPLETE = "complete"  # the marker a ground-truth set holds once every pose was taken


def collect_gt(
    scene: str,
    out: Path,
    poses: int = 600,
    seed: int = G_SEED,
    reshuffle: int = 5,
    min_pixels: int = 40,
    aim_fraction: float = 0.7,
    max_distance: float = 2.5,
    types: set[str] | None = None,
    width: int | None = None,
    height: int | None = None,
    fov: float | None = None,
    progress: Callable[[int, int, int], None] | None = None,
    run: str = "gt",
    env: str = "household",
    settings: dict | None = None,
    design: str = "redraw",
) -> dict:
    """Collect G for one scene of environment ``env`` into ``out``; returns counts per (type, prop, value).
    ``design`` is how poses and values are drawn (:func:`gt_views`: the paper's ``redraw``, or ``natural``).

    The environment must be a :class:`~palop.envs.base.SimulatorEnv` (it sets property values and
    says which hold); ``settings`` are its own, beside the image size and field of view (unset: the
    environment's defaults, as the agent sees it).
    """
    from ..envs import make
    from ..envs.base import SimulatorEnv

    out = Path(out)
    if RunDir(out).dataset.exists():
        raise ConfigError(f"{out} already holds a dataset; choose another --out")
    if design not in DESIGNS:
        raise ConfigError(f"unknown ground-truth design {design!r}; one of {', '.join(DESIGNS)}")
    rng = np.random.default_rng(seed)  # gt_views draws everything from it: replay_gt replays it
    size = {k: v for k, v in (("width", width), ("height", height), ("fieldOfView", fov)) if v is not None}
    sim = make(env, scene=scene, **size, **(settings or {}))
    if not isinstance(sim, SimulatorEnv):
        sim.close()
        raise ConfigError(f"environment {env!r} is not a simulator: a ground-truth set needs one (--env)")
    ds = Dataset.open(out)
    det = GroundTruthDetector(types, min_pixels=min_pixels)
    try:
        sim.reset(seed=seed)
        objs = sim.ground_truth()
        for k, _, (x, y, yaw, hor) in gt_views(sim, objs, rng, poses, reshuffle, aim_fraction, design):
            obs = sim.step(
                {
                    "action": "Teleport",
                    "position": {"x": float(x), "y": float(y)},
                    "rotation": float(yaw) % 360,
                    "horizon": hor,
                }
            )
            pose = tuple(round(float(v), 4) for v in obs.pose)
            truth = sim.ground_truth()
            for dt in det.detect(obs):
                assert dt.truth is not None  # the ground-truth detector knows the instance
                o = truth[dt.truth]
                if o["distance"] > max_distance:
                    continue
                bx0, by0, bx1, by1 = dt.box
                mw, mh = (bx1 - bx0) * 0.1, (by1 - by0) * 0.1
                h, w = obs.rgb.shape[:2]
                box = (
                    max(int(bx0 - mw), 0),
                    max(int(by0 - mh), 0),
                    min(int(math.ceil(bx1 + mw)), w),
                    min(int(math.ceil(by1 + mh)), h),
                )
                crop = obs.rgb[box[1] : box[3], box[0] : box[2]]
                for p, v in o["properties"].items():
                    ds.add(
                        run=run,
                        scene=scene,
                        segment=0,
                        step=k,
                        const=o["objectId"],
                        type=o["objectType"],
                        prop=p,
                        positive=bool(v),
                        crop=crop,
                        box=box,
                        pose=pose,
                        detector="gt",
                        source="gt",
                        truth=bool(v),
                    )
            if progress:
                progress(k + 1, poses, len(ds))
        counts = {f"{t}:{p}:{'+' if v else '-'}": n for (t, p, v), n in sorted(ds.counts().items())}
        from ..safeio import atomic_write

        ds.sync()  # every crop and row on the disk before the marker says the set is complete
        atomic_write(out / COMPLETE, "")  # last: a stopped collection leaves a G that evaluation refuses
        return counts
    finally:
        ds.close()
        sim.close()


DESIGNS = ("redraw", "natural")
#: ``design = "natural"``: poses between two changes of one object's property
NATURAL_CHANGE = 25


def gt_views(
    sim, objs: list[dict], rng, poses: int, reshuffle: int = 5, aim_fraction: float = 0.7, design: str = "redraw"
):
    """G's random navigation, drawn from ``rng`` and nothing else: for each pose ``k``, (k, the new
    property values of every object when they change (set on ``sim`` at once) or None, (x, y,
    heading, horizon)). Nothing is rendered here (``sim`` answers ``bounds``, ``is_free``,
    ``camera_height`` and ``set_properties``), so :func:`replay_gt` gets the same poses and values
    without rendering.

    ``design = "redraw"`` is the paper's G: every ``reshuffle`` poses the values of every object are
    drawn again (even odds), and most poses (``aim_fraction``) look at a chosen object from 0.5-2 m.
    ``design = "natural"`` is a house in use, for a check that a method's figures do not hang on
    that design: the objects keep the values the scene starts with, save that every
    ``NATURAL_CHANGE`` poses one object, drawn at random, has one property set to its other value
    (values persist, one change at a time, each object's other properties as they were); a pose
    is a free position drawn over the whole room, looking at an object within 2.5 m of it
    (within 45 degrees) when there is one, else anywhere."""
    if design not in DESIGNS:
        raise ConfigError(f"unknown ground-truth design {design!r}; one of {', '.join(DESIGNS)}")
    if design == "natural":
        yield from _natural_views(sim, objs, rng, poses)
        return
    x0, y0, x1, y1 = sim.bounds()
    for k in range(poses):
        values = None
        if k % reshuffle == 0:
            values = {}
            for o in objs:
                values[o["objectId"]] = _draw(sim, o, rng)
                sim.set_properties(o["objectId"], values[o["objectId"]])
        aim = bool(rng.random() < aim_fraction)
        tgt = objs[int(rng.integers(len(objs)))]["position"]
        for _ in range(200):
            if aim:  # a pose that looks at some object from 0.5-2 m, give or take 30 degrees
                r, a = rng.uniform(0.5, 2.0), rng.uniform(0, 2 * math.pi)
                x, y = tgt[0] + r * math.cos(a), tgt[1] + r * math.sin(a)
            else:
                x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
            if sim.is_free(x, y):
                break
        yaw, hor = _heading(sim, rng, x, y, tgt if aim else None, 30, 10)
        yield k, values, (float(x), float(y), float(yaw), float(hor))


def _heading(sim, rng, x: float, y: float, tgt, turn: float, tilt: float) -> tuple[float, float]:
    """Heading and horizon from (x, y): towards ``tgt`` give or take ``turn`` and ``tilt`` degrees
    (the horizon within -30..60), or anywhere at one of four horizons when ``tgt`` is None."""
    if tgt is None:
        return rng.uniform(0, 360), float(rng.choice([0.0, 15.0, 30.0, 45.0]))
    yaw = math.degrees(math.atan2(tgt[1] - y, tgt[0] - x)) + rng.uniform(-turn, turn)
    hor = math.degrees(math.atan2(sim.camera_height - tgt[2], math.hypot(tgt[0] - x, tgt[1] - y)))
    return yaw, float(np.clip(hor + rng.uniform(-tilt, tilt), -30, 60))


def _natural_views(sim, objs: list[dict], rng, poses: int):
    """``design = "natural"`` of :func:`gt_views`."""
    x0, y0, x1, y1 = sim.bounds()
    can_hold = getattr(sim, "can_hold", None)
    cur = {o["objectId"]: dict(o["properties"]) for o in objs}
    changeable = [o for o in objs if o["properties"]]
    for k in range(poses):
        values = None
        if k == 0:
            values = {i: dict(v) for i, v in cur.items()}
        elif k % NATURAL_CHANGE == 0 and changeable:
            for _ in range(16):  # an object and a property whose other value the object can hold
                o = changeable[int(rng.integers(len(changeable)))]
                p = sorted(o["properties"])[int(rng.integers(len(o["properties"])))]
                new = {**cur[o["objectId"]], p: not cur[o["objectId"]][p]}
                if can_hold is None or can_hold(o["objectType"], new):
                    cur[o["objectId"]] = new
                    sim.set_properties(o["objectId"], new)
                    values = {i: dict(v) for i, v in cur.items()}
                    break
        for _ in range(200):
            x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
            if sim.is_free(x, y):
                break
        near = [o for o in objs if math.hypot(o["position"][0] - x, o["position"][1] - y) <= 2.5]
        tgt = near[int(rng.integers(len(near)))]["position"] if near else None
        yaw, hor = _heading(sim, rng, x, y, tgt, 45, 15)
        yield k, values, (float(x), float(y), float(yaw), float(hor))


def _draw(sim, o: dict, rng) -> dict[str, bool]:
    """Each property of ``o`` true or false with even odds, drawn again while the simulator says the
    object cannot hold the combination (``can_hold``; a simulator without it holds any)."""
    can_hold = getattr(sim, "can_hold", None)
    for _ in range(64):
        v = {p: bool(rng.random() < 0.5) for p in o["properties"]}
        if can_hold is None or can_hold(o["objectType"], v):
            return v
    raise ConfigError(f"{o['objectId']}: no combination of {sorted(o['properties'])} that the object can hold")


def replay_gt(
    scene: str,
    poses: int = 600,
    seed: int = G_SEED,
    reshuffle: int = 5,
    aim_fraction: float = 0.7,
    env: str = "household",
    settings: dict | None = None,
    design: str = "redraw",
) -> dict:
    """What :func:`collect_gt` with these arguments did, without rendering: ``objects`` (each object's
    metadata after the reset: id, type, position), ``values`` (per pose, every object's property
    values while it was taken) and ``poses`` (per pose, (x, y) drawn; the stored pose is the
    simulator's after the teleport). For analyses of G (what else held in a G frame)."""
    from ..envs import make

    rng = np.random.default_rng(seed)
    sim = make(env, scene=scene, **(settings or {}))
    try:
        sim.reset(seed=seed)
        objs = sim.ground_truth()
        cur = {o["objectId"]: dict(o["properties"]) for o in objs}
        values, where = [], []
        for _, new, pose in gt_views(sim, objs, rng, poses, reshuffle, aim_fraction, design):
            cur = new if new is not None else cur
            values.append(cur)
            where.append(pose[:2])
        return {"objects": objs, "values": values, "poses": where}
    finally:
        sim.close()


def check_disjoint(
    g: Dataset, t: Dataset, pos_tol: float = 0.05, yaw_tol: float = 5.0, max_fraction: float = 0.10
) -> int:
    """Training views near a ground-truth view: a T sample whose pose lies within ``pos_tol`` metres
    and ``yaw_tol`` degrees (heading and horizon) of a G frame of the same scene sees nearly what that
    frame sees. Returns how many T samples do; raises :class:`SharedFrameError` when more than
    ``max_fraction`` of them do (T was made from G's frames, or from the same poses): chance
    near-misses between a lattice-bound agent and G's continuous random poses are expected (on the
    validation scenes up to 2% of an agent's samples, several objects seen from one pose), and are
    reported (``near_ground_truth_views`` in ``evaluation.json``)."""
    import math

    cell = max(pos_tol, 1e-6)
    grid: dict[tuple, list[tuple[float, ...]]] = {}
    for s in g.samples():
        x, y = s.pose[0], s.pose[1]
        grid.setdefault((s.scene, math.floor(x / cell), math.floor(y / cell)), []).append(tuple(s.pose))

    def ang(a: float, b: float) -> float:
        return abs((a - b + 180.0) % 360.0 - 180.0)

    near = []
    ts = t.samples()
    for s in ts:
        x, y = s.pose[0], s.pose[1]
        i, j = math.floor(x / cell), math.floor(y / cell)
        hit = any(
            math.hypot(x - q[0], y - q[1]) <= pos_tol
            and ang(s.pose[2], q[2]) <= yaw_tol
            and ang(s.pose[3], q[3]) <= yaw_tol
            for di in (-1, 0, 1)
            for dj in (-1, 0, 1)
            for q in grid.get((s.scene, i + di, j + dj), ())
        )
        if hit:
            near.append(s)
    if ts and len(near) > max_fraction * len(ts):
        s = near[0]
        raise SharedFrameError(
            f"{len(near)} of {len(ts)} training samples were taken within {pos_tol} m and {yaw_tol} degrees of a "
            f"ground-truth frame (first: {s.file} at pose {s.pose}); is G made from the same frames?"
        )
    return len(near)
