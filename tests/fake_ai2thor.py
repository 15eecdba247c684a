"""A fake ai2thor ``Controller`` that behaves as the released one (ai2thor 5.0.0 and its Unity build) does
where palop's adapter depends on it, without Unity: a 5 m x 5 m room with a fridge, a mug on a counter,
a desk lamp and a bowl on side tables, rendered by ray casting (colour, depth along the optical axis, instance
segmentation), and AI2-THOR's events, metadata and failures.

Each behaviour names where it comes from. "controller.py" and "server.py" are files of the ``ai2thor``
Python package 5.0.0; the C# names are classes and actions of AI2-THOR's Unity source
(``unity/Assets/Scripts``) that the package's build runs.
"""

from __future__ import annotations

import copy
import math

import numpy as np

ROOM = 2.5  # walls at x, z = +-2.5 (Unity: y up, yaw clockwise from +z)
AGENT_Y = 0.9  # the default agent's capsule centre above the floor (metadata agent.position.y)
CAMERA_UP = 0.675  # its camera above that (metadata cameraPosition.y - agent.position.y)
AGENT_RADIUS = 0.2
LIQUIDS = ("water", "coffee", "wine")  # PhysicsRemoteFPSAgentController.FillObjectWithLiquid

# every object carries all four property keys and the four flags that say which apply
# (ObjectMetadata in Unity's AgentManager.cs: isOpen/openable, isToggled/toggleable, ...)
_FLAGS = {
    "isOpen": "openable",
    "isToggled": "toggleable",
    "isDirty": "dirtyable",
    "isFilledWithLiquid": "canFillWithLiquid",
}


def _obj(oid, otype, centre, size, color, **props):
    # metadata "position" is the transform's pivot, at the bottom of the object (a fridge's is on the
    # floor); its centre is the axisAlignedBoundingBox's (ObjectMetadata, AxisAlignedBoundingBox)
    cx, cy, cz = centre
    half = [v / 2 for v in size]
    corners = [
        {"x": cx + sx * half[0], "y": cy + sy * half[1], "z": cz + sz * half[2]}
        for sx in (-1, 1)
        for sy in (-1, 1)
        for sz in (-1, 1)
    ]
    o = {
        "objectId": oid,
        "objectType": otype,
        "position": {"x": cx, "y": cy - half[1], "z": cz},
        "axisAlignedBoundingBox": {
            "center": dict(zip("xyz", centre)),
            "size": dict(zip("xyz", size)),
            "cornerPoints": [[c["x"], c["y"], c["z"]] for c in corners],
        },
        "size": size,
        "color": color,
        "rotation": {"x": 0.0, "y": 0.0, "z": 0.0},
        "fillLiquid": None,
        "pickupable": False,
        "receptacle": False,
    }
    for key, flag in _FLAGS.items():
        o[flag] = key in props
        o[key] = bool(props.get(key, False))
    return o


