"""How an agent moves and sees in palop's own worlds (the MuJoCo household and the grid world).

AI2-THOR's moves: 0.25 m steps ahead, back, left and right of the heading, turns and looks in
degrees (30 by default), a teleport, a pass. The camera is a pinhole at the agent's position and a
fixed height, OpenCV convention (x right, y down, z forward) in a z-up world; yaw is counter-clockwise
from +x, the horizon positive looking down (-30 to 60 degrees). Pure numpy: no MuJoCo here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["MOVES", "intrinsics", "camera_to_world", "move", "free_cells", "start_pose"]

MOVES = (
    "MoveAhead",
    "MoveBack",
    "MoveLeft",
    "MoveRight",
    "RotateLeft",
    "RotateRight",
    "LookUp",
    "LookDown",
    "Teleport",
    "Pass",
)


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
