"""``mujoco.mjx``, imported without the lines it prints when the optional ``warp`` package
(NVIDIA Warp, for MJX's Warp backend: the optional ``env.physics.impl warp``) is absent.

``mujoco.mjx.warp`` ``print()``s "Failed to import warp: ..." and "Failed to import
mujoco_warp: ..." to stdout while it is imported, so no logging or warnings filter can
catch them. Only that import runs with stdout captured; any other line it prints is passed
on unchanged.
"""

from __future__ import annotations

import contextlib
import io
import sys

NOISE = ("Failed to import warp:", "Failed to import mujoco_warp:")


def _import():
    if "mujoco.mjx" in sys.modules:
        return sys.modules["mujoco.mjx"]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        from mujoco import mjx
    for line in out.getvalue().splitlines(keepends=True):
        if not line.startswith(NOISE):
            sys.stdout.write(line)
    return mjx


mjx = _import()
