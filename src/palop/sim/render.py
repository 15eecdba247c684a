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
        """RGB (uint8), depth in metres along the optical axis (or None), geom id a pixel, -1 none (or None).

        Geoms wholly outside the view are left out of the passes that cannot see them (:meth:`_cull`):
        of the segmentation pass always, of the colour pass too when nothing in the scene casts a
        shadow or reflects (a geom out of view then changes no pixel; palop's household has neither).
        """
        mj = self.mj
        self.gl.make_current()
        mj.mjv_updateScene(self.model, data, self.opt, self.pert, cam, mj.mjtCatBit.mjCAT_ALL, self.scn)
        scn = self.scn
        geoms = scn.geoms[: scn.ngeom]
        table = np.full(scn.ngeom + 2, -1, np.int32)
        pos = np.empty((len(geoms), 3))
        radius = np.empty(len(geoms))
        mirror = False
        for k, g in enumerate(geoms):
            if g.segid >= 0 and g.objtype == mj.mjtObj.mjOBJ_GEOM:
                table[g.segid + 1] = g.objid
            pos[k] = g.pos
            radius[k] = g.modelrbound
            mirror = mirror or g.reflectance > 0
        shadows = scn.flags[mj.mjtRndFlag.mjRND_SHADOW] and any(scn.lights[i].castshadow for i in range(scn.nlight))
        early = not (shadows or (mirror and scn.flags[mj.mjtRndFlag.mjRND_REFLECTION]))
        if early:  # the colour pass sees only what is in view
            self._cull(geoms, pos, radius)
        mj.mjr_render(self.rect, scn, self.con)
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
            if not early:
                self._cull(geoms, pos, radius)
            flags = scn.flags
            flags[mj.mjtRndFlag.mjRND_SEGMENT] = 1
            flags[mj.mjtRndFlag.mjRND_IDCOLOR] = 1
            try:
                mj.mjr_render(self.rect, scn, self.con)
                mj.mjr_readPixels(self._seg, None, self.rect, self.con)
            finally:
                flags[mj.mjtRndFlag.mjRND_SEGMENT] = 0
                flags[mj.mjtRndFlag.mjRND_IDCOLOR] = 0
            s = np.flipud(self._seg).astype(np.int32)
            segid = s[..., 0] | (s[..., 1] << 8) | (s[..., 2] << 16)  # segid + 1; 0 is background
            geom = table[np.clip(segid, 0, len(table) - 1)]
        return rgb, z, geom

    def _cull(self, geoms, pos: np.ndarray, radius: np.ndarray) -> None:
        """Leave out of the next passes every geom whose bounding sphere lies wholly outside the camera's
        view (the next frame's scene is made anew by ``mjv_updateScene``).

        A pass costs about as much a geom as a pixel-filling one, and a view of a room leaves most of
        the house's geoms out: the passes give the same pixels (a geom outside the frustum colours
        none) in less time. Geoms without a bound (planes) always stay."""
        # the eyes of a stereo pair sit apart even in mono: the view drawn is their average
        cam = self.mj.mjv_averageCamera(self.scn.camera[0], self.scn.camera[1])
        near = float(cam.frustum_near)
        if near <= 0 or not len(geoms):
            return
        fwd, up = np.asarray(cam.forward, float), np.asarray(cam.up, float)
        right = np.cross(fwd, up)
        rel = pos - np.asarray(cam.pos, float)
        x, y, zc = rel @ right, rel @ up, rel @ fwd
        # a width of 0 is the viewport's aspect ratio (as mjr_render reads it)
        half = (
            float(cam.frustum_width) / 2 or self.w / self.h * (float(cam.frustum_top) - float(cam.frustum_bottom)) / 2
        )
        left_t, right_t = (float(cam.frustum_center) - half) / near, (float(cam.frustum_center) + half) / near
        bottom_t, top_t = float(cam.frustum_bottom) / near, float(cam.frustum_top) / near
        r = radius * 1.01 + 1e-3  # a margin for float rounding
        outside = zc + r < near
        outside |= (x - zc * right_t) / np.hypot(1.0, right_t) > r
        outside |= (zc * left_t - x) / np.hypot(1.0, left_t) > r
        outside |= (y - zc * top_t) / np.hypot(1.0, top_t) > r
        outside |= (zc * bottom_t - y) / np.hypot(1.0, bottom_t) > r
        outside &= radius > 0
        none = int(self.mj.mjtGeom.mjGEOM_NONE)
        for k in np.flatnonzero(outside).tolist():
            geoms[k].type = none

    def close(self) -> None:
        if self.gl is not None:
            self.con.free()
            self.gl.free()
            self.gl = None
