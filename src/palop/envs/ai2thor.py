"""The Environment interface on AI2-THOR's ``Controller`` (the paper's simulator).

``pip install 'palop[ai2thor]'``. AI2-THOR downloads a Unity build when a Controller starts and needs
a display (X server with GLX) or, headless, a GPU with ``platform="CloudRendering"``; it cannot start
on palop's CPU machines, so this adapter is tested against ``tests/fake_ai2thor.py``, a controller that
behaves as ai2thor 5.0.0 does where the adapter depends on it (each behaviour cites its source), and,
where the installed ``ai2thor`` package can say so without Unity, against the package itself.

What the adapter takes care of:

- **Turning in 30-degree steps** (the paper's): AI2-THOR's ``Initialize`` refuses rotation steps that
  are not multiples of 90 while ``snapToGrid`` is on, so the adapter starts with ``snapToGrid=False``.
- **Filling** needs a liquid: the household binding sends ``fillLiquid="water"``.
- **Ground truth**: every object's metadata carries ``isOpen``, ``isToggled``, ``isDirty`` and
  ``isFilledWithLiquid``; the flags ``openable``, ``toggleable``, ``dirtyable`` and
  ``canFillWithLiquid`` say which apply, and only those are properties of the object.
- **Malformed actions**: the Controller raises ``ValueError`` for the error codes InvalidAction,
  MissingArguments, AmbiguousAction and InvalidArgument; the adapter returns a failed observation.
- **What an action tells**: ``OpenObject`` on an open object succeeds (no "already" answer), so the
  agent learns a value from its own successful action (the state after it is the action's effect),
  never from an error message; "already ..." answers, where AI2-THOR gives them (toggling, dirtying,
  "... is already Filled!", "object already empty"), tell the same value.
- **Coupled rules**: a Microwave must be closed to turn on (``CanToggleOnOff.MustBeClosedToTurnOn``,
  "Target must be closed to Toggle On!") and off to open (``CanOpen_Object.MustBeOffToOpen``, "Target
  must be OFF to open!"); they are the only such lists in the object rules, and among palop's types
  only the Microwave is on them (a stove knob drives its burner, neither is a palop type).
  :meth:`AI2ThorEnv.can_hold` says so (G draws only states an object can hold: never open and on),
  and :meth:`AI2ThorEnv.set_properties` turns off and closes before it turns on and opens.
- **Out of reach**: the answers that mean it (``reach_errors``: "... is beyond your
  visibilityDistance", "... is not currently Visible to Agent", "Target object not found within the
  specified visibility", "... obstructed ...") send the agent nearer once, as palop's own "too far".
- **Error text**: an error thrown inside Unity comes with " trace: " and its stack; the adapter keeps
  the message before it.
- **Starting**: a refused ``Initialize`` surfaces from the Controller as ``RuntimeError`` (its
  ``reset`` steps Initialize with ``raise_for_failure``): a settings error (``ConfigError``); a
  missing build ("Invalid commit_id ...", a ``ValueError`` of ``Controller.find_build``, or "No build
  exists") and a Unity that cannot start: ``MissingDependencyError``.
- **Positions**: an object's metadata ``position`` is its transform's pivot (a fridge's at the
  floor); where the centre is meant (G's views aim at it) the adapter takes the centre of its
  ``axisAlignedBoundingBox``.
- **Frames** come read-only from ai2thor; the adapter copies them.
- ``platform`` may be given by name (``"CloudRendering"``), looked up in ``ai2thor.platform``.

Coordinates: AI2-THOR (Unity) has y up and measures yaw clockwise from +z; palop has z up and yaw
counter-clockwise from +x. A point (x, y, z) of Unity is palop's (x, z, y) and palop's yaw is
``90 - rotation.y``. Scenes: the paper's split of the 120 iTHOR FloorPlans, per room kind 1-20
train, 21-25 validation, 26-30 test.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import ConfigError, MissingDependencyError, UnknownNameError
from .base import Action, Environment, Observation
from .bindings import HOUSEHOLD_BINDING

__all__ = [
    "AI2ThorEnv",
    "floorplans",
    "floorplan_split",
    "THOR_TYPES",
    "THOR_PROPERTIES",
    "THOR_FLAGS",
    "resolve_platform",
]

KIND_BASE = {"kitchen": 0, "livingroom": 200, "bedroom": 300, "bathroom": 400}
# palop's type names are AI2-THOR's objectType lowercased
THOR_TYPES = {
    "Bed": "bed",
    "Book": "book",
    "Bottle": "bottle",
    "Bowl": "bowl",
    "Box": "box",
    "Cabinet": "cabinet",
    "Candle": "candle",
    "CellPhone": "cellphone",
    "Cloth": "cloth",
    "CoffeeMachine": "coffeemachine",
    "Cup": "cup",
    "DeskLamp": "desklamp",
    "Desktop": "desktop",
    "Drawer": "drawer",
    "Faucet": "faucet",
    "FloorLamp": "floorlamp",
    "Fridge": "fridge",
    "HousePlant": "houseplant",
    "Kettle": "kettle",
    "Laptop": "laptop",
    "Microwave": "microwave",
    "Mirror": "mirror",
    "Mug": "mug",
    "Pan": "pan",
    "Plate": "plate",
    "Pot": "pot",
    "ShowerCurtain": "showercurtain",
    "ShowerDoor": "showerdoor",
    "ShowerHead": "showerhead",
    "Television": "television",
    "Toaster": "toaster",
    "Toilet": "toilet",
}
THOR_PROPERTIES = {"is_open": "isOpen", "toggled": "isToggled", "dirty": "isDirty", "filled": "isFilledWithLiquid"}
# the metadata flag that says whether a property applies to an object at all
THOR_FLAGS = {"is_open": "openable", "toggled": "toggleable", "dirty": "dirtyable", "filled": "canFillWithLiquid"}
# the object rules that couple two properties (Unity: CanToggleOnOff.MustBeClosedToTurnOn and
# CanOpen_Object.MustBeOffToOpen name only SimObjType.Microwave): states no such object can hold
COUPLED: dict[str, tuple[dict[str, bool], ...]] = {"microwave": ({"is_open": True, "toggled": True},)}
# what an object action answers when the object is out of reach (BaseFPSAgentController:
# getInteractableSimObjectFromId, getInteractableSimObjectFromXY, screenToWorldTarget)
REACH_ERRORS = (
    "beyond your visibilitydistance",
    "not currently visible to agent",
    "not found within the specified visibility",
    "obstructed",
    "occluded",
    "too far",
)
# what the RuntimeErrors that controller.py raises itself at a start say (a crash, CloudRendering's
# probes, an empty build); any other RuntimeError at a start is Initialize's own refusal
MACHINE_ERRORS = ("Error encountered when running action", "vulkaninfo", "nvidia-smi", "Vulkan device", "No scenes")
# the Controller raises ValueError for these error codes (ai2thor controller.py, Controller.step)
RAISING_ERROR_CODES = ("InvalidAction", "MissingArguments", "AmbiguousAction", "InvalidArgument")
NAV = ("MoveAhead", "MoveBack", "MoveLeft", "MoveRight", "RotateLeft", "RotateRight", "LookUp", "LookDown", "Pass")
OBJECT = (
    "OpenObject",
    "CloseObject",
    "ToggleObjectOn",
    "ToggleObjectOff",
    "DirtyObject",
    "CleanObject",
    "FillObjectWithLiquid",
    "EmptyLiquidFromObject",
)


def floorplans() -> list[str]:
    """The 120 iTHOR FloorPlan names the paper used."""
    return [f"FloorPlan{KIND_BASE[k] + i}" for k in KIND_BASE for i in range(1, 31)]


def floorplan_split(scene: str) -> str:
    """The paper's split of a FloorPlan: train (1-20), val (21-25) or test (26-30) of its kind."""
    if scene not in floorplans():
        raise UnknownNameError("iTHOR scene", scene, floorplans())
    i = int(scene[len("FloorPlan") :]) % 100
    return "train" if i <= 20 else "val" if i <= 25 else "test"


