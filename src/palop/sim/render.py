"""Offscreen rendering with MuJoCo's public low-level API, two passes a frame.

The colour pass gives RGB and the depth buffer at once; a second pass with segmentation colours
gives each pixel's geom. (``mujoco.Renderer`` renders once per image kind: three passes.)
"""

from __future__ import annotations

import numpy as np

__all__ = ["Offscreen"]


class Offscreen:
    """An offscreen MuJoCo renderer: colour and depth from one pass, segmentation from a second."""

    def __init__(self, mujoco, model, width: int, height: int, max_geom: int = 10000) -> None:
        self.mj, self.model = mujoco, model
        self.w, self.h = width, height
        self.gl = mujoco.GLContext(width, height)
        self.gl.make_current()
        self.con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.con)
        self.con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self.scn = mujoco.MjvScene(model, maxgeom=max_geom)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.opt = mujoco.MjvOption()
        self.pert = mujoco.MjvPerturb()
        extent = model.stat.extent
        self.near = np.float64(model.vis.map.znear * extent)
        self.far = np.float64(model.vis.map.zfar * extent)
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._depth = np.empty((height, width), np.float32)
        self._seg = np.empty((height, width, 3), np.uint8)

    def render(self, data, cam, depth: bool, segmentation: bool):
        """RGB (uint8), depth in metres along the optical axis (or None), geom id a pixel, -1 none (or None)."""
        mj = self.mj
        self.gl.make_current()
        mj.mjv_updateScene(self.model, data, self.opt, self.pert, cam, mj.mjtCatBit.mjCAT_ALL, self.scn)
        mj.mjr_render(self.rect, self.scn, self.con)
        mj.mjr_readPixels(self._rgb, self._depth if depth else None, self.rect, self.con)
        rgb = np.flipud(self._rgb).copy()
        z = None
        if depth:
            # reversed-z depth (1 near, 0 far), non-linear; invert the perspective projection
            n, f = self.near, self.far
            d = np.flipud(self._depth).astype(np.float64)
            z = (n * f / (d * (f - n) + n)).astype(np.float32)
        geom = None
        if segmentation:
            flags = self.scn.flags
            flags[mj.mjtRndFlag.mjRND_SEGMENT] = 1
            flags[mj.mjtRndFlag.mjRND_IDCOLOR] = 1
            try:
                mj.mjr_render(self.rect, self.scn, self.con)
                mj.mjr_readPixels(self._seg, None, self.rect, self.con)
            finally:
                flags[mj.mjtRndFlag.mjRND_SEGMENT] = 0
                flags[mj.mjtRndFlag.mjRND_IDCOLOR] = 0
            s = np.flipud(self._seg).astype(np.int32)
            segid = s[..., 0] | (s[..., 1] << 8) | (s[..., 2] << 16)  # segid + 1; 0 is background
            table = np.full(self.scn.ngeom + 2, -1, np.int32)
            for k in range(self.scn.ngeom):
                g = self.scn.geoms[k]
                if g.segid >= 0 and g.objtype == mj.mjtObj.mjOBJ_GEOM:
                    table[g.segid + 1] = g.objid
            geom = table[np.clip(segid, 0, len(table) - 1)]
        return rgb, z, geom

    def close(self) -> None:
        if self.gl is not None:
            self.con.free()
            self.gl.free()
            self.gl = None
