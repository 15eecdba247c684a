"""Object models built from MuJoCo primitives, one builder a type.

Each builder writes the MJCF of one object body (origin at the centre of its footprint, on its
support; +x is its front) and declares how its properties show: a joint that moves (is_open), a
geom whose colour changes or that appears (toggled, dirty, filled), a light that switches on.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = ["ObjectModel", "build_object", "Visual", "JointSwitch"]

RGBA = tuple[float, float, float, float]
HIDDEN: RGBA = (0.0, 0.0, 0.0, 0.0)


@dataclass
class Visual:
    """A geom whose colour shows a property (one colour for true, one for false)."""

    geom: str
    prop: str
    when_true: RGBA
    when_false: RGBA


@dataclass
class JointSwitch:
    """A joint whose position shows a property (open or shut)."""

    joint: str
    prop: str
    when_true: float
    when_false: float


@dataclass
class ObjectModel:
    """An object's MJCF body and the parts that show its properties."""

    xml: str  # the body's contents; the scene wraps them in a placed <body>
    half_extent: tuple[float, float, float]  # of the closed object, in its frame
    visuals: list[Visual] = field(default_factory=list)
    joints: list[JointSwitch] = field(default_factory=list)
    lights: list[tuple[str, str]] = field(default_factory=list)  # (light name, prop)


def _f(v) -> str:
    return " ".join(f"{x:.4g}" for x in v)


class _B:
    """A tiny MJCF writer for one object."""

    def __init__(self, name: str, rng: np.random.Generator) -> None:
        self.name, self.rng = name, rng
        self.parts: list[str] = []
        self.model = ObjectModel("", (0, 0, 0))
        self.n = 0

    def color(self, base: tuple[float, float, float], jitter: float = 0.12) -> RGBA:
        c = np.clip(np.array(base) + self.rng.uniform(-jitter, jitter, 3), 0, 1)
        return (float(c[0]), float(c[1]), float(c[2]), 1.0)

    def geom(self, kind: str, size, pos, rgba: RGBA, euler=(0, 0, 0), tag: str = "g", out: list | None = None) -> str:
        self.n += 1
        name = f"{self.name}_{tag}{self.n}"
        (self.parts if out is None else out).append(
            f'<geom name="{name}" type="{kind}" size="{_f(size)}" pos="{_f(pos)}" euler="{_f(euler)}" '
            f'rgba="{_f(rgba)}" contype="0" conaffinity="0"/>'
        )
        return name

    def visual(self, kind, size, pos, prop, when_true: RGBA, when_false: RGBA, euler=(0, 0, 0), out=None) -> str:
        g = self.geom(kind, size, pos, when_true, euler, tag="v", out=out)
        self.model.visuals.append(Visual(g, prop, when_true, when_false))
        return g

    def stains(
        self,
        prop: str,
        center,
        spread,
        z,
        n: int = 5,
        color=(0.35, 0.22, 0.08),
        r=(0.012, 0.03),
        normal: str = "z",
        out=None,
    ) -> None:
        for _ in range(n):
            dx, dy = self.rng.uniform(-1, 1, 2) * np.array(spread)
            rad = self.rng.uniform(*r)
            rgba = (float(color[0]), float(color[1]), float(color[2]), 1.0)
            if normal == "z":
                self.visual("cylinder", (rad, 0.002), (center[0] + dx, center[1] + dy, z), prop, rgba, HIDDEN, out=out)
            else:  # on a vertical face looking along +x
                self.visual(
                    "cylinder",
                    (rad, 0.002),
                    (z, center[0] + dx, center[1] + dy),
                    prop,
                    rgba,
                    HIDDEN,
                    euler=(0, 90, 0),
                    out=out,
                )

    def hinged(self, joint: str, prop: str, axis_pos, axis, open_angle: float, body_geoms: list[str]) -> None:
        self.parts.append(
            f'<body name="{self.name}_{joint}_b" pos="{_f(axis_pos)}">'
            f'<joint name="{self.name}_{joint}" type="hinge" axis="{_f(axis)}" range="-3.2 3.2"/>'
            + "".join(body_geoms)
            + "</body>"
        )
        self.model.joints.append(JointSwitch(f"{self.name}_{joint}", prop, open_angle, 0.0))

    def slider(self, joint: str, prop: str, axis, travel: float, body_geoms: list[str], pos=(0, 0, 0)) -> None:
        self.parts.append(
            f'<body name="{self.name}_{joint}_b" pos="{_f(pos)}">'
            f'<joint name="{self.name}_{joint}" type="slide" axis="{_f(axis)}" range="-3 3"/>'
            + "".join(body_geoms)
            + "</body>"
        )
        self.model.joints.append(JointSwitch(f"{self.name}_{joint}", prop, travel, 0.0))

    def light(self, pos, prop: str, color=(1.0, 0.85, 0.6)) -> None:
        ln = f"{self.name}_light"
        self.parts.append(
            f'<light name="{ln}" pos="{_f(pos)}" dir="0 0 -1" diffuse="{_f(color)}" '
            f'attenuation="1 0.3 0.6" castshadow="false" active="false"/>'
        )
        self.model.lights.append((ln, prop))

    def done(self, half_extent) -> ObjectModel:
        self.model.xml = "".join(self.parts)
        self.model.half_extent = tuple(float(x) for x in half_extent)  # type: ignore[assignment]
        return self.model


