"""The embedded household simulator: a scene in MuJoCo, an agent like AI2-THOR's, offscreen rendering.

Settings take AI2-THOR's Controller names where one exists (``visibilityDistance``, ``gridSize``,
``rotateStepDegrees``, ``width``, ``height``, ``fieldOfView``, ``renderDepthImage``,
``renderInstanceSegmentation``), and so do the actions. MuJoCo is used for its renderer and its
kinematics (joints move doors and lids); no dynamics are stepped, so everything is deterministic.
"""

from __future__ import annotations

import math
import os
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError, MissingDependencyError
from .catalog import ACTIONS, TYPE_PROPERTIES
from .gl import import_mujoco
from .motion import MOVES, WorldSettings, camera_to_world, instance_at, intrinsics, move, start_pose
from .render import Offscreen
from .scene import WALL_H, WALL_T, SceneSpec, generate_scene

__all__ = ["SimConfig", "HouseSim", "Frame", "OBJECT_ACTIONS", "NAV_ACTIONS"]

OBJECT_ACTIONS = {a: (prop, i == 0) for prop, pair in ACTIONS.items() for i, a in enumerate(pair)}
NAV_ACTIONS = MOVES
#: frames a HouseSim keeps to answer a repeated view without rendering (about 0.55 MB each at 224 px)
FRAME_MEMO = 64
ALREADY = {
    ("is_open", True): "already open",
    ("is_open", False): "already closed",
    ("toggled", True): "already on",
    ("toggled", False): "already off",
    ("dirty", True): "already dirty",
    ("dirty", False): "already clean",
    ("filled", True): "already filled",
    ("filled", False): "already empty",
}


@dataclass
class SimConfig(WorldSettings):
    """Simulator settings (AI2-THOR's names): the shared ones and what the renderer draws."""

    renderDepthImage: bool = True
    renderInstanceSegmentation: bool = True
    shadows: bool = False  # shadow maps cost about 4x on a CPU renderer; off unless asked for


@dataclass
class Frame:
    """One rendering: RGB, depth, instance indices, intrinsics, camera pose."""

    rgb: np.ndarray
    depth: np.ndarray | None
    instance: np.ndarray | None  # object index a pixel, -1 for none
    K: np.ndarray
    cam_to_world: np.ndarray


@dataclass
class _Obj:
    id: str
    type: str
    props: dict[str, bool]
    center: np.ndarray
    half: np.ndarray
    yaw: float
    geoms: list[int] = field(default_factory=list)
    visuals: list[tuple[int, str, np.ndarray, np.ndarray]] = field(default_factory=list)
    joints: list[tuple[int, str, float, float]] = field(default_factory=list)
    lights: list[tuple[int, str]] = field(default_factory=list)


def _f(v) -> str:
    return " ".join(f"{x:.4g}" for x in v)


