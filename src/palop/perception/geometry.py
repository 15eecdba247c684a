"""Depth to 3D: back-projection of masked pixels into the world frame."""

from __future__ import annotations

import numpy as np

__all__ = ["backproject", "box_of_mask", "pixel_rays", "order_stats"]


def box_of_mask(mask: np.ndarray) -> tuple[int, int, int, int]:
    """The box (x0, y0, x1, y1; end exclusive) around a mask (from its rows and columns that hold a
    pixel: two reductions instead of the mask's pixel list). An empty mask is a ValueError."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not rows.size:
        raise ValueError("the mask is empty: no box around it")
    return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1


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
    box: tuple[int, int, int, int] | None = None,
) -> np.ndarray:
    """World points (N, 3) of the pixels in ``mask`` (all pixels if None, every ``stride``-th).

    ``box`` (x0, y0, x1, y1, end exclusive) is a box that holds every pixel of the mask: only that
    window is searched, and the pixels come in the same order as from the whole mask."""
    if mask is None:
        vs, us = np.mgrid[0 : depth.shape[0] : stride, 0 : depth.shape[1] : stride]
        vs, us = vs.ravel(), us.ravel()
    else:
        if box is None:
            vs, us = np.nonzero(mask)
        else:
            x0, y0, x1, y1 = box
            vs, us = np.nonzero(mask[y0:y1, x0:x1])
            vs, us = vs + y0, us + x0
        if stride > 1:
            vs, us = vs[::stride], us[::stride]
    z = depth[vs, us].astype(np.float64)
    ok = (z > 0) & (z < max_depth)
    pts = pixel_rays(K, us[ok], vs[ok]) * z[ok, None]
    return pts @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]


def _lerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    # numpy's own linear interpolation (numpy.lib._function_base_impl._lerp): from b when t >= 0.5
    diff = b - a
    out = a + diff * t
    return np.where(t >= 0.5, b - diff * (1 - t), out)


def order_stats(x: np.ndarray, percentiles: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The median and the given percentiles of ``x`` (N, ...) along its first axis, from one sort:
    the same numbers, bit for bit, as ``np.median(x, axis=0)`` and ``np.percentile(x, q, axis=0)``
    (numpy's default linear method), in a fraction of their time on the small arrays of a frame's
    detections (numpy partitions and checks once a call). ``x`` holds no NaN."""
    s = np.sort(x, axis=0)
    n = len(s)
    if n == 0:
        raise ValueError("order statistics of an empty array")
    half = n // 2
    median = s[half] if n % 2 else (s[half - 1] + s[half]) / 2
    q = np.asarray(percentiles, np.float64) / 100
    virtual = (n - 1) * q
    prev = np.floor(virtual)
    gamma = (virtual - prev).reshape((-1,) + (1,) * (s.ndim - 1))
    lo = prev.astype(np.intp)
    hi = np.minimum(lo + 1, n - 1)
    lo = np.where(virtual >= n - 1, n - 1, lo)
    return median, _lerp(s[lo], s[hi], gamma)
