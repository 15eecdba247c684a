"""How an agent moves and sees in palop's own worlds (the MuJoCo household and the grid world).

AI2-THOR's moves: 0.25 m steps ahead, back, left and right of the heading, turns and looks in
degrees (30 by default), a teleport, a pass. The camera is a pinhole at the agent's position and a
fixed height, OpenCV convention (x right, y down, z forward) in a z-up world; yaw is counter-clockwise
from +x, the horizon positive looking down (-30 to 60 degrees). Pure numpy: no MuJoCo here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

__all__ = ["MOVES", "intrinsics", "camera_to_world", "move", "free_cells", "start_pose"]

# the low-level moves of every palop world and of AI2-THOR (its names): the agent navigates with them
NAVIGATION = ("MoveAhead", "MoveBack", "MoveLeft", "MoveRight", "RotateLeft", "RotateRight", "LookUp", "LookDown")
MOVES = NAVIGATION + ("Teleport", "Pass")  # with the simulators' own: a teleport, a pass


@dataclass
class WorldSettings:
    """The settings palop's worlds share, by AI2-THOR's names; each world sets its own defaults."""

    width: int = 224
    height: int = 224
    fieldOfView: float = 90.0
    visibilityDistance: float = 1.5
    gridSize: float = 0.25
    rotateStepDegrees: float = 30.0
    horizonStepDegrees: float = 30.0
    cameraHeight: float = 1.5
    agentRadius: float = 0.2
    minVisiblePixels: int = 20

    MAX_SIDE: ClassVar[int] = 4096  # pixels

    def validate(self) -> None:
        """Raise ConfigError naming the setting that is out of range (finite numbers, sane sizes)."""
        from ..errors import ConfigError

        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                if f.type in ("int", "float"):
                    raise ConfigError(f"{f.name} must be a number, got {v!r}")
                continue
            if not math.isfinite(v):
                raise ConfigError(f"{f.name} must be a finite number, got {v!r}")
        side = self.MAX_SIDE
        if not (16 <= self.width <= side and 16 <= self.height <= side):
            raise ConfigError(f"width/height must be 16..{side} pixels, got {self.width}x{self.height}")
        if not 10 <= self.fieldOfView <= 170:
            raise ConfigError(f"fieldOfView must be 10..170 degrees, got {self.fieldOfView}")
        if not (0.05 <= self.gridSize <= 5 and 0 < self.rotateStepDegrees <= 180 and 0 < self.horizonStepDegrees <= 90):
            raise ConfigError(
                "gridSize must be 0.05..5 m and rotateStepDegrees 0..180, horizonStepDegrees 0..90, got "
                f"{self.gridSize}, {self.rotateStepDegrees}, {self.horizonStepDegrees}"
            )
        if not (0 < self.visibilityDistance <= 100 and 0.1 <= self.cameraHeight <= 3 and 0 <= self.agentRadius <= 1):
            raise ConfigError(
                "visibilityDistance must be 0..100 m, cameraHeight 0.1..3 m and agentRadius 0..1 m, got "
                f"{self.visibilityDistance}, {self.cameraHeight}, {self.agentRadius}"
            )
        if self.minVisiblePixels < 0:
            raise ConfigError(f"minVisiblePixels must be 0 or more, got {self.minVisiblePixels}")


def intrinsics(width: int, height: int, fov: float) -> np.ndarray:
    """The pinhole camera matrix K for a vertical field of view ``fov`` (degrees)."""
    f = (height / 2) / math.tan(math.radians(fov) / 2)
    return np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1]])


def camera_to_world(pose: np.ndarray, height: float) -> np.ndarray:
    """The camera's 4x4 pose for the agent's (x, y, yaw, horizon), OpenCV convention."""
    x, y, yaw, hor = pose
    yr, pr = math.radians(yaw), math.radians(-hor)
    fwd = np.array([math.cos(pr) * math.cos(yr), math.cos(pr) * math.sin(yr), math.sin(pr)])
    right = np.cross(fwd, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, np.cross(fwd, right), fwd, (x, y, height)
    return T


def move(
    pose: np.ndarray, action: str, kw: dict[str, Any], cfg: Any, free: Callable[[float, float], bool]
) -> tuple[bool, str]:
    """Carry out a move of :data:`MOVES` on ``pose`` in place; returns (success, error).

    ``cfg`` has AI2-THOR's ``gridSize``, ``rotateStepDegrees`` and ``horizonStepDegrees``; ``free(x, y)``
    says whether the agent fits somewhere.
    """
    x, y, yaw, hor = (float(v) for v in pose)
    if action in ("MoveAhead", "MoveBack", "MoveLeft", "MoveRight"):
        ang = math.radians(yaw + {"MoveAhead": 0, "MoveBack": 180, "MoveLeft": 90, "MoveRight": -90}[action])
        nx, ny = x + cfg.gridSize * math.cos(ang), y + cfg.gridSize * math.sin(ang)
        if not free(nx, ny):
            return False, "blocked: something is in the way"
        pose[:2] = nx, ny
        return True, ""
    if action in ("RotateLeft", "RotateRight"):
        step = float(kw.get("degrees", cfg.rotateStepDegrees))
        pose[2] = (yaw + (step if action == "RotateLeft" else -step)) % 360
        return True, ""
    if action in ("LookUp", "LookDown"):
        nh = hor + float(kw.get("degrees", cfg.horizonStepDegrees)) * (1 if action == "LookDown" else -1)
        if not -30 <= nh <= 60:
            return False, "cannot look further " + ("up" if action == "LookUp" else "down")
        pose[3] = nh
        return True, ""
    if action == "Teleport":
        pos = kw.get("position", {})
        nx, ny = float(pos.get("x", x)), float(pos.get("y", y))
        if not free(nx, ny):
            return False, "cannot teleport there: not free"
        pose[:] = nx, ny, float(kw.get("rotation", yaw)) % 360, float(kw.get("horizon", hor))
        return True, ""
    if action == "Pass":
        return True, ""
    raise ValueError(f"not a move: {action!r}")


def free_cells(
    size: tuple[float, float], grid: float, free: Callable[[float, float], bool]
) -> tuple[list[tuple[float, float]], set[int]]:
    """The free cells of a room's lattice (``grid`` apart, one step in from the walls), and the
    indices of those in its largest 4-connected region.

    Furniture can close off a pocket of free cells (livingroom_25 has one of 10 cells beside 191);
    an agent started in it can never get out.
    """
    w, d = size
    xs = np.arange(-w / 2 + grid, w / 2 - grid / 2, grid)
    ys = np.arange(-d / 2 + grid, d / 2 - grid / 2, grid)
    cells: list[tuple[float, float]] = []
    at: dict[tuple[int, int], int] = {}
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            if free(float(x), float(y)):
                at[i, j] = len(cells)
                cells.append((float(x), float(y)))
    best: set[int] = set()
    seen: set[tuple[int, int]] = set()
    for start in at:
        if start in seen:
            continue
        region: set[int] = set()
        todo = [start]
        seen.add(start)
        while todo:
            i, j = todo.pop()
            region.add(at[i, j])
            for nb in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                if nb in at and nb not in seen:
                    seen.add(nb)
                    todo.append(nb)
        if len(region) > len(best):
            best = region
    return cells, best


def start_pose(
    size: tuple[float, float], grid: float, free: Callable[[float, float], bool], seed: int
) -> tuple[float, float, float, float] | None:
    """The agent's start (x, y, yaw, horizon) for ``seed``: a free cell and a heading in 30 degree steps.

    The cell is drawn from all free cells (:func:`free_cells`), and drawn again while it lies outside
    the largest connected region, so a start that was never shut in keeps the cell and heading it
    always had for its seed. None when no cell is free.
    """
    cells, region = free_cells(size, grid, free)
    if not region:
        return None
    rng = np.random.default_rng(seed)
    k = int(rng.integers(len(cells)))
    while k not in region:
        k = int(rng.integers(len(cells)))
    x, y = cells[k]
    return x, y, float(rng.integers(12)) * 30.0, 0.0


def instance_at(instance: np.ndarray | None, x: float, y: float, radius: int = 3) -> int | None:
    """The object index under the screen point (x, y) in [0, 1] of an instance image, or the most
    frequent index within ``radius`` pixels of it; None off the image or where no object is."""
    if instance is None or not (0 <= x <= 1 and 0 <= y <= 1):
        return None
    h, w = instance.shape
    c, r = min(int(x * w), w - 1), min(int(y * h), h - 1)
    if instance[r, c] >= 0:
        return int(instance[r, c])
    patch = instance[max(r - radius, 0) : r + radius + 1, max(c - radius, 0) : c + radius + 1]
    ids, n = np.unique(patch[patch >= 0], return_counts=True)
    return int(ids[n.argmax()]) if len(ids) else None