# --- shape families ---------------------------------------------------------------------------


def _carcass(b: _B, w: float, d: float, h: float, color: RGBA, z0: float = 0.0, t: float = 0.02) -> None:
    """An open-fronted box: back, sides, top, bottom (the front is the door)."""
    b.geom("box", (t, w, h), (-d + t, 0, z0 + h), color)
    b.geom("box", (d, t, h), (0, w - t, z0 + h), color)
    b.geom("box", (d, t, h), (0, -w + t, z0 + h), color)
    b.geom("box", (d, w, t), (0, 0, z0 + 2 * h - t), color)
    b.geom("box", (d, w, t), (0, 0, z0 + t), color)


def _door(b: _B, prop: str, w, d, h, color, z0=0.0, angle=-1.6, extra: list[str] | None = None) -> None:
    door: list[str] = []
    b.geom("box", (0.012, w, h), (0.012, -w, 0), color, out=door)
    b.geom("box", (0.015, 0.012, h * 0.25), (0.04, -2 * w + 0.06, 0), (0.8, 0.8, 0.82, 1), out=door)
    if extra:
        door.extend(extra)
    b.hinged("door", prop, (d, w, z0 + h), (0, 0, 1), angle, door)


def cabinet(b: _B):
    """The cabinet, from MuJoCo primitives; is_open shows in its parts."""
    w, d, h = b.rng.uniform(0.25, 0.4), 0.25, b.rng.uniform(0.3, 0.45)
    col = b.color((0.55, 0.4, 0.25))
    _carcass(b, w, d, h, col)
    b.geom("box", (d * 0.9, w * 0.9, 0.01), (0, 0, h), b.color((0.5, 0.35, 0.2)))  # shelf
    b.geom("box", (0.06, 0.05, 0.08), (-0.1, 0.1, h + 0.1), b.color((0.8, 0.2, 0.2)))  # something inside
    _door(b, "is_open", w, d, h, b.color((0.6, 0.45, 0.3)))
    return (d, w, h), 0.0


def fridge(b: _B):
    """The fridge, from MuJoCo primitives; is_open shows in its parts."""
    w, d, h = 0.35, 0.33, b.rng.uniform(0.8, 0.95)
    col = b.color((0.9, 0.9, 0.92), 0.05)
    _carcass(b, w, d, h, col)
    b.geom("box", (d * 0.9, w * 0.9, 0.01), (0, 0, h), (0.85, 0.9, 0.95, 1))
    b.geom("box", (d * 0.9, w * 0.9, 0.01), (0, 0, h * 1.5), (0.85, 0.9, 0.95, 1))
    b.geom("box", (0.05, 0.05, 0.1), (-0.1, 0.1, h * 1.5 + 0.11), b.color((0.2, 0.6, 0.2)))
    b.geom("box", (0.04, 0.07, 0.04), (-0.1, -0.12, h + 0.05), b.color((0.9, 0.7, 0.1)))
    _door(b, "is_open", w, d, h, col, angle=-1.7)
    return (d, w, h), 0.0


