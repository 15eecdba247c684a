"""Depth to 3D: back-projection of masked pixels into the world frame."""

from __future__ import annotations

import numpy as np

__all__ = ["backproject", "box_of_mask", "pixel_rays"]


def box_of_mask(mask: np.ndarray) -> tuple[int, int, int, int]:
    """The box (x0, y0, x1, y1; end exclusive) around a mask."""
    ys, xs = np.nonzero(mask)
    return int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1


def pixel_rays(K: np.ndarray, us: np.ndarray, vs: np.ndarray) -> np.ndarray:
    """Camera-frame directions (z = 1) through pixel centres, OpenCV convention."""
    x = (us + 0.5 - K[0, 2]) / K[0, 0]
    y = (vs + 0.5 - K[1, 2]) / K[1, 1]
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def backproject(
    depth: np.ndarray,
    K: np.ndarray,
    cam_to_world: np.ndarray,
    mask: np.ndarray | None = None,
    stride: int = 1,
    max_depth: float = 20.0,
) -> np.ndarray:
    """World points (N, 3) of the pixels in ``mask`` (all pixels if None, every ``stride``-th)."""
    if mask is None:
        vs, us = np.mgrid[0 : depth.shape[0] : stride, 0 : depth.shape[1] : stride]
        vs, us = vs.ravel(), us.ravel()
    else:
        vs, us = np.nonzero(mask)
        if stride > 1:
            vs, us = vs[::stride], us[::stride]
    z = depth[vs, us].astype(np.float64)
    ok = (z > 0) & (z < max_depth)
    pts = pixel_rays(K, us[ok], vs[ok]) * z[ok, None]
    return pts @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]
