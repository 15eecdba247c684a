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
        self._geoms = _geom_array(mujoco, self.scn)  # None: read geom by geom (the library's layout differs)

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
        table, pos, radius, mirror = self._scene_geoms()
        shadows = scn.flags[mj.mjtRndFlag.mjRND_SHADOW] and any(scn.lights[i].castshadow for i in range(scn.nlight))
        early = not (shadows or (mirror and scn.flags[mj.mjtRndFlag.mjRND_REFLECTION]))
        if early:  # the colour pass sees only what is in view
            self._leave_out(self._cull(pos, radius))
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
                self._leave_out(self._cull(pos, radius))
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

    def _scene_geoms(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """Of the scene's geoms: segid + 1 -> model geom id (-1: none), their centres, their bounding
        radii (0: unbounded) and whether any reflects. Read from the geom buffer as one array where its
        layout is known (:func:`_geom_array`), geom by geom otherwise: the same values either way."""
        scn, mj = self.scn, self.mj
        n = scn.ngeom
        table = np.full(n + 2, -1, np.int32)
        if self._geoms is not None:
            g = self._geoms[:n]
            mine = (g["segid"] >= 0) & (g["objtype"] == int(mj.mjtObj.mjOBJ_GEOM))
            table[g["segid"][mine] + 1] = g["objid"][mine]
            return (
                table,
                g["pos"].astype(np.float64),
                g["modelrbound"].astype(np.float64),
                bool((g["reflectance"] > 0).any()),
            )
        geoms = scn.geoms[:n]
        pos = np.empty((n, 3))
        radius = np.empty(n)
        mirror = False
        for k, one in enumerate(geoms):
            if one.segid >= 0 and one.objtype == mj.mjtObj.mjOBJ_GEOM:
                table[one.segid + 1] = one.objid
            pos[k] = one.pos
            radius[k] = one.modelrbound
            mirror = mirror or one.reflectance > 0
        return table, pos, radius, mirror

    def _leave_out(self, idx: np.ndarray) -> None:
        """Leave the scene's geoms ``idx`` out of the next passes (``mjv_updateScene`` makes the next
        frame's scene anew)."""
        none = int(self.mj.mjtGeom.mjGEOM_NONE)
        if self._geoms is not None:
            self._geoms["type"][idx] = none
            return
        geoms = self.scn.geoms
        for k in idx.tolist():
            geoms[k].type = none

    def _cull(self, pos: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """The scene's geoms whose bounding sphere lies wholly outside the camera's view (indices), to
        leave out of the next passes.

        A pass costs about as much a geom as a pixel-filling one, and a view of a room leaves most of
        the house's geoms out: the passes give the same pixels (a geom outside the frustum colours
        none) in less time. Geoms without a bound (planes) always stay."""
        # the eyes of a stereo pair sit apart even in mono: the view drawn is their average
        cam = self.mj.mjv_averageCamera(self.scn.camera[0], self.scn.camera[1])
        near = float(cam.frustum_near)
        if near <= 0 or not len(pos):
            return np.zeros(0, np.int64)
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
        return np.flatnonzero(outside)

    def close(self) -> None:
        if self.gl is not None:
            self.con.free()
            self.gl.free()
            self.gl = None


#: ``mjvGeom``'s fields that the passes read or write, at their offsets in ``mjvisualize.h`` (MuJoCo 3.3
#: and later: texid and texuniform before texcoord); checked against the binding at first use
_GEOM_FIELDS = {
    "type": ("<i4", 0),
    "objtype": ("<i4", 8),
    "objid": ("<i4", 12),
    "segid": ("<i4", 36),
    "pos": (("<f4", (3,)), 52),
    "reflectance": ("<f4", 128),
    "modelrbound": ("<f4", 248),
}
_GEOM_SIZE = 256


def _geom_array(mujoco, scn) -> np.ndarray | None:
    """A scene's geom buffer as a numpy structured array over the same memory (reads and writes go
    to the scene), or None where the binding's layout is not the one :data:`_GEOM_FIELDS` describes.

    A frame's pass reads each geom's id, centre and bound and leaves out those outside the view:
    through the binding that is several attribute reads a geom (0.7 ms a frame of 230 geoms); as one
    array, about 30 microseconds. The layout is checked on a scene of every kind of geom first."""
    import ctypes

    try:
        geoms = scn.geoms
        if len(geoms) < 2:
            return None
        pos0 = geoms[0].pos.__array_interface__["data"][0]
        if geoms[1].pos.__array_interface__["data"][0] - pos0 != _GEOM_SIZE:
            return None
        base = pos0 - _GEOM_FIELDS["pos"][1]
        dtype = np.dtype(
            {
                "names": list(_GEOM_FIELDS),
                "formats": [f for f, _ in _GEOM_FIELDS.values()],
                "offsets": [o for _, o in _GEOM_FIELDS.values()],
                "itemsize": _GEOM_SIZE,
            }
        )
        buf = (ctypes.c_char * (_GEOM_SIZE * int(scn.maxgeom))).from_address(base)
        arr = np.frombuffer(memoryview(buf), dtype)
        # every field read back through the binding, for geoms made to differ in each of them
        for k, g in enumerate(geoms[:2]):
            g.type, g.objtype, g.objid, g.segid = 6 + k, 5 - k, 7 + k, 3 + k
            g.reflectance, g.modelrbound = 0.25 + k, 0.5 + k
            g.pos[:] = (1.5 + k, -2.0, 3.25)
        ok = all(
            int(arr["type"][k]) == g.type
            and int(arr["objtype"][k]) == g.objtype
            and int(arr["objid"][k]) == g.objid
            and int(arr["segid"][k]) == g.segid
            and float(arr["reflectance"][k]) == g.reflectance
            and float(arr["modelrbound"][k]) == g.modelrbound
            and np.array_equal(arr["pos"][k], g.pos)
            for k, g in enumerate(geoms[:2])
        )
        arr["type"][1] = 2  # and written through the array
        ok = ok and geoms[1].type == 2
    except (AttributeError, TypeError, ValueError, KeyError):
        return None
    finally:
        scn.ngeom = 0  # what was set above is no scene's: mjv_updateScene fills the buffer anew
    return arr if ok else None