def scene_xml(spec: SceneSpec, cfg: SimConfig) -> str:
    """The MJCF text of a scene: room, walls, door, furniture, objects, lights."""
    w, d = spec.size
    wr, fr = _f(spec.wall_rgba), _f(spec.floor_rgba)
    L = spec.light
    parts = [
        '<mujoco model="palop-house">',
        f'<visual><global offwidth="{max(cfg.width, 640)}" offheight="{max(cfg.height, 480)}" fovy="{cfg.fieldOfView}"/>'
        f'<quality shadowsize="{2048 if cfg.shadows else 0}" offsamples="0"/><headlight ambient="0.35 0.35 0.35" diffuse="0.25 0.25 0.25" specular="0 0 0"/>'
        '<map znear="0.02" zfar="30"/></visual>',
        "<worldbody>",
        f'<light name="ceiling" pos="{L[0]:.3g} {L[1]:.3g} {WALL_H - 0.05}" dir="0 0 -1" diffuse="{L[2]:.3g} {L[2]:.3g} {L[2] * 0.95:.3g}" castshadow="{str(cfg.shadows).lower()}" directional="false" attenuation="1 0 0"/>',
        f'<geom name="floor" type="plane" size="{w / 2:.3g} {d / 2:.3g} 0.1" rgba="{fr}"/>',
        f'<geom name="ceilinggeom" type="box" size="{w / 2:.3g} {d / 2:.3g} 0.02" pos="0 0 {WALL_H + 0.02}" rgba="0.95 0.95 0.95 1"/>',
        f'<geom name="wall_n" type="box" size="{w / 2 + WALL_T:.3g} {WALL_T:.3g} {WALL_H / 2}" pos="0 {d / 2 + WALL_T:.4g} {WALL_H / 2}" rgba="{wr}"/>',
        f'<geom name="wall_s" type="box" size="{w / 2 + WALL_T:.3g} {WALL_T:.3g} {WALL_H / 2}" pos="0 {-d / 2 - WALL_T:.4g} {WALL_H / 2}" rgba="{wr}"/>',
        f'<geom name="wall_e" type="box" size="{WALL_T:.3g} {d / 2:.3g} {WALL_H / 2}" pos="{w / 2 + WALL_T:.4g} 0 {WALL_H / 2}" rgba="{wr}"/>',
        f'<geom name="wall_w" type="box" size="{WALL_T:.3g} {d / 2:.3g} {WALL_H / 2}" pos="{-w / 2 - WALL_T:.4g} 0 {WALL_H / 2}" rgba="{wr}"/>',
    ]
    dx, dy, _ = spec.door
    sgn = 1 if dy > 0 else -1
    parts.append(
        f'<geom name="door" type="box" size="0.45 0.03 1.0" pos="{dx:.4g} {dy - sgn * 0.03:.4g} 1.0" rgba="0.45 0.3 0.18 1"/>'
    )
    parts.append(
        f'<geom name="door_knob" type="sphere" size="0.03" pos="{dx + 0.35:.4g} {dy - sgn * 0.08:.4g} 1.0" rgba="0.8 0.7 0.3 1"/>'
    )
    for f in spec.furniture:
        parts.append(
            f'<geom name="furn_{f.name}" type="box" size="{_f(f.half)}" pos="{_f(f.center)}" rgba="{_f(f.rgba)}"/>'
        )
    for o in spec.objects:
        parts.append(f'<body name="{o.id}" pos="{_f(o.pos)}" euler="0 0 {o.yaw:.4g}">{o.model.xml}</body>')
    parts.append("</worldbody></mujoco>")
    return "\n".join(parts)


