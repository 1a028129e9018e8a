"""MuJoCo's headless OpenGL backend, chosen by an explicit call (:func:`setup_gl`) before
mujoco is first imported, and checked so that a missing library is one line with its fix
(:class:`RenderError`) instead of PyOpenGL's traceback. Importing this module changes
nothing (``view/render.py``'s docstring has the rules)."""

from __future__ import annotations

import ctypes
import os
import sys

# The library each headless backend's PyOpenGL platform loads, and the one-line fix.
GL_LIBRARIES = {"osmesa": "OSMesa", "egl": "EGL"}
GL_FIXES = {
    "osmesa": "MUJOCO_GL=osmesa needs libOSMesa: apt-get install libosmesa6 "
              "(or MUJOCO_GL=egl with libegl1 and libgl1-mesa-dri: Mesa's EGL renders on a CPU too)",
    "egl": "MUJOCO_GL=egl needs libEGL: apt-get install libegl1 libgl1-mesa-dri (Mesa's EGL renders on a CPU; "
           "a GPU's driver brings its own) or use MUJOCO_GL=osmesa with libosmesa6",
}


class RenderError(Exception):
    """A bad request or a rendering failure (one line)."""


# ---------------------------------------------------------------------------------------
# OpenGL backend (an explicit call; nothing happens on import)


def _loadable(name: str) -> bool:
    """Whether ``lib<name>`` loads the way PyOpenGL loads it on Linux (``libNAME.so``, then
    ``libNAME.so.9`` .. ``.so.0``; not ``find_library``, which ignores LD_LIBRARY_PATH)."""
    for filename in [f"lib{name}.so"] + [f"lib{name}.so.{i}" for i in range(9, -1, -1)]:
        try:
            ctypes.CDLL(filename)
            return True
        except OSError:
            continue
    return False


def _nvidia() -> bool:
    """Whether this machine has an NVIDIA device (whose driver brings a working EGL)."""
    return os.path.exists("/dev/nvidia0") or os.path.exists("/dev/nvidiactl")


def _default_gl() -> str | None:
    """egl with an NVIDIA device, else osmesa, else egl: the first whose library loads."""
    for backend in ("egl", "osmesa") if _nvidia() else ("osmesa", "egl"):
        if _loadable(GL_LIBRARIES[backend]):
            return backend
    return None


def check_gl(backend: str | None = None) -> None:
    """Raise RenderError (one line with the fix) if MuJoCo's ``backend`` (default: the
    ``MUJOCO_GL`` environment variable) cannot load its OpenGL library. Backends other than
    osmesa and egl (glfw, glx, disabled) are left to MuJoCo."""
    backend = (os.environ.get("MUJOCO_GL", "") if backend is None else backend).lower().strip()
    if backend not in GL_LIBRARIES:
        return
    platform = os.environ.get("PYOPENGL_PLATFORM", "").strip()
    if platform and platform.lower() != backend:
        raise RenderError(f"MUJOCO_GL={backend} needs PYOPENGL_PLATFORM={backend} or unset, got {platform!r}")
    if not _loadable(GL_LIBRARIES[backend]):
        raise RenderError(GL_FIXES[backend])


def setup_gl() -> str:
    """Choose MuJoCo's OpenGL backend and check that it loads; returns its name.

    Call before mujoco is first imported (MuJoCo reads ``MUJOCO_GL`` then): the CLIs and
    ``view.render``'s functions do. ``MUJOCO_GL`` set: kept. Unset with no display:
    ``egl`` with an NVIDIA device, else ``osmesa``, whichever's library loads (written to
    ``MUJOCO_GL``). With a display: MuJoCo's default (glfw). Raises RenderError (one line
    with the fix) when the backend's library is missing."""
    if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY"):
        backend = _default_gl()
        if backend is None:
            raise RenderError("no headless OpenGL library: apt-get install libosmesa6 (MUJOCO_GL=osmesa) or "
                              "libegl1 libgl1-mesa-dri (MUJOCO_GL=egl; Mesa's EGL renders on a CPU too)")
        os.environ["MUJOCO_GL"] = backend
    check_gl()
    return os.environ.get("MUJOCO_GL") or "glfw"