def microwave(b: _B):
    """The microwave, from MuJoCo primitives; is_open, toggled show in its parts."""
    w, d, h = 0.24, 0.18, 0.14
    col = b.color((0.25, 0.25, 0.27), 0.06)
    _carcass(b, w, d, h, col)
    b.visual("box", (d * 0.8, w * 0.8, 0.004), (0, 0, 0.045), "toggled", (1.0, 0.9, 0.45, 1), (0.2, 0.2, 0.2, 1))
    b.visual(
        "box",
        (0.03, w * 0.35, 0.004),
        (d - 0.035, w * 0.5, 2 * h + 0.003),
        "toggled",
        (0.3, 1.0, 0.4, 1),
        (0.08, 0.08, 0.08, 1),
    )  # the display on top
    window: list = []
    b.visual(
        "box",
        (0.004, w * 0.6, h * 0.6),
        (0.03, -w * 0.8, 0),
        "toggled",
        (1.0, 0.85, 0.4, 1),
        (0.05, 0.05, 0.06, 1),
        out=window,
    )
    _door(b, "is_open", w, d, h, col, extra=window)
    return (d, w, h), 0.0


def drawer(b: _B):
    """The drawer, from MuJoCo primitives; is_open shows in its parts."""
    w, d, h = b.rng.uniform(0.25, 0.4), 0.25, b.rng.uniform(0.25, 0.4)
    col = b.color((0.5, 0.36, 0.22))
    b.geom("box", (0.02, w, h), (-d + 0.02, 0, h), col)
    b.geom("box", (d, 0.02, h), (0, w - 0.02, h), col)
    b.geom("box", (d, 0.02, h), (0, -w + 0.02, h), col)
    b.geom("box", (d, w, 0.02), (0, 0, 2 * h - 0.02), col)
    b.geom("box", (d, w, 0.02), (0, 0, 0.02), col)
    tray: list = []
    dh = h * 0.8
    b.geom("box", (0.015, w - 0.03, dh), (d - 0.015, 0, h), b.color((0.6, 0.45, 0.3)), out=tray)
    b.geom("box", (0.04, 0.06, 0.012), (d + 0.03, 0, h + dh * 0.4), (0.85, 0.85, 0.85, 1), out=tray)
    b.geom("box", (d - 0.04, w - 0.04, 0.01), (0, 0, h - dh + 0.02), (0.4, 0.3, 0.2, 1), out=tray)
    b.geom("box", (0.05, 0.08, 0.03), (0.05, 0.0, h - dh + 0.06), b.color((0.2, 0.3, 0.8)), out=tray)
    b.slider("slide", "is_open", (1, 0, 0), 0.32, tray)
    return (d, w, h), 0.0


def box(b: _B):
    """The box, from MuJoCo primitives; is_open shows in its parts."""
    s = b.rng.uniform(0.15, 0.22)
    col = b.color((0.7, 0.55, 0.35))
    _carcass(b, s, s, s * 0.6, col, t=0.01)
    b.geom("box", (s * 0.4, s * 0.4, 0.05), (0, 0, 0.07), b.color((0.2, 0.5, 0.8)))
    lid: list = []
    b.geom("box", (s, s, 0.01), (s, 0, 0), b.color((0.65, 0.5, 0.3)), out=lid)
    b.hinged("lid", "is_open", (-s, 0, 1.2 * s + 0.005), (0, 1, 0), -1.9, lid)
    return (s, s, s * 0.6), 0.0


def toilet(b: _B):
    """The toilet, from MuJoCo primitives; is_open shows in its parts."""
    white = b.color((0.95, 0.95, 0.95), 0.03)
    b.geom("box", (0.1, 0.18, 0.2), (-0.2, 0, 0.35), white)  # tank
    b.geom("cylinder", (0.17, 0.2), (0.05, 0, 0.2), white)
    b.geom("cylinder", (0.14, 0.005), (0.05, 0, 0.405), (0.5, 0.7, 0.85, 1))  # water
    lid: list = []
    b.geom("cylinder", (0.175, 0.012), (0.2, 0, 0), b.color((0.9, 0.9, 0.92), 0.03), out=lid)
    b.hinged("lid", "is_open", (-0.15, 0, 0.42), (0, 1, 0), -1.6, lid)
    return (0.3, 0.18, 0.3), 0.0


