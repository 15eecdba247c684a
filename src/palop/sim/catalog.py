"""What the house holds: the 32 object types, their properties, where they stand, which rooms.

Pure data, no MuJoCo: the scene generator and the tests read it.
"""

from __future__ import annotations

__all__ = ["PROPERTIES", "TYPE_PROPERTIES", "ROOM_KINDS", "ROOM_TYPES", "PLACEMENT", "TYPES", "ACTIONS"]

PROPERTIES = ("is_open", "toggled", "dirty", "filled")

TYPE_PROPERTIES: dict[str, tuple[str, ...]] = {
    "bed": ("dirty",),
    "book": ("is_open",),
    "bottle": ("filled",),
    "bowl": ("dirty", "filled"),
    "box": ("is_open",),
    "cabinet": ("is_open",),
    "candle": ("toggled",),
    "cellphone": ("toggled",),
    "cloth": ("dirty",),
    "coffeemachine": ("toggled",),
    "cup": ("dirty", "filled"),
    "desklamp": ("toggled",),
    "desktop": ("toggled",),
    "drawer": ("is_open",),
    "faucet": ("toggled",),
    "floorlamp": ("toggled",),
    "fridge": ("is_open",),
    "houseplant": ("filled",),
    "kettle": ("filled",),
    "laptop": ("is_open", "toggled"),
    "microwave": ("is_open", "toggled"),
    "mirror": ("dirty",),
    "mug": ("dirty", "filled"),
    "pan": ("dirty",),
    "plate": ("dirty",),
    "pot": ("dirty", "filled"),
    "showercurtain": ("is_open",),
    "showerdoor": ("is_open",),
    "showerhead": ("toggled",),
    "television": ("toggled",),
    "toaster": ("toggled",),
    "toilet": ("is_open",),
}
TYPES = tuple(sorted(TYPE_PROPERTIES))

# AI2-THOR's action names for setting and unsetting each property
ACTIONS: dict[str, tuple[str, str]] = {
    "is_open": ("OpenObject", "CloseObject"),
    "toggled": ("ToggleObjectOn", "ToggleObjectOff"),
    "dirty": ("DirtyObject", "CleanObject"),
    "filled": ("FillObjectWithLiquid", "EmptyLiquidFromObject"),
}

ROOM_KINDS = ("kitchen", "livingroom", "bedroom", "bathroom")

# types each room kind holds (required first; optional ones are drawn by the seed)
ROOM_TYPES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "kitchen": (
        (
            "fridge",
            "cabinet",
            "drawer",
            "microwave",
            "coffeemachine",
            "toaster",
            "faucet",
            "pot",
            "pan",
            "bowl",
            "cup",
            "mug",
            "plate",
            "kettle",
            "bottle",
        ),
        ("houseplant", "cloth", "cellphone", "book", "candle"),
    ),
    "livingroom": (
        ("television", "floorlamp", "box", "book", "laptop", "houseplant", "cabinet", "drawer"),
        ("candle", "cellphone", "mug", "cup", "bowl", "plate", "desklamp", "bottle"),
    ),
    "bedroom": (
        ("bed", "desklamp", "desktop", "laptop", "book", "cellphone", "mirror", "drawer", "cloth"),
        ("mug", "box", "candle", "houseplant", "bottle", "cup", "television"),
    ),
    "bathroom": (
        ("toilet", "showercurtain", "showerdoor", "showerhead", "faucet", "mirror", "cloth", "cabinet"),
        ("candle", "drawer", "houseplant", "bottle", "cup"),
    ),
}

# where a type stands: 'floor', 'wall' (against a wall, on the floor), 'surface' (on furniture),
# 'wallmount' (on a wall, above the floor)
PLACEMENT: dict[str, str] = {
    "bed": "wall",
    "fridge": "wall",
    "cabinet": "wall",
    "drawer": "wall",
    "toilet": "wall",
    "showercurtain": "wallmount",
    "showerdoor": "wall",
    "showerhead": "wallmount",
    "mirror": "wallmount",
    "floorlamp": "floor",
    "houseplant": "floor",
    "television": "surface",
    "box": "floor",
}
for _t in TYPES:
    PLACEMENT.setdefault(_t, "surface")