class HouseSim:
    """One scene, one agent. ``step`` never raises for a failed action; it reports it."""

    def __init__(self, scene: str | SceneSpec, config: SimConfig | None = None) -> None:
        mujoco = import_mujoco()
        self.mj = mujoco
        self.cfg = config or SimConfig()
        self.cfg.validate()
        self.spec = generate_scene(scene) if isinstance(scene, str) else scene
        self.model = mujoco.MjModel.from_xml_string(scene_xml(self.spec, self.cfg))
        self.data = mujoco.MjData(self.model)
        self._index_objects()
        self._occupancy()
        try:
            self.renderer = Offscreen(mujoco, self.model, self.cfg.width, self.cfg.height)
        except Exception as e:  # noqa: BLE001 - MuJoCo raises FatalError or RuntimeError
            raise MissingDependencyError(
                f"offscreen rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: {e}; "
                "try MUJOCO_GL=osmesa (apt install libosmesa6) or run scripts/setup-system.sh"
            ) from e
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.geom_obj = np.full(self.model.ngeom + 1, -1, dtype=np.int32)
        for i, o in enumerate(self.objects):
            self.geom_obj[o.geoms] = i
        self.pose = np.zeros(4)  # x, y, yaw (deg), horizon (deg, down positive)
        self._frames: OrderedDict[bytes, tuple] = OrderedDict()  # the latest frames, by _visual_key
        self.frame_hits = 0
        self.initial_props = [dict(o.props) for o in self.objects]
        self._apply_all()

    # --- set-up ------------------------------------------------------------------------------
    def _index_objects(self) -> None:
        m, mj = self.model, self.mj
        self.objects: list[_Obj] = []
        for o in self.spec.objects:
            half = np.array(o.model.half_extent)
            ob = _Obj(o.id, o.type, dict(o.props), np.array(o.pos) + np.array([0, 0, half[2]]), half, o.yaw)
            prefix = o.id + "_"
            for g in range(m.ngeom):
                name = mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, g) or ""
                if name.startswith(prefix):
                    ob.geoms.append(g)
            for v in o.model.visuals:
                g = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, v.geom)
                ob.visuals.append((g, v.prop, np.array(v.when_true), np.array(v.when_false)))
            for j in o.model.joints:
                jid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, j.joint)
                ob.joints.append((int(m.jnt_qposadr[jid]), j.prop, j.when_true, j.when_false))
            for ln, prop in o.model.lights:
                ob.lights.append((mj.mj_name2id(m, mj.mjtObj.mjOBJ_LIGHT, ln), prop))
            self.objects.append(ob)
        self.by_id = {o.id: i for i, o in enumerate(self.objects)}

    def _occupancy(self, res: float = 0.05) -> None:
        w, d = self.spec.size
        self.res = res
        nx, ny = int(math.ceil(w / res)), int(math.ceil(d / res))
        occ = np.zeros((nx, ny), dtype=bool)

        def mark(x0, y0, x1, y1):
            i0, j0 = max(int((x0 + w / 2) / res), 0), max(int((y0 + d / 2) / res), 0)
            i1, j1 = min(int(math.ceil((x1 + w / 2) / res)), nx), min(int(math.ceil((y1 + d / 2) / res)), ny)
            occ[i0:i1, j0:j1] = True

        for f in self.spec.furniture:
            mark(f.center[0] - f.half[0], f.center[1] - f.half[1], f.center[0] + f.half[0], f.center[1] + f.half[1])
        for o in self.objects:
            if o.center[2] - o.half[2] < 0.05:  # stands on the floor
                r = float(max(o.half[0], o.half[1]))
                mark(o.center[0] - r, o.center[1] - r, o.center[0] + r, o.center[1] + r)
        self.occ = occ

    @property
    def size(self) -> tuple[float, float]:
        """The room's width and depth, metres."""
        return self.spec.size

    def free(self, x: float, y: float) -> bool:
        """Whether the agent (a disc) fits at (x, y). The disc is shrunk by a micrometre, so a
        position that float rounding puts a hair to either side of a cell's edge gets one answer
        (a move to the same place, by MoveAhead or by MoveLeft, is not refused one way only)."""
        w, d = self.spec.size
        r = self.cfg.agentRadius - 1e-6
        if abs(x) > w / 2 - r or abs(y) > d / 2 - r:
            return False
        i0, i1 = int((x - r + w / 2) / self.res), int((x + r + w / 2) / self.res) + 1
        j0, j1 = int((y - r + d / 2) / self.res), int((y + r + d / 2) / self.res) + 1
        return not self.occ[max(i0, 0) : i1, max(j0, 0) : j1].any()

    # --- state --------------------------------------------------------------------------------
    def _apply(self, o: _Obj) -> None:
        m, dq = self.model, self.data.qpos
        for g, prop, yes, no in o.visuals:
            m.geom_rgba[g] = yes if o.props.get(prop) else no  # type: ignore[assignment]
        for adr, prop, q_yes, q_no in o.joints:
            dq[adr] = q_yes if o.props.get(prop) else q_no
        for lid, prop in o.lights:
            m.light_active[lid] = 1 if o.props.get(prop) else 0

    def _apply_all(self) -> None:
        for o in self.objects:
            self._apply(o)
        self.mj.mj_forward(self.model, self.data)

    def reset(self, seed: int = 0) -> None:
        """Initial property values of the scene, the agent on a free cell drawn from ``seed``
        (:func:`~palop.sim.motion.start_pose`: never in a pocket the agent cannot leave)."""
        for o, p in zip(self.objects, self.initial_props):
            o.props = dict(p)
        self._apply_all()
        pose = start_pose(self.spec.size, self.cfg.gridSize, self.free, seed)
        if pose is None:
            raise ConfigError(f"scene {self.spec.name!r} has no free cell for the agent")
        self.pose[:] = pose

    # --- camera -------------------------------------------------------------------------------
    def _camera(self) -> tuple[np.ndarray, np.ndarray]:
        x, y, yaw, hor = self.pose
        eye = np.array([x, y, self.cfg.cameraHeight])
        yr, pr = math.radians(yaw), math.radians(-hor)
        fwd = np.array([math.cos(pr) * math.cos(yr), math.cos(pr) * math.sin(yr), math.sin(pr)])
        return eye, fwd

    def _visual_key(self) -> bytes:
        """A digest of everything a frame's pixels depend on that can change in a scene: the agent's
        pose, the colours and lights property values set, the joints and the bodies' placements."""
        import hashlib

        m, d = self.model, self.data
        h = hashlib.blake2b(digest_size=16)
        for a in (self.pose, m.geom_rgba, m.light_active, d.qpos, d.geom_xpos, d.geom_xmat):
            h.update(np.ascontiguousarray(a).data)
        h.update(bytes([bool(self.cfg.renderDepthImage), bool(self.cfg.renderInstanceSegmentation)]))
        return h.digest()

    def render(self) -> Frame:
        """The agent's view now. A view rendered lately is not rendered again: an agent comes back to a
        pose it left with the scene unchanged (a third of an episode's frames), and the same state gives
        the same pixels (copies of the kept frame, keyed by :meth:`_visual_key`)."""
        key = self._visual_key() if FRAME_MEMO > 0 else b""
        hit = self._frames.get(key) if key else None
        if hit is not None:
            self._frames.move_to_end(key)
            self.frame_hits += 1
            rgb, depth, inst = hit
            return Frame(
                rgb.copy(),
                None if depth is None else depth.copy(),
                None if inst is None else inst.copy(),
                self.intrinsics(),
                self.cam_to_world(),
            )
        frame = self._render()
        if key:
            self._frames[key] = (
                frame.rgb.copy(),
                None if frame.depth is None else frame.depth.copy(),
                None if frame.instance is None else frame.instance.copy(),
            )
            while len(self._frames) > FRAME_MEMO:
                self._frames.popitem(last=False)
        return frame

    def _render(self) -> Frame:
        eye, fwd = self._camera()
        dist = 1.0
        self.cam.lookat[:] = eye + fwd * dist
        self.cam.distance = dist
        self.cam.azimuth = self.pose[2]
        self.cam.elevation = -self.pose[3]
        rgb, depth, geom = self.renderer.render(
            self.data, self.cam, self.cfg.renderDepthImage, self.cfg.renderInstanceSegmentation
        )
        inst = None if geom is None else self.geom_obj[geom]  # geom -1 indexes the trailing -1
        return Frame(rgb, depth, inst, self.intrinsics(), self.cam_to_world())

    def intrinsics(self) -> np.ndarray:
        """The pinhole camera matrix K for the configured size and field of view."""
        return intrinsics(self.cfg.width, self.cfg.height, self.cfg.fieldOfView)

    def cam_to_world(self) -> np.ndarray:
        """OpenCV convention: x right, y down, z forward."""
        return camera_to_world(self.pose, self.cfg.cameraHeight)

    # --- actions ------------------------------------------------------------------------------
    def visible_objects(self, frame: Frame) -> dict[int, int]:
        """Object index -> pixel count, for objects in view within visibilityDistance."""
        assert frame.instance is not None
        idx, counts = np.unique(frame.instance[frame.instance >= 0], return_counts=True)
        out = {}
        for i, c in zip(idx.tolist(), counts.tolist()):
            if c >= self.cfg.minVisiblePixels and self.distance(i) <= self.cfg.visibilityDistance:
                out[i] = c
        return out

    def distance(self, i: int) -> float:
        """Horizontal distance from the agent to the nearest point of object i's box."""
        o = self.objects[i]
        r = float(min(o.half[0], o.half[1]))
        return max(0.0, float(np.hypot(o.center[0] - self.pose[0], o.center[1] - self.pose[1])) - r)

    def in_view(self, i: int, frame: Frame) -> bool:
        """True when object i has at least minVisiblePixels in the frame."""
        assert frame.instance is not None
        return int((frame.instance == i).sum()) >= self.cfg.minVisiblePixels

    def act(self, action: str, frame: Frame | None, **kw) -> tuple[bool, str]:
        """Execute one action; returns (success, error message)."""
        if action in MOVES:
            return move(self.pose, action, kw, self.cfg, self.free)
        cfg = self.cfg
        prop, value = OBJECT_ACTIONS[action]
        if "objectId" in kw:
            oid = kw["objectId"]
            i = self.by_id.get(oid)
            if i is None:
                return False, f"no object {oid!r} in this scene"
        else:  # AI2-THOR's screen coordinates: the object under (x, y), each in [0, 1] from the top left
            i = self.object_at(frame, float(kw["x"]), float(kw["y"]))
            if i is None:
                return False, f"no object at x={float(kw['x']):.2f}, y={float(kw['y']):.2f}"
            oid = self.objects[i].id
        o = self.objects[i]
        if prop not in TYPE_PROPERTIES[o.type]:
            return False, f"{oid} cannot do that ({o.type} has no {prop})"
        if frame is None or not self.in_view(i, frame):
            return False, f"{oid} is not visible"
        if self.distance(i) > cfg.visibilityDistance:
            return False, f"{oid} is too far ({self.distance(i):.2f} m > {cfg.visibilityDistance} m)"
        if o.props[prop] == value:
            return False, f"{oid} is {ALREADY[(prop, value)]}"
        o.props[prop] = value
        self._apply(o)
        self.mj.mj_forward(self.model, self.data)
        return True, ""

    def object_at(self, frame: Frame | None, x: float, y: float, radius: int = 3) -> int | None:
        """The object under the screen point (x, y) in [0, 1] (or the most frequent a few pixels around)."""
        return instance_at(frame.instance if frame is not None else None, x, y, radius)

    def set_properties(self, i: int, props: dict[str, bool]) -> None:
        """Set an object's property values directly (ground-truth collection and tests, not the agent)."""
        o = self.objects[i]
        for k, v in props.items():
            if k not in TYPE_PROPERTIES[o.type]:
                raise ConfigError(f"{o.id} ({o.type}) has no property {k!r}")
            o.props[k] = bool(v)
        self._apply(o)
        self.mj.mj_forward(self.model, self.data)

    def metadata(self, frame: Frame | None = None) -> list[dict]:
        """Objects' ground truth: id, type, centre, extent, properties, visible, distance."""
        vis = self.visible_objects(frame) if frame is not None and frame.instance is not None else {}
        return [
            {
                "objectId": o.id,
                "objectType": o.type,
                "position": o.center.tolist(),
                "yaw": o.yaw,
                "halfExtent": o.half.tolist(),
                "properties": dict(o.props),
                "visible": i in vis,
                "distance": self.distance(i),
            }
            for i, o in enumerate(self.objects)
        ]

    def close(self) -> None:
        r = getattr(self, "renderer", None)
        if r is not None:
            r.close()
            self.renderer = None  # type: ignore[assignment]