def laptop(b: _B):
    """The laptop, from MuJoCo primitives; is_open, toggled show in its parts."""
    w, d = 0.17, 0.12
    col = b.color((0.3, 0.3, 0.33), 0.08)
    b.geom("box", (d, w, 0.01), (0, 0, 0.01), col)
    b.geom("box", (d * 0.7, w * 0.85, 0.002), (0.01, 0, 0.021), (0.1, 0.1, 0.1, 1))  # keys
    lid: list = []
    b.geom("box", (d, w, 0.007), (d, 0, 0), col, out=lid)
    b.visual(
        "box",
        (d * 0.85, w * 0.85, 0.002),
        (d, 0, -0.008),
        "toggled",
        b.color((0.3, 0.6, 1.0), 0.1),
        (0.03, 0.03, 0.04, 1),
        out=lid,
    )
    # closed: lid lies on the base, screen down; open: swung up behind
    b.hinged("lid", "is_open", (-d, 0, 0.028), (0, 1, 0), -1.85, lid)
    # the closed lid covers the screen, so 'toggled' shows only when open (as in a house)
    return (d, w, 0.03), 0.0


def book(b: _B):
    """The book, from MuJoCo primitives; is_open shows in its parts."""
    w, d, t = 0.1, 0.07, 0.02
    col = b.color(tuple(b.rng.uniform(0.1, 0.9, 3)), 0.0)
    b.geom("box", (d, w, t), (0, 0, t), (0.95, 0.93, 0.85, 1))  # pages
    b.geom("box", (d, w, 0.003), (0, 0, 0.003), col)
    b.geom("box", (0.004, w, t), (-d, 0, t), col)
    cover: list = []
    b.geom("box", (d, w, 0.003), (d, 0, 0), col, out=cover)
    b.hinged("cover", "is_open", (-d, 0, 2 * t + 0.003), (0, 1, 0), -3.0, cover)
    return (d, w, t), 0.0


def showerdoor(b: _B):
    """The showerdoor, from MuJoCo primitives; is_open shows in its parts."""
    w, h = 0.4, 0.9
    frame = b.color((0.7, 0.7, 0.72), 0.05)
    b.geom("box", (0.02, 0.02, h), (0, w, h), frame)
    b.geom("box", (0.3, 0.02, 0.02), (-0.3, w, 0.02), frame)
    panel: list = []
    b.geom("box", (0.01, w, h * 0.95), (0, -w, 0), (0.7, 0.85, 0.9, 0.45), out=panel)
    b.geom("box", (0.012, w, 0.015), (0, -w, h * 0.95), frame, out=panel)
    b.hinged("door", "is_open", (0, w, h), (0, 0, 1), -1.4, panel)
    return (0.3, w, h), 0.0


def showercurtain(b: _B):
    """The showercurtain, from MuJoCo primitives; is_open shows in its parts."""
    w, h = 0.45, 0.8
    col = b.color(tuple(b.rng.uniform(0.3, 0.95, 3)), 0.0)
    b.geom("cylinder", (0.012, w + 0.05), (0, 0, 0), (0.8, 0.8, 0.8, 1), euler=(90, 0, 0))  # rail
    curtain: list = []
    for k in range(6):
        b.geom("box", (0.01 + 0.015 * (k % 2), w / 6, h), (0.0, -w + (2 * k + 1) * w / 6, -h), col, out=curtain)
    b.slider("slide", "is_open", (0, 1, 0), 0.7, curtain)
    return (0.05, w, h), 0.0


def television(b: _B):
    """The television, from MuJoCo primitives; toggled shows in its parts."""
    w, h = b.rng.uniform(0.3, 0.45), 0.2
    b.geom("box", (0.05, 0.08, 0.01), (0, 0, 0.01), (0.1, 0.1, 0.1, 1))
    b.geom("box", (0.01, 0.02, 0.05), (0, 0, 0.06), (0.1, 0.1, 0.1, 1))
    b.geom("box", (0.02, w, h), (0, 0, 0.11 + h), (0.08, 0.08, 0.09, 1))
    tint = b.color(tuple(b.rng.uniform(0.2, 1.0, 3)), 0.0)
    b.visual("box", (0.003, w * 0.93, h * 0.9), (0.021, 0, 0.11 + h), "toggled", tint, (0.02, 0.02, 0.025, 1))
    b.visual(
        "box",
        (0.004, w * 0.3, h * 0.25),
        (0.025, w * 0.3, 0.11 + h * 1.2),
        "toggled",
        b.color((1.0, 1.0, 0.6), 0.0),
        HIDDEN,
    )
    return (0.05, w, 0.11 + h), 0.0


