"""A fake ai2thor Controller that follows its API closely enough to test the adapter: a 4 m x 4 m room,
a fridge and a mug, frames drawn as coloured rectangles, events with AI2-THOR's fields and metadata."""

import copy
import math

import numpy as np

OBJECTS = [
    {"objectId": "Fridge|+01.00|+00.00|+01.50", "objectType": "Fridge", "position": {"x": 1.0, "y": 0.9, "z": 1.5},
     "isOpen": False, "openable": True, "toggleable": False, "color": (200, 200, 210)},
    {"objectId": "Mug|-01.00|+00.90|+01.50", "objectType": "Mug", "position": {"x": -1.0, "y": 0.9, "z": 1.5},
     "isDirty": True, "isFilledWithLiquid": False, "dirtyable": True, "canFillWithLiquid": True, "color": (180, 40, 40)},
]
ACTIONS = {"OpenObject": ("isOpen", True), "CloseObject": ("isOpen", False), "DirtyObject": ("isDirty", True),
           "CleanObject": ("isDirty", False), "FillObjectWithLiquid": ("isFilledWithLiquid", True),
           "EmptyLiquidFromObject": ("isFilledWithLiquid", False), "ToggleObjectOn": ("isToggled", True),
           "ToggleObjectOff": ("isToggled", False)}


class Event:
    def __init__(self, metadata, frame, depth, seg, c2o):
        self.metadata, self.frame, self.depth_frame = metadata, frame, depth
        self.instance_segmentation_frame, self.color_to_object_id = seg, c2o


class FakeController:
    def __init__(self, width=64, height=64, **kw):
        self.w, self.h = width, height
        self.calls = []
        self.reset()

    def reset(self, scene="FloorPlan26", **kw):
        self.scene = scene
        self.objects = copy.deepcopy(OBJECTS)
        self.agent = {"position": {"x": 0.0, "y": 0.9, "z": 0.0}, "rotation": {"x": 0, "y": 0.0, "z": 0},
                      "cameraHorizon": 0.0}
        return self._event(True, "")

    def stop(self):
        self.calls.append("stop")

    def _visible(self, o):
        a = self.agent
        dx, dz = o["position"]["x"] - a["position"]["x"], o["position"]["z"] - a["position"]["z"]
        yaw = math.radians(a["rotation"]["y"])  # clockwise from +z
        fwd, right = dx * math.sin(yaw) + dz * math.cos(yaw), dx * math.cos(yaw) - dz * math.sin(yaw)
        return fwd > 0.2 and abs(right) < fwd, fwd, right

    def _event(self, ok, err, ret=None):
        frame = np.full((self.h, self.w, 3), 90, np.uint8)
        seg = np.zeros((self.h, self.w, 3), np.uint8)
        depth = np.full((self.h, self.w), 4.0, np.float32)
        c2o = {}
        md_objs = []
        for k, o in enumerate(self.objects):
            vis, fwd, right = self._visible(o)
            if vis:
                cx = int(self.w / 2 + right / fwd * self.w / 2)
                s = max(2, int(self.w * 0.3 / fwd))
                x0, x1 = max(cx - s, 0), min(cx + s, self.w)
                y0, y1 = self.h // 2 - s, self.h // 2 + s
                col = tuple(c // 2 if o.get("isOpen") or o.get("isDirty") else c for c in o["color"])
                frame[y0:y1, x0:x1] = col
                seg[y0:y1, x0:x1] = (10 * (k + 1), 0, 0)
                depth[y0:y1, x0:x1] = fwd
                c2o[(10 * (k + 1), 0, 0)] = o["objectId"]
            md = {key: v for key, v in o.items() if key != "color"}
            md["visible"] = bool(vis and fwd < 1.5)
            md["distance"] = float(math.hypot(o["position"]["x"] - self.agent["position"]["x"],
                                              o["position"]["z"] - self.agent["position"]["z"]))
            md_objs.append(md)
        p = self.agent["position"]
        metadata = {"agent": copy.deepcopy(self.agent), "objects": md_objs, "lastActionSuccess": ok, "errorMessage": err,
                    "cameraPosition": {"x": p["x"], "y": p["y"] + 0.675, "z": p["z"]}, "actionReturn": ret,
                    "sceneName": self.scene}
        self.last_event = Event(metadata, frame, depth, seg, c2o)
        return self.last_event

    def step(self, action=None, **kw):
        self.calls.append((action, kw))
        a = self.agent
        if action == "GetReachablePositions":
            return self._event(True, "", [{"x": x, "y": 0.9, "z": z} for x in (-0.5, 0.0, 0.5) for z in (-0.5, 0.0, 0.5)])
        if action in ("MoveAhead", "MoveBack", "MoveLeft", "MoveRight"):
            ang = math.radians(a["rotation"]["y"] + {"MoveAhead": 0, "MoveBack": 180, "MoveLeft": -90, "MoveRight": 90}[action])
            nx, nz = a["position"]["x"] + 0.25 * math.sin(ang), a["position"]["z"] + 0.25 * math.cos(ang)
            if abs(nx) > 1.8 or abs(nz) > 1.8:
                return self._event(False, "blocked")
            a["position"]["x"], a["position"]["z"] = nx, nz
            return self._event(True, "")
        if action in ("RotateLeft", "RotateRight"):
            d = kw.get("degrees", 30)
            a["rotation"]["y"] = (a["rotation"]["y"] + (-d if action == "RotateLeft" else d)) % 360
            return self._event(True, "")
        if action in ("LookUp", "LookDown"):
            a["cameraHorizon"] += 30 if action == "LookDown" else -30
            return self._event(True, "")
        if action == "Teleport":
            a["position"] = dict(kw["position"])
            if "rotation" in kw:
                a["rotation"] = dict(kw["rotation"])
            if "horizon" in kw:
                a["cameraHorizon"] = kw["horizon"]
            return self._event(True, "")
        if action == "Pass":
            return self._event(True, "")
        if action in ACTIONS:
            key, val = ACTIONS[action]
            target = None
            if "objectId" in kw:
                target = next((o for o in self.objects if o["objectId"] == kw["objectId"]), None)
            else:
                ev = self.last_event
                px = ev.instance_segmentation_frame[int(kw["y"] * (self.h - 1)), int(kw["x"] * (self.w - 1))]
                oid = ev.color_to_object_id.get(tuple(int(v) for v in px))
                target = next((o for o in self.objects if o["objectId"] == oid), None)
            if target is None:
                return self._event(False, f"Object ID appears to be invalid: {kw}")
            if key not in target:
                return self._event(False, f"{target['objectId']} is not {key[2:]}able")
            if not self._visible(target)[0]:
                return self._event(False, f"{target['objectId']} is not visible")
            if target[key] == val:
                return self._event(False, f"can't {action}: already {val}")
            target[key] = val
            return self._event(True, "")
        return self._event(False, f"Invalid action: {action}")
