"""Choose MuJoCo's offscreen OpenGL backend before MuJoCo is imported.

MuJoCo reads ``MUJOCO_GL`` once, at import. palop uses EGL (Mesa's software EGL on a CPU, the GPU's
driver where one is) and falls back to OSMesa when no EGL library can be loaded. A user's own
``MUJOCO_GL`` always wins.

Mesa's software rasterizer (llvmpipe) renders in the calling thread here (``LP_NUM_THREADS=0``,
unless set): for palop's small frames (224 px) handing tiles to helper threads costs more than it
saves (a frame 1.2-1.6x faster on this project's 2-core machine, pixel for pixel the same image), and
an experiment's workers already keep every core busy.
"""

from __future__ import annotations

import ctypes
import os
import sys

from ..errors import MissingDependencyError

__all__ = ["choose_backend", "import_mujoco"]

_LIBS = {"egl": ("libEGL.so.1", "libEGL.so"), "osmesa": ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")}


def _loadable(names: tuple[str, ...]) -> bool:
    for n in names:
        try:
            ctypes.CDLL(n)
            return True
        except OSError:
            continue
    return False


def choose_backend() -> str:
    """The backend MuJoCo will use: ``MUJOCO_GL`` if set, else egl, else osmesa (and llvmpipe in one
    thread unless ``LP_NUM_THREADS`` is set)."""
    os.environ.setdefault("LP_NUM_THREADS", "0")  # read by Mesa when the first context is made
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    if sys.platform.startswith("linux"):
        for name, libs in _LIBS.items():
            if _loadable(libs):
                os.environ["MUJOCO_GL"] = name
                os.environ.setdefault("PYOPENGL_PLATFORM", name)
                return name
        raise MissingDependencyError(
            "no offscreen OpenGL library found (EGL or OSMesa); run scripts/setup-system.sh as root or "
            "install libegl1 libegl-mesa0 libgl1-mesa-dri (or libosmesa6)"
        )
    return os.environ.get("MUJOCO_GL", "glfw")


def import_mujoco():
    """MuJoCo, imported after the OpenGL backend was chosen; a clear error when it is missing."""
    if "mujoco" not in sys.modules:
        choose_backend()
    try:
        import mujoco
    except ImportError as e:  # pragma: no cover - mujoco is a dependency
        raise MissingDependencyError("MuJoCo is missing: pip install 'palop[sim]'") from e
    return mujoco