def view_pose(sim: HouseSim, i: int, distances=(0.45, 0.6, 0.8, 1.0, 1.2)) -> tuple[float, float, float, float] | None:
    """A free pose that sees object ``i`` well from its front (ground-truth collection, the gallery, tests).

    Candidates at the given distances from the object's box and at up to 60 degrees off its front are
    scored by visible pixels, discounted by how far off the front they are (a side view of a microwave
    hides its window); the pose stays within the visibility distance.
    """
    o = sim.objects[i]
    best = None
    old = sim.pose.copy()
    try:
        for dist in distances:
            for dang in (0, 20, -20, 40, -40, 60, -60):
                a = math.radians(o.yaw + dang)
                reach = dist + float(min(o.half[0], o.half[1]))
                x, y = o.center[0] + reach * math.cos(a), o.center[1] + reach * math.sin(a)
                if not sim.free(x, y):
                    continue
                yaw = math.degrees(math.atan2(o.center[1] - y, o.center[0] - x)) % 360
                hor = math.degrees(math.atan2(sim.cfg.cameraHeight - o.center[2], reach))
                sim.pose[:] = (x, y, yaw, hor)
                if sim.distance(i) > sim.cfg.visibilityDistance:
                    continue
                f = sim.render()
                n = int((f.instance == i).sum()) if f.instance is not None else 0
                score = n * math.cos(math.radians(dang)) ** 2
                if n >= sim.cfg.minVisiblePixels and (best is None or score > best[0]):
                    best = (score, (x, y, yaw, hor))
    finally:
        sim.pose[:] = old
    return None if best is None else best[1]
