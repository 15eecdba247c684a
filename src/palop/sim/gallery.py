"""Pictures of the simulator: one scene's view, and a gallery of every pair's two values."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .catalog import ACTIONS, ROOM_KINDS, TYPE_PROPERTIES
from .house import HouseSim, SimConfig, view_pose
from .scene import generate_scene, scene_names, scene_split

__all__ = ["overview_pose", "render_scene", "pair_views", "gallery"]


def overview_pose(sim: HouseSim) -> tuple[float, float, float, float]:
    """A free pose near a corner looking across the room (the widest view)."""
    w, d = sim.spec.size
    best = None
    for sx in (-1, 1):
        for sy in (-1, 1):
            for m in (0.4, 0.6, 0.8, 1.0):
                x, y = sx * (w / 2 - m), sy * (d / 2 - m)
                if sim.free(x, y):
                    yaw = math.degrees(math.atan2(-y, -x)) % 360
                    if best is None:
                        best = (x, y, yaw, 30.0)
                    break
    return best or (0.0, 0.0, 0.0, 30.0)


def render_scene(
    scene: str,
    out: Path,
    width: int = 640,
    height: int = 480,
    seed: int = 0,
    fov: float = 90.0,
    pose: tuple[float, float, float, float] | None = None,
) -> Path:
    """Render one view of a scene to a PNG."""
    from PIL import Image

    sim = HouseSim(
        scene,
        SimConfig(
            width=width, height=height, fieldOfView=fov, renderDepthImage=False, renderInstanceSegmentation=False
        ),
    )
    try:
        sim.reset(seed)
        sim.pose[:] = pose or overview_pose(sim)
        Image.fromarray(sim.render().rgb).save(out)
    finally:
        sim.close()
    return out


def _crop(rgb: np.ndarray, mask: np.ndarray, size: int, margin: float = 0.35) -> np.ndarray:
    from PIL import Image

    ys, xs = np.nonzero(mask)
    y0, y1, x0, x1 = ys.min(), ys.max(), xs.min(), xs.max()
    s = max(y1 - y0, x1 - x0) * (1 + 2 * margin) + 8
    cy, cx = (y0 + y1) / 2, (x0 + x1) / 2
    h, w = mask.shape
    b = [int(max(cx - s / 2, 0)), int(max(cy - s / 2, 0)), int(min(cx + s / 2, w)), int(min(cy + s / 2, h))]
    return np.asarray(
        Image.fromarray(rgb).crop((b[0], b[1], b[2], b[3])).resize((size, size), Image.Resampling.BILINEAR)
    )


def pair_views(tile: int = 112, res: int = 320, progress=None) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """For each of the 38 pairs, crops of one test-scene object with the property false and true."""
    need = {(t, p) for t, ps in TYPE_PROPERTIES.items() for p in ps}
    out: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}
    for name in scene_names():
        if not need:
            break
        if scene_split(name) != "test" or not {o.type for o in generate_scene(name).objects} & {t for t, _ in need}:
            continue
        sim = HouseSim(name, SimConfig(width=res, height=res))
        try:
            sim.reset(0)
            for i, o in enumerate(sim.objects):
                for prop in TYPE_PROPERTIES[o.type]:
                    if (o.type, prop) not in need:
                        continue
                    pose = view_pose(sim, i)
                    if pose is None:
                        continue
                    sim.pose[:] = pose
                    frames: dict = {}
                    for value in (o.props[prop], not o.props[prop]):
                        f = sim.render()
                        frames[value] = f
                        sim.act(ACTIONS[prop][0 if not value else 1], f, objectId=o.id)
                    mask = frames[False].instance == i
                    out[(o.type, prop)] = (_crop(frames[False].rgb, mask, tile), _crop(frames[True].rgb, mask, tile))
                    need.discard((o.type, prop))
                    if progress:
                        progress(o.type, prop)
        finally:
            sim.close()
    return out


def gallery(out: Path, tile: int = 112, progress=None) -> Path:
    """One image: a view of a test scene of each room kind, then every pair as (false | true)."""
    from PIL import Image, ImageDraw

    views = []
    for kind in ROOM_KINDS:
        name = next(n for n in scene_names() if n.startswith(kind) and scene_split(n) == "test")
        tmp = out.with_suffix(f".{kind}.png")
        render_scene(name, tmp, width=4 * tile, height=3 * tile)
        views.append((name, Image.open(tmp).copy()))
        tmp.unlink()
    pairs = pair_views(tile, progress=progress)
    per_row = 4
    label_h = 16
    rows = math.ceil(len(pairs) / per_row)
    W = per_row * (2 * tile + 8)
    H = 3 * tile + label_h + rows * (tile + label_h)
    img = Image.new("RGB", (W, H), (255, 255, 255))
    dr = ImageDraw.Draw(img)
    for k, (name, v) in enumerate(views):
        v = v.resize((W // 4, W // 4 * 3 // 4))
        img.paste(v, (k * (W // 4), 0))
        dr.text((k * (W // 4) + 4, 2), name, fill=(255, 255, 255))
    y0 = W // 4 * 3 // 4 + 4
    img = img.crop((0, 0, W, y0 + rows * (tile + label_h)))
    dr = ImageDraw.Draw(img)
    for k, ((t, p), (no, yes)) in enumerate(sorted(pairs.items())):
        r, c = divmod(k, per_row)
        x, y = c * (2 * tile + 8), y0 + r * (tile + label_h)
        dr.text((x + 2, y + 1), f"{t} {p}: no | yes", fill=(0, 0, 0))
        img.paste(Image.fromarray(no), (x, y + label_h))
        img.paste(Image.fromarray(yes), (x + tile, y + label_h))
    img.save(out)
    return out