def desktop(b: _B):
    """The desktop, from MuJoCo primitives; toggled shows in its parts."""
    w, h = 0.22, 0.15
    b.geom("box", (0.05, 0.07, 0.008), (0, 0, 0.008), (0.2, 0.2, 0.22, 1))
    b.geom("box", (0.01, 0.015, 0.06), (-0.01, 0, 0.07), (0.2, 0.2, 0.22, 1))
    b.geom("box", (0.015, w, h), (0, 0, 0.13 + h), (0.15, 0.15, 0.17, 1))
    b.visual(
        "box",
        (0.002, w * 0.9, h * 0.88),
        (0.016, 0, 0.13 + h),
        "toggled",
        b.color((0.2, 0.8, 0.5), 0.15),
        (0.03, 0.03, 0.035, 1),
    )
    b.geom("box", (0.06, 0.18, 0.008), (0.15, 0, 0.008), (0.1, 0.1, 0.1, 1))  # keyboard
    return (0.1, w, 0.13 + h), 0.0


def cellphone(b: _B):
    """The cellphone, from MuJoCo primitives; toggled shows in its parts."""
    b.geom("box", (0.035, 0.07, 0.006), (0, 0, 0.006), b.color((0.15, 0.15, 0.18), 0.1))
    b.visual(
        "box", (0.031, 0.064, 0.001), (0, 0, 0.0125), "toggled", b.color((0.5, 0.75, 1.0), 0.1), (0.02, 0.02, 0.02, 1)
    )
    return (0.035, 0.07, 0.006), 0.0


def candle(b: _B):
    """The candle, from MuJoCo primitives; toggled shows in its parts."""
    r, h = b.rng.uniform(0.025, 0.04), b.rng.uniform(0.05, 0.1)
    b.geom("cylinder", (r, h), (0, 0, h), b.color((0.95, 0.92, 0.8), 0.05))
    b.geom("cylinder", (0.002, 0.008), (0, 0, 2 * h + 0.008), (0.1, 0.1, 0.1, 1))
    b.visual("ellipsoid", (0.008, 0.008, 0.02), (0, 0, 2 * h + 0.03), "toggled", (1.0, 0.7, 0.1, 1), HIDDEN)
    b.light((0, 0, 2 * h + 0.1), "toggled", (1.0, 0.7, 0.3))
    return (r, r, h + 0.03), 0.0


def desklamp(b: _B):
    """The desklamp, from MuJoCo primitives; toggled shows in its parts."""
    col = b.color((0.2, 0.3, 0.5), 0.2)
    b.geom("cylinder", (0.06, 0.01), (0, 0, 0.01), col)
    b.geom("cylinder", (0.008, 0.15), (0, 0, 0.16), col)
    b.geom("cylinder", (0.07, 0.05), (0.02, 0, 0.33), col)
    b.visual("cylinder", (0.055, 0.005), (0.02, 0, 0.278), "toggled", (1.0, 0.95, 0.6, 1), (0.35, 0.35, 0.3, 1))
    b.visual("sphere", (0.03,), (0.02, 0, 0.3), "toggled", (1.0, 0.95, 0.7, 1), (0.5, 0.5, 0.45, 1))
    b.light((0.02, 0, 0.25), "toggled")
    return (0.07, 0.07, 0.19), 0.0


def floorlamp(b: _B):
    """The floorlamp, from MuJoCo primitives; toggled shows in its parts."""
    col = b.color((0.15, 0.15, 0.15), 0.1)
    b.geom("cylinder", (0.14, 0.015), (0, 0, 0.015), col)
    b.geom("cylinder", (0.012, 0.7), (0, 0, 0.72), col)
    shade = b.color((0.9, 0.85, 0.7), 0.08)
    b.visual(
        "cylinder",
        (0.16, 0.12),
        (0, 0, 1.5),
        "toggled",
        (1.0, 0.95, 0.65, 1),
        (shade[0] * 0.6, shade[1] * 0.6, shade[2] * 0.6, 1),
    )
    b.light((0, 0, 1.3), "toggled")
    return (0.16, 0.16, 0.81), 0.0