OBJECTS = [  # against the walls of a 5 m x 5 m room, the small ones on furniture
    _obj("Fridge|+02.10|+00.00|+00.00", "Fridge", (2.1, 0.9, 0.0), (0.7, 1.8, 0.7), (205, 205, 215), isOpen=False),
    _obj("CounterTop|-02.10|+00.45|+00.50", "CounterTop", (-2.1, 0.45, 0.5), (0.7, 0.9, 0.9), (120, 90, 60)),
    _obj("Mug|-02.00|+01.03|+00.50", "Mug", (-2.0, 1.03, 0.5), (0.26, 0.26, 0.26), (180, 40, 40),
         isDirty=True, isFilledWithLiquid=False),
    _obj("SideTable|+00.50|+00.30|+02.15", "SideTable", (0.5, 0.3, 2.15), (0.7, 0.6, 0.6), (110, 80, 70)),
    _obj("DeskLamp|+00.50|+00.90|+02.15", "DeskLamp", (0.5, 0.9, 2.15), (0.35, 0.6, 0.35), (60, 160, 60),
         isToggled=False),
    _obj("SideTable|-00.50|+00.30|-02.15", "SideTable", (-0.5, 0.3, -2.15), (0.7, 0.6, 0.6), (110, 80, 70)),
    _obj("Bowl|-00.50|+00.72|-02.15", "Bowl", (-0.5, 0.72, -2.15), (0.45, 0.24, 0.45), (40, 70, 190),
         isDirty=False, isFilledWithLiquid=True),
]
# a kitchen corner with a microwave on a second counter (FakeController(room="kitchen")): the object
# whose properties the object rules couple
KITCHEN = OBJECTS + [
    _obj("CounterTop|-02.10|+00.45|-00.60", "CounterTop", (-2.1, 0.45, -0.6), (0.7, 0.9, 0.9), (120, 90, 60)),
    _obj("Microwave|-02.05|+01.05|-00.60", "Microwave", (-2.05, 1.05, -0.6), (0.5, 0.3, 0.45), (225, 225, 230),
         isOpen=False, isToggled=False),
]
# CanToggleOnOff.MustBeClosedToTurnOn and CanOpen_Object.MustBeOffToOpen: the only lists that couple two
# properties, each naming SimObjType.Microwave
MUST_BE_CLOSED_TO_TURN_ON = {"Microwave"}
MUST_BE_OFF_TO_OPEN = {"Microwave"}
# actions whose parameter is a ServerAction: the dispatcher fills its fields and drops keys it does not
# have (ActionDispatcher), so unknown arguments are ignored; the others' unexpected arguments fail
UNTYPED = {"LookUp", "LookDown", "DirtyObject", "CleanObject", "FillObjectWithLiquid", "EmptyLiquidFromObject"}
_STATE = {
    "OpenObject": ("isOpen", True),
    "CloseObject": ("isOpen", False),
    "DirtyObject": ("isDirty", True),
    "CleanObject": ("isDirty", False),
    "FillObjectWithLiquid": ("isFilledWithLiquid", True),
    "EmptyLiquidFromObject": ("isFilledWithLiquid", False),
    "ToggleObjectOn": ("isToggled", True),
    "ToggleObjectOff": ("isToggled", False),
}
# Unity's ActionDispatcher matches the arguments an action is sent with to a method's parameters:
# an unknown action is InvalidAction, an unexpected argument InvalidArgument, a missing one MissingArguments
_OBJECT_ARGS = {"objectId", "x", "y", "forceAction"}
_ARGS = {
    **{a: _OBJECT_ARGS for a in _STATE},
    "FillObjectWithLiquid": _OBJECT_ARGS | {"fillLiquid"},
    **{a: {"moveMagnitude", "forceAction"} for a in ("MoveAhead", "MoveBack", "MoveLeft", "MoveRight")},
    **{a: {"degrees", "forceAction"} for a in ("RotateLeft", "RotateRight", "LookUp", "LookDown")},
    "Teleport": {"position", "rotation", "horizon", "standing", "forceAction"},
    "GetReachablePositions": set(),
    "Pass": set(),
}
MIN_HORIZON, MAX_HORIZON = -30.0, 60.0  # BaseFPSAgentController: maxUpwardLookAngle 30, maxDownwardLookAngle 60


class FakeEvent:
    """``ai2thor.server.Event``'s fields: frames decoded from bytes as ``read_buffer_image`` does
    (``np.frombuffer`` then a flip, so they are read-only), ``color_to_object_id`` from metadata["colors"]."""

    def __init__(self, metadata, rgb, depth=None, seg=None):
        self.metadata = metadata
        w, h = self.screen_width, self.screen_height = metadata["screenWidth"], metadata["screenHeight"]
        self.frame = _read_buffer(rgb.tobytes(), w, h)[:, :, :3]
        # depth and segmentation only when the Controller was made with renderDepthImage /
        # renderInstanceSegmentation; otherwise None, as in server.py
        self.depth_frame = None if depth is None else _read_buffer(depth.tobytes(), w, h, np.float32).squeeze()
        self.instance_segmentation_frame = None if seg is None else _read_buffer(seg.tobytes(), w, h)[:, :, :3]
        self.color_to_object_id = {tuple(c["color"]): c["name"] for c in metadata["colors"]}
        self.object_id_to_color = {c["name"]: tuple(c["color"]) for c in metadata["colors"]}

    def __bool__(self):
        return self.metadata["lastActionSuccess"]


def _read_buffer(buf, width, height, dtype=np.uint8):
    # server.py read_buffer_image: Unity sends images bottom row first
    return np.flip(np.frombuffer(buf, dtype=dtype).reshape(height, width, -1), axis=0)