def resolve_platform(platform: Any) -> Any:
    """A platform given by name (``"CloudRendering"``, ``"Linux64"``, ...) as ai2thor's class; others unchanged."""
    if platform is None or not isinstance(platform, str):
        return platform
    try:
        from ai2thor.platform import STR_PLATFORM_MAP
    except ImportError as e:
        raise MissingDependencyError("the AI2-THOR adapter needs ai2thor: pip install 'palop[ai2thor]'") from e
    if platform not in STR_PLATFORM_MAP:
        raise UnknownNameError("AI2-THOR platform", platform, sorted(STR_PLATFORM_MAP))
    return STR_PLATFORM_MAP[platform]


class AI2ThorEnv(Environment):
    """AI2-THOR's Controller behind the Environment interface; palop's frame and type names."""

    actions = NAV + OBJECT + ("Teleport",)
    binding = HOUSEHOLD_BINDING
    domain = "household"
    reach_errors = REACH_ERRORS

    def __init__(
        self,
        scene: str = "FloorPlan26",
        controller: Any = None,
        width: int = 224,
        height: int = 224,
        fieldOfView: float = 90.0,
        visibilityDistance: float = 1.5,
        gridSize: float = 0.25,
        rotateStepDegrees: float = 30.0,
        snapToGrid: bool = False,
        platform: Any = None,
        **settings,
    ) -> None:
        floorplan_split(scene)
        if snapToGrid and rotateStepDegrees % 90:
            raise ConfigError(
                f"AI2-THOR refuses rotateStepDegrees={rotateStepDegrees:g} with snapToGrid=True (steps must be "
                "multiples of 90 on the grid); leave snapToGrid False (the default) or turn in steps of 90"
            )
        if isinstance(platform, str) and platform not in ("CloudRendering", "Linux64", "OSXIntel64", "WebGL"):
            raise UnknownNameError("AI2-THOR platform", platform, ["CloudRendering", "Linux64", "OSXIntel64", "WebGL"])
        self.scene = scene
        self.platform = platform
        self.settings = dict(
            width=width,
            height=height,
            fieldOfView=fieldOfView,
            visibilityDistance=visibilityDistance,
            gridSize=gridSize,
            rotateStepDegrees=rotateStepDegrees,
            snapToGrid=snapToGrid,
            renderDepthImage=True,
            renderInstanceSegmentation=True,
            **settings,
        )
        self.controller = controller
        self._owned = controller is None
        self.event = None
        self._step = 0
        self._reach: list[tuple[float, float]] | None = None

    def _start(self):
        if self.controller is not None:
            return self.controller
        try:
            from ai2thor.controller import Controller
        except ImportError as e:
            raise MissingDependencyError("the AI2-THOR adapter needs ai2thor: pip install 'palop[ai2thor]'") from e
        platform = resolve_platform(self.platform)
        kw = dict(self.settings)
        if platform is not None:
            kw["platform"] = platform
        try:
            self.controller = Controller(scene=self.scene, **kw)
        except Exception as e:  # noqa: BLE001 - ai2thor raises many kinds when Unity cannot start
            raise self._start_error(e) from e
        return self.controller

    def _start_error(self, e: Exception) -> Exception:
        """What a failed start means (controller.py 5.0.0): a ``RuntimeError`` carrying Unity's own
        message is a refused Initialize (``reset`` steps it with ``raise_for_failure``): the settings;
        "Invalid commit_id" (``ValueError``) or "No build exists" is a missing build, and anything
        else (a timeout, a crash, no display) a Unity that cannot run here."""
        text = str(e)
        missing_build = "Invalid commit_id" in text or "No build exists" in text
        # the RuntimeErrors controller.py raises itself: the machine, not the settings
        machine = any(w in text for w in MACHINE_ERRORS) or isinstance(e, TimeoutError)
        if isinstance(e, RuntimeError) and not machine and not missing_build and text:
            return ConfigError(
                f"AI2-THOR refused its settings at Initialize: {_message(text)} (settings: {self.settings}; "
                "change them with --env-option KEY=VALUE)"
            )
        if isinstance(e, ValueError) and not missing_build:  # the Controller's own checks: a scene, a setting
            return ConfigError(f"AI2-THOR refused to start: {_message(text)}")
        return MissingDependencyError(
            f"AI2-THOR did not start ({type(e).__name__}: {_message(text)}) with settings {self.settings}. It "
            "needs its Unity build (downloaded from the network on the first start) and a display (an X server "
            "with GLX) or, headless, a GPU with platform='CloudRendering' (palop run --env ai2thor --env-option "
            "platform=CloudRendering). palop's own simulator runs anywhere: --env household"
        )

    # --- conversion -----------------------------------------------------------------------------
    def _observe(self, ev, action: str) -> Observation:
        md = ev.metadata
        w, h = self.settings["width"], self.settings["height"]
        f = (h / 2) / math.tan(math.radians(self.settings["fieldOfView"]) / 2)
        K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
        ag = md["agent"]
        cam = md.get(
            "cameraPosition", {"x": ag["position"]["x"], "y": ag["position"]["y"] + 0.675, "z": ag["position"]["z"]}
        )
        yaw = (90.0 - float(ag["rotation"]["y"])) % 360
        hor = float(ag.get("cameraHorizon", 0.0))
        eye = np.array([cam["x"], cam["z"], cam["y"]])
        yr, pr = math.radians(yaw), math.radians(-hor)
        fwd = np.array([math.cos(pr) * math.cos(yr), math.cos(pr) * math.sin(yr), math.sin(pr)])
        right = np.cross(fwd, [0, 0, 1.0])
        right /= np.linalg.norm(right)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, np.cross(fwd, right), fwd, eye
        objs = md.get("objects", [])
        ids = [o["objectId"] for o in objs]
        types = [THOR_TYPES.get(o["objectType"], o["objectType"].lower()) for o in objs]
        inst = None
        seg = getattr(ev, "instance_segmentation_frame", None)
        if seg is not None:
            index = {oid: k for k, oid in enumerate(ids)}
            inst = np.full(seg.shape[:2], -1, np.int32)
            for color, oid in (getattr(ev, "color_to_object_id", None) or {}).items():
                k = index.get(oid)
                if k is not None:
                    inst[np.all(seg == np.array(color, dtype=seg.dtype), axis=2)] = k
        depth = getattr(ev, "depth_frame", None)
        return Observation(  # ai2thor's frames are read-only views of the bytes Unity sent: copies
            np.array(ev.frame, np.uint8),
            None if depth is None else np.array(depth, np.float32),
            inst,
            K,
            T,
            (float(ag["position"]["x"]), float(ag["position"]["z"]), yaw, hor),
            action,
            bool(md.get("lastActionSuccess", True)),
            _message(md.get("errorMessage", "") or ""),
            self._step,
            ids,
            types,
        )

    # --- the interface ---------------------------------------------------------------------------
    def reset(self, seed: int = 0, scene: str | None = None) -> Observation:
        """Start the Controller (once) on the scene and teleport to a random reachable pose drawn from ``seed``."""
        c = self._start()
        if scene is not None:
            floorplan_split(scene)
            self.scene = scene
        c.reset(scene=self.scene)
        self._step = 0
        self._reach = None
        # a random reachable start, as the paper's runs
        ev = c.step(action="GetReachablePositions")
        pos = ev.metadata.get("actionReturn") or []
        if pos:
            p = pos[int(np.random.default_rng(seed).integers(len(pos)))]
            ev = c.step(
                action="Teleport", position=p, rotation={"x": 0, "y": float(30 * (seed % 12)), "z": 0}, horizon=0
            )
        self.event = ev
        return self._observe(ev, "Reset")

    def step(self, action: Action | str) -> Observation:
        """One Controller step in palop's frame; a failed action is an observation."""
        if self.controller is None or self.event is None:
            raise ConfigError("call reset() before step()")
        a = {"action": action} if isinstance(action, str) else dict(action)
        name = a.pop("action", None)
        if name not in self.actions:
            raise ConfigError(f"unknown action {name!r}; actions: {', '.join(self.actions)}")
        if name in OBJECT and "objectId" not in a and not ("x" in a and "y" in a):
            raise ConfigError(f"{name} needs an objectId or screen coordinates x and y")
        if name == "Teleport":  # palop's frame -> Unity's
            if "position" in a:  # palop's (x, y) floor position -> Unity's (x, z) at the agent's height
                p = a["position"]
                a["position"] = {"x": p.get("x"), "y": self.event.metadata["agent"]["position"]["y"], "z": p.get("y")}
            if "rotation" in a and not isinstance(a["rotation"], dict):  # palop's yaw, with or without a position
                a["rotation"] = {"x": 0, "y": (90.0 - float(a["rotation"])) % 360, "z": 0}
        try:
            self.event = self.controller.step(action=name, **a)
        except ValueError as e:  # InvalidAction, MissingArguments, AmbiguousAction, InvalidArgument
            self._step += 1
            last = getattr(self.controller, "last_event", None)
            if last is None:
                raise ConfigError(f"AI2-THOR refused {name}: {e}") from e
            self.event = last
            obs = self._observe(last, name)
            return replace(obs, success=False, error=_message(str(e)) or obs.error or f"{name} refused")
        self._step += 1
        return self._observe(self.event, name)

    def ground_truth(self) -> list[dict]:
        """The objects' metadata in palop's names and frame (tests and G only)."""
        if self.event is None:
            raise ConfigError("call reset() first")
        out = []
        for o in self.event.metadata.get("objects", []):
            t = THOR_TYPES.get(o["objectType"], o["objectType"].lower())
            p = _centre(o)
            out.append(
                {
                    "objectId": o["objectId"],
                    "objectType": t,
                    "position": [p["x"], p["z"], p["y"]],
                    # every object carries the four keys; the flags say which properties it has
                    "properties": {k: bool(o.get(v)) for k, v in THOR_PROPERTIES.items() if o.get(THOR_FLAGS[k])},
                    "visible": bool(o.get("visible")),
                    "distance": float(o.get("distance", 0.0)),
                }
            )
        return out

    # --- the simulator's powers (ground-truth sets and the label audit; the agent never uses them) ----
    camera_height = 1.575  # the default agent's camera above the floor (0.9 + 0.675 m)

    def object_properties(self, index: int) -> tuple[str, dict[str, bool]]:
        """The type and current property values of the object at instance index ``index``."""
        if self.event is None:
            raise ConfigError("call reset() first")
        o = self.event.metadata["objects"][index]
        t = THOR_TYPES.get(o["objectType"], o["objectType"].lower())
        return t, {k: bool(o.get(v)) for k, v in THOR_PROPERTIES.items() if o.get(THOR_FLAGS[k])}

    def can_hold(self, object_type: str, props: dict[str, bool]) -> bool:
        """False for a combination the object rules forbid (:data:`COUPLED`: a microwave open and on)."""
        return not any(all(props.get(k) == v for k, v in bad.items()) for bad in COUPLED.get(object_type, ()))

    def set_properties(self, object_id: str, props: dict[str, bool]) -> None:
        """Set values with the bound object actions, by objectId and ``forceAction`` (no need to see it).

        Changes to false go first (close, turn off), then changes to true: so a coupled object reaches
        every state it can hold (a microwave is turned off before it opens, closed before it turns on);
        a state it cannot hold is a ConfigError before anything is sent."""
        if self.controller is None or self.event is None:
            raise ConfigError("call reset() first")
        obj = next((o for o in self.event.metadata["objects"] if o["objectId"] == object_id), None)
        if obj is None:
            raise ConfigError(f"no object {object_id!r} in {self.scene}")
        for prop in props:
            if prop not in THOR_FLAGS or not obj.get(THOR_FLAGS[prop]):
                raise ConfigError(f"{object_id} has no property {prop!r}")
        t = THOR_TYPES.get(obj["objectType"], obj["objectType"].lower())
        current = {k: bool(obj.get(v)) for k, v in THOR_PROPERTIES.items() if obj.get(THOR_FLAGS[k])}
        if not self.can_hold(t, {**current, **props}):
            raise ConfigError(
                f"{object_id}: a {t} cannot hold {props} (AI2-THOR's object rules: a microwave must be closed "
                "to turn on and off to open)"
            )
        action_for = {
            (p, True): a
            for a, p in (("open", "is_open"), ("toggle_on", "toggled"), ("dirty", "dirty"), ("fill", "filled"))
        }
        action_for.update(
            {
                (p, False): a
                for a, p in (("close", "is_open"), ("toggle_off", "toggled"), ("clean", "dirty"), ("empty", "filled"))
            }
        )
        for prop, value in sorted(props.items(), key=lambda kv: bool(kv[1])):  # false first
            if current[prop] == bool(value):
                continue
            a = dict(self.binding[action_for[(prop, bool(value))]])
            self.event = self.controller.step(action=a.pop("action"), objectId=object_id, forceAction=True, **a)
            if not self.event.metadata.get("lastActionSuccess", False):
                raise ConfigError(
                    f"AI2-THOR could not set {prop}={value} on {object_id}: "
                    f"{_message(self.event.metadata.get('errorMessage') or '')}"
                )

    def _reachable(self) -> list[tuple[float, float]]:
        if self.controller is None:
            raise ConfigError("call reset() first")
        if self._reach is None:
            ev = self.controller.step(action="GetReachablePositions")
            self._reach = [(float(p["x"]), float(p["z"])) for p in ev.metadata.get("actionReturn") or []]
        return self._reach

    def is_free(self, x: float, y: float) -> bool:
        """True within half a grid step of a position GetReachablePositions returns."""
        tol = self.settings["gridSize"] / 2 + 1e-6
        return any(abs(x - px) <= tol and abs(y - py) <= tol for px, py in self._reachable())

    def bounds(self) -> tuple[float, float, float, float]:
        """The box around the reachable positions."""
        pts = self._reachable()
        if not pts:
            raise ConfigError(f"{self.scene}: AI2-THOR returned no reachable positions")
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        return min(xs), min(ys), max(xs), max(ys)

    def close(self) -> None:
        """Stop the Controller; safe to call twice."""
        if self.controller is not None and self._owned:
            try:
                self.controller.stop()
            finally:
                self.controller = None
        self.event = None


def _message(text: str) -> str:
    """An error's message without the " trace: ..." (a stack) that errors thrown inside Unity carry."""
    return text.split(" trace: ", 1)[0].strip()


def _centre(o: dict) -> dict:
    """An object's centre: its axis-aligned bounding box's (``position`` is its transform's pivot)."""
    box = o.get("axisAlignedBoundingBox") or {}
    c = box.get("center")
    return c if isinstance(c, dict) and {"x", "y", "z"} <= set(c) else o["position"]