def faucet(b: _B):
    """The faucet, from MuJoCo primitives; toggled shows in its parts."""
    metal = (0.75, 0.75, 0.78, 1)
    b.geom("box", (0.18, 0.25, 0.02), (0.05, 0, 0.02), (0.9, 0.9, 0.92, 1))  # basin rim
    b.geom("box", (0.15, 0.22, 0.005), (0.05, 0, 0.026), (0.6, 0.62, 0.65, 1))
    b.geom("cylinder", (0.015, 0.12), (-0.1, 0, 0.14), metal)
    b.geom("cylinder", (0.012, 0.06), (-0.05, 0, 0.25), metal, euler=(0, 90, 0))
    b.visual("cylinder", (0.008, 0.11), (0.0, 0, 0.14), "toggled", (0.55, 0.75, 1.0, 1), HIDDEN)
    b.visual("cylinder", (0.05, 0.003), (0.0, 0, 0.03), "toggled", (0.55, 0.75, 1.0, 1), HIDDEN)
    return (0.18, 0.25, 0.14), 0.0


def showerhead(b: _B):
    """The showerhead, from MuJoCo primitives; toggled shows in its parts."""
    metal = (0.75, 0.75, 0.78, 1)
    b.geom("cylinder", (0.012, 0.1), (0.1, 0, 0), metal, euler=(0, 90, 0))
    b.geom("cylinder", (0.06, 0.015), (0.2, 0, -0.02), metal)
    for k in range(5):
        dy = (k - 2) * 0.02
        b.visual("cylinder", (0.004, 0.3), (0.2 + 0.01 * (k % 2), dy, -0.34), "toggled", (0.6, 0.8, 1.0, 0.9), HIDDEN)
    return (0.2, 0.06, 0.05), 0.0


def coffeemachine(b: _B):
    """The coffeemachine, from MuJoCo primitives; toggled shows in its parts."""
    col = b.color((0.15, 0.15, 0.17), 0.08)
    b.geom("box", (0.12, 0.1, 0.03), (0, 0, 0.03), col)
    b.geom("box", (0.05, 0.1, 0.17), (-0.07, 0, 0.2), col)
    b.geom("box", (0.1, 0.1, 0.04), (0.0, 0, 0.33), col)
    b.geom("cylinder", (0.035, 0.04), (0.06, 0, 0.1), (0.9, 0.9, 0.9, 1))  # cup
    b.visual("sphere", (0.015,), (0.1, 0.05, 0.33), "toggled", (0.1, 1.0, 0.2, 1), (0.15, 0.05, 0.05, 1))
    b.visual("cylinder", (0.006, 0.07), (0.06, 0, 0.22), "toggled", (0.35, 0.2, 0.08, 1), HIDDEN)
    return (0.12, 0.1, 0.19), 0.0


def toaster(b: _B):
    """The toaster, from MuJoCo primitives; toggled shows in its parts."""
    col = b.color((0.75, 0.75, 0.78), 0.15)
    b.geom("box", (0.08, 0.13, 0.09), (0, 0, 0.09), col)
    for dy in (-0.05, 0.05):
        b.visual("box", (0.05, 0.015, 0.002), (0, dy, 0.181), "toggled", (1.0, 0.35, 0.05, 1), (0.1, 0.1, 0.1, 1))
    b.visual("box", (0.004, 0.03, 0.015), (0.081, 0.08, 0.05), "toggled", (1.0, 0.3, 0.1, 1), (0.3, 0.3, 0.3, 1))
    return (0.08, 0.13, 0.09), 0.0


def _vessel(
    b: _B,
    r: float,
    h: float,
    color: RGBA,
    liquid: RGBA | None,
    handle: bool = False,
    stains: bool = True,
    wall: float = 0.006,
) -> None:
    """An open cylinder: a floor and a ring of wall staves, liquid inside, stains on the floor."""
    b.geom("cylinder", (r, 0.004), (0, 0, 0.004), color)
    n = 14
    for k in range(n):
        a = 2 * np.pi * k / n
        b.geom(
            "box",
            (wall, r * np.pi / n * 1.1, h),
            (r * np.cos(a), r * np.sin(a), h),
            color,
            euler=(0, 0, float(np.degrees(a))),
        )
    if handle:
        b.geom("box", (0.012, 0.006, h * 0.6), (0, -r - 0.015, h), color)
    if liquid is not None:  # the surface stands just below the rim, so it shows from a person's height
        b.visual("cylinder", (r * 0.92, h * 0.85), (0, 0, h * 0.95), "filled", liquid, HIDDEN)
    if stains:
        b.stains("dirty", (0, 0), (r * 0.5, r * 0.5), 0.0095, n=4, r=(r * 0.15, r * 0.3))
        for k in range(6):  # smudges on the outside, all around, so that some face any viewer
            a = 2 * np.pi * (k + b.rng.uniform(-0.2, 0.2)) / 6
            b.visual(
                "box",
                (0.002, r * 0.4, h * 0.3),
                ((r + wall + 0.001) * np.cos(a), (r + wall + 0.001) * np.sin(a), h * b.rng.uniform(0.7, 1.3)),
                "dirty",
                (0.25, 0.15, 0.05, 1),
                HIDDEN,
                euler=(0, 0, float(np.degrees(a))),
            )