class FakeController:
    """``ai2thor.controller.Controller``'s constructor, ``reset``, ``step``, ``stop`` and ``last_event``."""

    def __init__(
        self,
        width=300,
        height=300,
        scene=None,
        platform=None,
        gridSize=0.25,
        snapToGrid=True,
        rotateStepDegrees=90,
        fieldOfView=90,
        visibilityDistance=1.5,
        renderDepthImage=False,
        renderInstanceSegmentation=False,
        states=None,
        room="room",
        **unity_initialization_parameters,
    ):
        # controller.py: platform is a class of ai2thor.platform (its name() and validate() are called)
        self.platform = None if platform is None else platform.name()
        self.w, self.h = width, height
        self.grid, self.snap = gridSize, snapToGrid
        self.rotate_step, self.fov, self.visibility = rotateStepDegrees, fieldOfView, visibilityDistance
        self.depth_on, self.seg_on = renderDepthImage, renderInstanceSegmentation
        self.init_params = dict(unity_initialization_parameters)
        self.states = states or {}  # a test's starting values: {objectType: {"isOpen": True, ...}}
        self.room = {"room": OBJECTS, "kitchen": KITCHEN}[room]
        self.calls = []
        self.last_event = None
        self.reset(scene or "FloorPlan1")

    # --- controller.py --------------------------------------------------------------------------
    def reset(self, scene=None, **init_params):
        self.scene = scene or getattr(self, "scene", None)
        # Controller.reset steps Initialize with raise_for_failure=True: a refusal is a RuntimeError
        # carrying Unity's message (BaseFPSAgentController.Initialize checks these settings)
        refused = self._initialize_refusal()
        if refused:
            raise RuntimeError(refused)
        self.objects = copy.deepcopy(self.room)
        for o in self.objects:
            o.update(self.states.get(o["objectType"], {}))
        self.agent = {
            "position": {"x": 0.0, "y": AGENT_Y, "z": 0.0},
            "rotation": {"x": 0.0, "y": 0.0, "z": 0.0},
            "cameraHorizon": 0.0,
            "isStanding": True,
        }
        return self._event(True, "", action="Initialize")

    def _initialize_refusal(self):
        if self.snap and self.rotate_step % 90:
            return (
                f"Invalid rotate step degrees for agent: {self.rotate_step}; with snapToGrid=True "
                "rotations must be multiples of 90"
            )
        if not 0 < self.fov < 180:
            return f"fov must be set to (0, 180) noninclusive, got {self.fov}"
        if not 0 < self.grid <= 5:
            return f"grid size must be in the range (0,5], got {self.grid}"
        return ""

    def stop(self):
        self.calls.append("stop")

    def step(self, action=None, **action_args):
        # controller.step: a dict or a name; a non-dict rotation becomes dict(y=rotation); the error codes
        # InvalidAction, MissingArguments, AmbiguousAction and InvalidArgument raise ValueError
        action = copy.deepcopy(action) if isinstance(action, dict) else {"action": action}
        raise_for_failure = action_args.pop("raise_for_failure", False)
        action.update(action_args)
        rotation = action.get("rotation")
        if rotation is not None and not isinstance(rotation, dict):
            action["rotation"] = {"y": rotation}
        self.calls.append(copy.deepcopy(action))
        ev = self._dispatch(action.pop("action"), action)
        if not ev.metadata["lastActionSuccess"]:
            if ev.metadata["errorCode"] in ("InvalidAction", "MissingArguments", "AmbiguousAction", "InvalidArgument"):
                raise ValueError(ev.metadata["errorMessage"])
            if raise_for_failure:
                raise RuntimeError(ev.metadata["errorMessage"])
        return ev

    # --- the Unity side -------------------------------------------------------------------------
    def _dispatch(self, name, kw):
        if name not in _ARGS:
            return self._event(False, f"Invalid action: {name}", "InvalidAction", action=name)
        extra = set(kw) - _ARGS[name]
        if extra and name in UNTYPED:  # a ServerAction's unknown keys are dropped
            kw = {k: v for k, v in kw.items() if k in _ARGS[name]}
        elif extra:
            return self._event(False, f"{name}: unexpected argument(s) {sorted(extra)}", "InvalidArgument", action=name)
        a = self.agent
        if name == "GetReachablePositions":
            return self._event(True, "", ret=self._reachable(), action=name)
        if name == "Pass":
            return self._event(True, "", action=name)
        if name.startswith("Move"):
            ang = math.radians(
                a["rotation"]["y"] + {"MoveAhead": 0, "MoveBack": 180, "MoveLeft": -90, "MoveRight": 90}[name]
            )
            d = float(kw.get("moveMagnitude", self.grid))
            nx, nz = a["position"]["x"] + d * math.sin(ang), a["position"]["z"] + d * math.cos(ang)
            if not self._free(nx, nz):
                return self._event(False, f"{name} is blocked: the agent would collide", action=name)
            a["position"]["x"], a["position"]["z"] = nx, nz
            return self._event(True, "", action=name)
        if name in ("RotateLeft", "RotateRight"):
            d = float(kw.get("degrees", self.rotate_step))
            a["rotation"]["y"] = (a["rotation"]["y"] + (-d if name == "RotateLeft" else d)) % 360
            return self._event(True, "", action=name)
        if name in ("LookUp", "LookDown"):
            d = float(kw.get("degrees", 30.0))
            h = a["cameraHorizon"] + (d if name == "LookDown" else -d)
            if not MIN_HORIZON - 1e-6 <= h <= MAX_HORIZON + 1e-6:
                return self._event(
                    False,
                    f"can't {name[4:].lower()} beyond the camera's limit ({MIN_HORIZON:g} to {MAX_HORIZON:g} degrees)",
                    action=name,
                )
            a["cameraHorizon"] = h
            return self._event(True, "", action=name)
        if name == "Teleport":
            return self._teleport(kw)
        return self._object_action(name, kw)

    def _teleport(self, kw):
        a = self.agent
        pos = kw.get("position", a["position"])
        if set(pos) != {"x", "y", "z"} or any(v is None for v in pos.values()):
            return self._event(
                False, f"Teleport: position must have x, y and z, got {pos}", "InvalidArgument", action="Teleport"
            )
        # the default agent stands on the floor: a position at another height is refused
        if abs(float(pos["y"]) - AGENT_Y) > 0.05:
            return self._event(
                False, f"Teleport: position y={pos['y']} is not the agent's height {AGENT_Y}", action="Teleport"
            )
        if not self._free(float(pos["x"]), float(pos["z"])):
            return self._event(False, "Teleport: the agent would collide at the target", action="Teleport")
        horizon = float(kw.get("horizon", a["cameraHorizon"]))
        if not MIN_HORIZON <= horizon <= MAX_HORIZON:
            return self._event(False, f"Teleport: horizon {horizon} is outside the camera's limits", action="Teleport")
        a["position"] = {k: float(pos[k]) for k in "xyz"}
        if "rotation" in kw:
            a["rotation"] = {"x": 0.0, "y": float(kw["rotation"].get("y", 0.0)) % 360, "z": 0.0}
        a["cameraHorizon"] = horizon
        return self._event(True, "", action="Teleport")

    def _object_action(self, name, kw):
        force = bool(kw.get("forceAction"))
        if "objectId" in kw:
            target = next((o for o in self.objects if o["objectId"] == kw["objectId"]), None)
            if target is None:  # getInteractableSimObjectFromId
                return self._thrown(f"objectId: {kw['objectId']} is not the objectId on any object in the scene!", name)
            if not force and not self._visible(target):
                return self._thrown("Target object not found within the specified visibility.", name)
        elif "x" in kw and "y" in kw:  # getInteractableSimObjectFromXY: the object the ray through the point hits
            x, y = float(kw["x"]), float(kw["y"])
            if not (0 <= x <= 1 and 0 <= y <= 1):
                return self._thrown("x/y must be in [0:1]", name)
            r, c = min(int(y * self.h), self.h - 1), min(int(x * self.w), self.w - 1)
            k = int(self._ident[r, c])
            if k < 0:
                return self._thrown(f"No SimObject found at (x: {x}, y: {1.0 - y})", name)
            target = self.objects[k]
            eye = self._camera()[0]
            hit = self._hit[r, c]
            if not force and math.hypot(hit[0] - eye[0], hit[2] - eye[2]) > self.visibility:  # assertPosInView
                return self._thrown(
                    f"Target sim object: ({target['objectId']}) at screen coordinate: ({x}, {1.0 - y}) is beyond "
                    f"your visibilityDistance: {self.visibility}!\nHint: Ignore this check by passing in "
                    "forceAction=True or update visibility distance, call "
                    "controller.reset(visibilityDistance=<new visibility distance>).",
                    name,
                )
        else:
            return self._event(False, f"{name} needs objectId or x and y", "MissingArguments", action=name)
        key, val = _STATE[name]
        if not target[_FLAGS[key]]:
            return self._event(False, f"{target['objectId']} is not {_FLAGS[key]}", action=name)
        if name == "ToggleObjectOn" and target["objectType"] in MUST_BE_CLOSED_TO_TURN_ON and target["isOpen"]:
            return self._event(False, "Target must be closed to Toggle On!", action=name)  # ToggleObject
        if name == "OpenObject" and target["objectType"] in MUST_BE_OFF_TO_OPEN and target["isToggled"]:
            return self._event(False, "Target must be OFF to open!", action=name)  # OpenObject
        if name == "FillObjectWithLiquid":  # FillObjectWithLiquid: a liquid must be named
            if kw.get("fillLiquid") is None:
                return self._event(False, "Missing Liquid string for FillObject action", action=name)
            if kw["fillLiquid"] not in LIQUIDS:
                return self._event(False, f"fillLiquid must be one of {LIQUIDS}", action=name)
            if target["isFilledWithLiquid"]:
                return self._event(False, f"{target['objectId']} is already Filled!", action=name)
            target["fillLiquid"] = kw["fillLiquid"]
        if name == "EmptyLiquidFromObject" and not target["isFilledWithLiquid"]:
            return self._event(False, "object already empty", action=name)
        # OpenObject / CloseObject (openObject in PhysicsRemoteFPSAgentController, CanOpen_Object) set the
        # openness without checking the current one: opening an open fridge succeeds. Toggling and
        # dirtying check it (CanToggleOnOff, Dirty) and fail when the state already holds.
        if name in ("ToggleObjectOn", "ToggleObjectOff", "DirtyObject", "CleanObject") and target[key] == val:
            word = {"isToggled": "on" if val else "off", "isDirty": "dirty" if val else "clean"}[key]
            return self._event(False, f"can't {name}: {target['objectId']} is already {word}", action=name)
        target[key] = val
        if name == "EmptyLiquidFromObject":
            target["fillLiquid"] = None
        return self._event(True, "", action=name)

    def _thrown(self, message, action):
        """An exception thrown inside an action: the agent manager reports its message and its stack
        (errorMessage = message + " trace: " + StackTrace)."""
        trace = f"  at BaseFPSAgentController.{action} () [0x00000] in <fake>:0"
        return self._event(False, f"{message} trace: {trace}", action=action)

    # --- geometry ---------------------------------------------------------------------------------
    def _free(self, x, z):
        if abs(x) > ROOM - AGENT_RADIUS or abs(z) > ROOM - AGENT_RADIUS:
            return False
        for o in self.objects:
            p, s = _centre(o), o["size"]
            if abs(x - p["x"]) < s[0] / 2 + AGENT_RADIUS and abs(z - p["z"]) < s[2] / 2 + AGENT_RADIUS:
                return False
        return True

    def _reachable(self):
        g = self.grid
        n = int(ROOM / g)
        return [
            {"x": i * g, "y": AGENT_Y, "z": j * g}
            for i in range(-n, n + 1)
            for j in range(-n, n + 1)
            if self._free(i * g, j * g)
        ]

    def _camera(self):
        a = self.agent
        th, hz = math.radians(a["rotation"]["y"]), math.radians(a["cameraHorizon"])
        eye = np.array([a["position"]["x"], a["position"]["y"] + CAMERA_UP, a["position"]["z"]])
        fwd = np.array([math.sin(th) * math.cos(hz), -math.sin(hz), math.cos(th) * math.cos(hz)])
        right = np.array([math.cos(th), 0.0, -math.sin(th)])
        down = -np.array([math.sin(th) * math.sin(hz), math.cos(hz), math.cos(th) * math.sin(hz)])
        return eye, fwd, right, down

    def _render(self):
        """Colour, depth along the optical axis and instance ids by casting a ray through every pixel."""
        eye, fwd, right, down = self._camera()
        f = (self.h / 2) / math.tan(math.radians(self.fov) / 2)  # the vertical field of view
        u = (np.arange(self.w) + 0.5 - self.w / 2) / f
        v = (np.arange(self.h) + 0.5 - self.h / 2) / f
        rays = fwd[None, None] + u[None, :, None] * right[None, None] + v[:, None, None] * down[None, None]
        t = np.full((self.h, self.w), np.inf)
        ident = np.full((self.h, self.w), -1)
        shade = np.ones((self.h, self.w))
        with np.errstate(divide="ignore", invalid="ignore"):
            # the floor (y = 0), the ceiling (y = 2.5) and the four walls
            for axis, plane in ((1, 0.0), (1, 2.5), (0, ROOM), (0, -ROOM), (2, ROOM), (2, -ROOM)):
                d = (plane - eye[axis]) / rays[..., axis]
                hit = (d > 0) & (d < t)
                t[hit], ident[hit] = d[hit], -2 - axis
            for k, o in enumerate(self.objects):  # boxes, by the slab method
                c, s = np.array([_centre(o)[q] for q in "xyz"]), np.array(o["size"]) / 2
                lo, hi = (c - s - eye) / rays, (c + s - eye) / rays
                tmin = np.minimum(lo, hi).max(axis=-1)
                tmax = np.maximum(lo, hi).min(axis=-1)
                hit = (tmax >= np.maximum(tmin, 0)) & (tmin > 0) & (tmin < t)
                t[hit], ident[hit] = tmin[hit], k
                face = np.argmax(np.minimum(lo, hi), axis=-1)
                shade[hit] = np.array([0.8, 1.0, 0.65])[face[hit]]
        rgb = np.zeros((self.h, self.w, 3), np.float64)
        rgb[ident == -2], rgb[ident == -3], rgb[ident == -4] = (150, 150, 150), (140, 140, 110), (210, 210, 200)
        seg = np.zeros((self.h, self.w, 3), np.uint8)
        colors = []
        for k, o in enumerate(self.objects):
            m = ident == k
            rgb[m] = np.array(self._colour(o)) * shade[m, None]
            col = (10 * (k + 1), 100, 200)
            seg[m] = col
            colors.append({"name": o["objectId"], "color": list(col)})
        # metadata["colors"] also lists a colour for each object class and for the room's structures
        # (AgentManager's segmentation colours); only object ids are objects
        for name, where, col in (("Floor", ident == -3, (30, 30, 30)), ("Walls", (ident == -2) | (ident == -4), (50, 50, 50))):
            seg[where] = col  # the floor and ceiling planes (y), the walls (x and z)
            colors.append({"name": name, "color": list(col)})
        for k, otype in enumerate(sorted({o["objectType"] for o in self.objects})):
            colors.append({"name": otype, "color": [250 - k, 10, 10]})
        depth = np.where(np.isfinite(t), t, 10.0).astype(np.float32)
        self._hit = eye[None, None] + np.where(np.isfinite(t), t, 10.0)[..., None] * rays
        return rgb.clip(0, 255).astype(np.uint8), depth, seg, ident, colors

    @staticmethod
    def _colour(o):
        c = np.array(o["color"], float)
        if o["isOpen"]:
            c = c * 0.45
        if o["isDirty"]:
            c = 0.5 * c + 0.5 * np.array([110, 80, 30])
        if o["isFilledWithLiquid"]:
            c = 0.5 * c + 0.5 * np.array([60, 140, 255])
        if o["isToggled"]:
            c = 0.4 * c + 0.6 * np.array([255, 240, 120])
        return tuple(c)

    def _visible(self, o):
        """In view (some pixel of it in the last frame) and within visibilityDistance of the camera."""
        if not (self._ident == self.objects.index(o)).any():
            return False
        eye = self._camera()[0]
        p = _centre(o)
        return math.dist(eye, (p["x"], p["y"], p["z"])) - max(o["size"]) / 2 <= self.visibility

    def _event(self, ok, err, code="", ret=None, action=""):
        rgb, depth, seg, ident, colors = self._render()
        self._ident = ident  # what the frame shows, for screen points and visibility
        eye = self._camera()[0]
        objs = []
        for k, o in enumerate(self.objects):
            md = {key: copy.deepcopy(v) for key, v in o.items() if key not in ("color", "size")}
            p = _centre(o)
            dist = math.dist(eye, (p["x"], p["y"], p["z"]))
            md["visible"] = bool((ident == k).any() and dist - max(o["size"]) / 2 <= self.visibility)
            md["distance"] = float(dist)
            objs.append(md)
        p = self.agent["position"]
        metadata = {
            "agent": copy.deepcopy(self.agent),
            "objects": objs,
            "lastAction": action,
            "lastActionSuccess": ok,
            "errorMessage": err,
            "errorCode": code,
            "actionReturn": ret,
            "sceneName": self.scene,
            "screenWidth": self.w,
            "screenHeight": self.h,
            "fov": self.fov,
            "cameraPosition": {"x": p["x"], "y": p["y"] + CAMERA_UP, "z": p["z"]},
            "colors": colors,
        }
        # Unity sends the images bottom row first; server.py flips them back
        self.last_event = FakeEvent(
            metadata,
            np.flip(rgb, 0).copy(),
            np.flip(depth, 0).copy() if self.depth_on else None,
            np.flip(seg, 0).copy() if self.seg_on else None,
        )
        return self.last_event


def _centre(o):
    """An object's centre: its axis-aligned bounding box's (metadata position is the pivot)."""
    return o["axisAlignedBoundingBox"]["center"]
