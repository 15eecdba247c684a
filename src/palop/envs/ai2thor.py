"""The Environment interface on AI2-THOR's ``Controller`` (the paper's simulator).

``pip install 'palop[ai2thor]'``. AI2-THOR downloads a Unity build when a Controller starts and needs
a display or a GPU, so it cannot start on palop's CPU machines; this adapter is tested against a
fake controller that follows the ai2thor API (``step(action=..., **kw)`` returning events with
``frame``, ``depth_frame``, ``instance_segmentation_frame``, ``color_to_object_id``, ``metadata``).

Coordinates: AI2-THOR (Unity) has y up and measures yaw clockwise from +z; palop has z up and yaw
counter-clockwise from +x. A point (x, y, z) of Unity is palop's (x, z, y) and palop's yaw is
``90 - rotation.y``. Scenes: the paper's split of the 120 iTHOR FloorPlans, per room kind 1-20
train, 21-25 validation, 26-30 test.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import ConfigError, MissingDependencyError, UnknownNameError
from .base import Action, Environment, Observation
from .bindings import HOUSEHOLD_BINDING

__all__ = ["AI2ThorEnv", "floorplans", "floorplan_split", "THOR_TYPES", "THOR_PROPERTIES"]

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


class AI2ThorEnv(Environment):
    """AI2-THOR's Controller behind the Environment interface; palop's frame and type names."""

    actions = NAV + OBJECT + ("Teleport",)
    binding = HOUSEHOLD_BINDING
    domain = "household"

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
        **settings,
    ) -> None:
        floorplan_split(scene)
        self.scene = scene
        self.settings = dict(
            width=width,
            height=height,
            fieldOfView=fieldOfView,
            visibilityDistance=visibilityDistance,
            gridSize=gridSize,
            rotateStepDegrees=rotateStepDegrees,
            renderDepthImage=True,
            renderInstanceSegmentation=True,
            **settings,
        )
        self.controller = controller
        self._owned = controller is None
        self.event = None
        self._step = 0

    def _start(self):
        if self.controller is not None:
            return self.controller
        try:
            from ai2thor.controller import Controller
        except ImportError as e:
            raise MissingDependencyError("the AI2-THOR adapter needs ai2thor: pip install 'palop[ai2thor]'") from e
        try:
            self.controller = Controller(scene=self.scene, **self.settings)
        except Exception as e:  # noqa: BLE001 - ai2thor raises many kinds when Unity cannot start
            raise MissingDependencyError(
                f"AI2-THOR could not start ({type(e).__name__}: {e}); it downloads a Unity build and needs a "
                "display or a GPU. palop's own simulator runs anywhere: make('household')"
            ) from e
        return self.controller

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
        return Observation(
            np.asarray(ev.frame, np.uint8),
            None if depth is None else np.asarray(depth, np.float32),
            inst,
            K,
            T,
            (float(ag["position"]["x"]), float(ag["position"]["z"]), yaw, hor),
            action,
            bool(md.get("lastActionSuccess", True)),
            md.get("errorMessage", "") or "",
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
        if name == "Teleport" and "position" in a:  # palop's (x, y) floor position -> Unity's (x, z)
            p = a["position"]
            a["position"] = {"x": p.get("x"), "y": self.event.metadata["agent"]["position"]["y"], "z": p.get("y")}
            if "rotation" in a and not isinstance(a["rotation"], dict):
                a["rotation"] = {"x": 0, "y": (90.0 - float(a["rotation"])) % 360, "z": 0}
        self.event = self.controller.step(action=name, **a)
        self._step += 1
        return self._observe(self.event, name)

    def ground_truth(self) -> list[dict]:
        """The objects' metadata in palop's names and frame (tests and G only)."""
        if self.event is None:
            raise ConfigError("call reset() first")
        out = []
        for o in self.event.metadata.get("objects", []):
            t = THOR_TYPES.get(o["objectType"], o["objectType"].lower())
            p = o["position"]
            out.append(
                {
                    "objectId": o["objectId"],
                    "objectType": t,
                    "position": [p["x"], p["z"], p["y"]],
                    "properties": {k: bool(o.get(v)) for k, v in THOR_PROPERTIES.items() if v in o},
                    "visible": bool(o.get("visible")),
                    "distance": float(o.get("distance", 0.0)),
                }
            )
        return out

    def close(self) -> None:
        """Stop the Controller; safe to call twice."""
        if self.controller is not None and self._owned:
            try:
                self.controller.stop()
            finally:
                self.controller = None
        self.event = None