def cup(b: _B):
    """The cup, from MuJoCo primitives; dirty, filled show in its parts."""
    r, h = 0.04, 0.055
    _vessel(b, r, h, (0.85, 0.92, 0.95, 0.5), (0.9, 0.5, 0.1, 1))
    return (r, r, h), 0.0


def mug(b: _B):
    """The mug, from MuJoCo primitives; dirty, filled show in its parts."""
    r, h = 0.045, 0.05
    _vessel(b, r, h, b.color(tuple(b.rng.uniform(0.2, 0.9, 3)), 0.0), (0.3, 0.18, 0.08, 1), handle=True)
    return (r, r, h), 0.0


def bowl(b: _B):
    """The bowl, from MuJoCo primitives; dirty, filled show in its parts."""
    r, h = 0.07, 0.03
    _vessel(b, r, h, b.color((0.9, 0.9, 0.85), 0.1), (0.95, 0.9, 0.75, 1))
    return (r, r, h), 0.0


def pot(b: _B):
    """The pot, from MuJoCo primitives; dirty, filled show in its parts."""
    r, h = 0.1, 0.06
    _vessel(b, r, h, b.color((0.55, 0.55, 0.58), 0.08), (0.5, 0.65, 0.85, 1), handle=True)
    return (r, r, h), 0.0


def pan(b: _B):
    """The pan, from MuJoCo primitives; dirty shows in its parts."""
    r = 0.11
    col = b.color((0.15, 0.15, 0.15), 0.05)
    b.geom("cylinder", (r, 0.008), (0, 0, 0.008), col)
    b.geom("box", (0.12, 0.015, 0.006), (0, -r - 0.11, 0.015), (0.1, 0.08, 0.05, 1), euler=(0, 0, 90))
    b.stains("dirty", (0, 0), (r * 0.6, r * 0.6), 0.0165, n=6, color=(0.55, 0.4, 0.15), r=(0.012, 0.03))
    return (r, r + 0.2, 0.01), 0.0


def plate(b: _B):
    """The plate, from MuJoCo primitives; dirty shows in its parts."""
    r = 0.1
    b.geom("cylinder", (r, 0.006), (0, 0, 0.006), b.color((0.95, 0.95, 0.95), 0.05))
    b.stains("dirty", (0, 0), (r * 0.6, r * 0.6), 0.0125, n=6, color=(0.6, 0.3, 0.1), r=(0.01, 0.03))
    return (r, r, 0.006), 0.0


def bottle(b: _B):
    """The bottle, from MuJoCo primitives; filled shows in its parts."""
    r, h = 0.03, 0.1
    glass = (0.6, 0.85, 0.7, 0.35)
    b.geom("cylinder", (r, h), (0, 0, h), glass)
    b.geom("cylinder", (0.012, 0.03), (0, 0, 2 * h + 0.03), glass)
    b.visual("cylinder", (r * 0.9, h * 0.75), (0, 0, h * 0.78), "filled", (0.15, 0.35, 0.9, 1), HIDDEN)
    return (r, r, h + 0.03), 0.0


def kettle(b: _B):
    """The kettle, from MuJoCo primitives; filled shows in its parts."""
    r, h = 0.08, 0.09
    col = b.color((0.7, 0.7, 0.72), 0.15)
    b.geom("cylinder", (r, h), (0, 0, h), col)
    b.geom("cylinder", (r * 0.5, 0.01), (0, 0, 2 * h + 0.01), col)
    b.geom("box", (0.01, 0.02, 0.06), (-r - 0.02, 0, h * 1.2), (0.1, 0.1, 0.1, 1))
    b.geom("cylinder", (0.012, 0.05), (r + 0.03, 0, h * 1.1), col, euler=(0, 50, 0))
    # water would be inside the opaque body: not visible from outside, as in the paper
    return (r, r, h), 0.0


