"""Offscreen camera views of a world, for videos.

Importing :mod:`mjdrive` first selects EGL (``MUJOCO_GL=egl``) unless the
user chose a backend. Sensor cameras (depth, segmentation) live in
``mjdrive.sensors`` and render without shadows; the video view may keep them.
"""

from __future__ import annotations

import mujoco
import numpy as np


class CameraView:
    """Renders RGB frames (H, W, 3) uint8 from one named camera of a model."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, camera: str,
                 shadows: bool = True):
        limit_w, limit_h = model.vis.global_.offwidth, model.vis.global_.offheight
        if not (0 < width <= limit_w and 0 < height <= limit_h):
            raise ValueError(f"size must be at most {limit_w}x{limit_h} pixels, got {width}x{height}")
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            raise ValueError(f"the model has no camera named {camera!r}")
        self.camera = camera
        self._renderer = mujoco.Renderer(model, height, width)
        self._shadows = shadows

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """The current frame, shape (height, width, 3), dtype uint8."""
        self._renderer.update_scene(data, camera=self.camera)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self._shadows
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> "CameraView":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