def houseplant(b: _B):
    """The houseplant, from MuJoCo primitives; filled shows in its parts."""
    r, h = 0.1, 0.1
    pot_col = b.color((0.7, 0.35, 0.2), 0.1)
    b.geom("cylinder", (r, h), (0, 0, h), pot_col)
    b.visual(
        "cylinder", (r * 0.92, 0.004), (0, 0, 2 * h + 0.002), "filled", (0.16, 0.1, 0.05, 1), (0.62, 0.48, 0.32, 1)
    )
    for k in range(5):
        a = 2 * np.pi * k / 5 + b.rng.uniform(-0.3, 0.3)
        b.geom(
            "ellipsoid",
            (0.03, 0.05, 0.12),
            (0.05 * np.cos(a), 0.05 * np.sin(a), 2 * h + 0.12),
            b.color((0.2, 0.55, 0.2), 0.1),
            euler=(float(np.degrees(a)), 20, 0),
        )
    b.visual("box", (0.08, 0.08, 0.003), (r + 0.08, 0, 0.003), "filled", (0.2, 0.3, 0.6, 0.8), HIDDEN)
    return (r, r, h), 0.0


def bed(b: _B):
    """The bed, from MuJoCo primitives; dirty shows in its parts."""
    w, d = b.rng.uniform(0.45, 0.6), b.rng.uniform(0.9, 1.0)
    frame = b.color((0.4, 0.28, 0.18))
    b.geom("box", (d, w, 0.12), (0, 0, 0.12), frame)
    b.geom("box", (0.04, w, 0.35), (-d + 0.04, 0, 0.35), frame)
    sheet = b.color(tuple(b.rng.uniform(0.6, 0.95, 3)), 0.0)
    b.geom("box", (d * 0.98, w * 0.98, 0.07), (0, 0, 0.31), sheet)
    b.geom("box", (0.12, w * 0.7, 0.05), (-d + 0.2, 0, 0.42), (0.97, 0.97, 0.97, 1))
    b.stains("dirty", (0.15, 0), (d * 0.55, w * 0.7), 0.382, n=9, color=(0.45, 0.35, 0.15), r=(0.03, 0.08))
    return (d, w, 0.25), 0.0


def cloth(b: _B):
    """The cloth, from MuJoCo primitives; dirty shows in its parts."""
    w, d = b.rng.uniform(0.12, 0.2), b.rng.uniform(0.12, 0.2)
    col = b.color(tuple(b.rng.uniform(0.3, 0.95, 3)), 0.0)
    b.geom("box", (d, w, 0.006), (0, 0, 0.006), col)
    b.geom("box", (d * 0.5, w * 0.9, 0.004), (d * 0.3, 0, 0.015), col, euler=(0, 4, 0))
    b.stains("dirty", (0, 0), (d * 0.6, w * 0.6), 0.0205, n=6, color=(0.3, 0.25, 0.15), r=(0.01, 0.035))
    return (d, w, 0.012), 0.0


def mirror(b: _B):
    """The mirror, from MuJoCo primitives; dirty shows in its parts."""
    w, h = b.rng.uniform(0.2, 0.3), b.rng.uniform(0.25, 0.35)
    b.geom("box", (0.015, w + 0.02, h + 0.02), (0.015, 0, 0), b.color((0.4, 0.3, 0.2)))
    b.geom("box", (0.002, w, h), (0.032, 0, 0), (0.8, 0.88, 0.92, 1))
    b.stains("dirty", (0, 0), (w * 0.7, h * 0.7), 0.0345, n=8, color=(0.45, 0.42, 0.35), r=(0.015, 0.04), normal="x")
    return (0.035, w + 0.02, h + 0.02), 0.0


BUILDERS: dict[str, Callable[[_B], tuple]] = {
    f.__name__: f
    for f in [
        bed,
        book,
        bottle,
        bowl,
        box,
        cabinet,
        candle,
        cellphone,
        cloth,
        coffeemachine,
        cup,
        desklamp,
        desktop,
        drawer,
        faucet,
        floorlamp,
        fridge,
        houseplant,
        kettle,
        laptop,
        microwave,
        mirror,
        mug,
        pan,
        plate,
        pot,
        showercurtain,
        showerdoor,
        showerhead,
        television,
        toaster,
        toilet,
    ]
}


def build_object(name: str, type_: str, rng: np.random.Generator) -> ObjectModel:
    """The model of an object of a type, its sizes and colours drawn from ``rng``."""
    b = _B(name, rng)
    half, _ = BUILDERS[type_](b)
    return b.done(half)
