"""Offscreen rendering of a model camera: the shared machinery and the RGB video view.

Every camera owns its OpenGL context, picked from ``MUJOCO_GL`` (``egl`` unless
the user chose another) when the camera is made, not when MuJoCo was first
imported: a script that imports ``mujoco`` before ``mjdrive`` still renders
headless. Sensor cameras (:mod:`mjdrive.camera`) render without shadows,
reflections or multisampling, and skip the geoms wholly out of view; the video
view may keep shadows.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

BACKENDS = ("egl", "osmesa", "glfw")
# Culling keeps a geom whose bounding sphere, grown by this margin (m), touches the view
# frustum: far more than the float32 rounding of MuJoCo's camera and geom poses.
CULL_MARGIN = 1.0
_NOT_CULLED = (int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_HFIELD))  # no bounding sphere


def gl_context(width: int, height: int):
    """A new OpenGL context of the backend ``MUJOCO_GL`` names (default ``egl``)."""
    backend = os.environ.get("MUJOCO_GL", "egl").lower()
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    elif backend == "glfw":
        from mujoco.glfw import GLContext
    else:
        raise ValueError(f"MUJOCO_GL must be one of {BACKENDS} for offscreen rendering, got {backend!r}")
    return GLContext(width, height)


class OffscreenCamera:
    """Renders one named camera of a model into colour and depth buffers.

    Args:
        model: the compiled model.
        camera: the camera's name.
        width, height: image size (pixels).
        samples: multisampling of the offscreen buffer (None: the model's).
        tessellation: (slices, stacks) of spheres and cylinders (None: the model's).
        groups: which of the 6 geom groups are drawn (None: MuJoCo's default 0-2).
        cull: skip the geoms wholly outside the view (see :meth:`cull_unseen`); it
            applies only while shadows and reflections are off.

    The buffer is made exactly the image's size: clearing a video-sized
    buffer for a small sensor image would cost more than drawing it.
    """

    def __init__(self, model: mujoco.MjModel, camera: str, width: int, height: int, *,
                 samples: int | None = None, tessellation: tuple[int, int] | None = None,
                 groups: tuple[int, ...] | None = None, cull: bool = False):
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.camera_id < 0:
            raise ValueError(f"the model has no camera named {camera!r}")
        for name, value in (("width", width), ("height", height)):
            if not (8 <= value <= 4096):
                raise ValueError(f"camera {name} must be in [8, 4096] pixels, got {value}")
        self.model = model
        self.width, self.height = width, height
        self._gl = gl_context(width, height)
        self._gl.make_current()
        self._context = _make_context(model, width, height, samples, tessellation)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self.scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
        self.option = mujoco.MjvOption()
        if groups is not None:
            self.option.geomgroup[:] = groups
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = self.camera_id
        self._perturb = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self.rgb = np.empty((height, width, 3), dtype=np.uint8)
        """Colour buffer of the last render, rows bottom-up as OpenGL reads them."""
        self.depth = np.empty((height, width), dtype=np.float32)
        """Window depth of the last render in [0, 1], rows bottom-up."""
        self.cull = cull
        self._cullable: tuple[int, np.ndarray, np.ndarray] | None = None  # see cull_unseen

    def set_flags(self, **flags: bool) -> None:
        """Set scene render flags by name, e.g. ``set_flags(SHADOW=False)``."""
        for name, on in flags.items():
            self.scene.flags[getattr(mujoco.mjtRndFlag, f"mjRND_{name}")] = on

    def draw(self, data: mujoco.MjData, with_depth: bool = False) -> None:
        """Render the current state into :attr:`rgb` (and :attr:`depth` if asked)."""
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, data, self.option, self._perturb, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        flags = self.scene.flags
        if self.cull and not (flags[mujoco.mjtRndFlag.mjRND_SHADOW] or flags[mujoco.mjtRndFlag.mjRND_REFLECTION]):
            self.cull_unseen(data)
        mujoco.mjr_render(self._rect, self.scene, self._context)
        mujoco.mjr_readPixels(self.rgb, self.depth if with_depth else None, self._rect, self._context)

    def cull_unseen(self, data: mujoco.MjData) -> None:
        """Mark the scene's geoms whose bounding sphere lies wholly outside the view frustum
        as type ``mjGEOM_NONE``, which ``mjr_render`` passes over (until the next scene update).

        With shadows and reflections off nothing outside the frustum reaches a pixel, so
        the frame is the same, bit for bit, minus the vertex work of what is out of view
        (traffic cars and signal lamps elsewhere in town: ~10 % of a town frame).
        """
        count = self.scene.ngeom
        if self._cullable is None or self._cullable[0] != count:
            # A scene holds the model's geoms of the enabled groups, in model order, so which
            # entry is which geom changes only with the groups, and with them the count.
            entries = [(i, geom.objid) for i, geom in enumerate(self.scene.geoms[:count])
                       if geom.objtype == mujoco.mjtObj.mjOBJ_GEOM and geom.type not in _NOT_CULLED]
            self._cullable = (count, np.array([i for i, _ in entries], dtype=int),
                              np.array([g for _, g in entries], dtype=int))
        _, scene_index, geom_id = self._cullable
        if self.scene.camera[0].orthographic:
            return  # the planes below are a perspective frustum's
        # The mono camera mjr_render draws with: the average of the scene's two (stereo) cameras.
        left_eye, right_eye = self.scene.camera[0], self.scene.camera[1]
        position = 0.5 * (np.asarray(left_eye.pos, dtype=float) + np.asarray(right_eye.pos, dtype=float))
        forward, up = np.asarray(left_eye.forward, dtype=float), np.asarray(left_eye.up, dtype=float)
        # Camera coordinates of the geoms' centres (m): x right, y up, z forward (depth), each (K,).
        offset = data.geom_xpos[geom_id] - position
        x, y, z = offset @ np.cross(forward, up), offset @ up, offset @ forward
        radius = self.model.geom_rbound[geom_id] + CULL_MARGIN
        # The frustum's edges on the near plane (m), as mjr_render sets it up (glFrustum).
        near, far = left_eye.frustum_near, left_eye.frustum_far
        bottom, top = left_eye.frustum_bottom, left_eye.frustum_top
        half_width = left_eye.frustum_width or 0.5 * self.width / self.height * (top - bottom)
        left, right = left_eye.frustum_center - half_width, left_eye.frustum_center + half_width
        # Signed distances (m, inward positive) to the four side planes through the eye.
        outside = (z < near - radius) | (z > far + radius)
        for distance in ((x * near - left * z) / np.hypot(near, left), (right * z - x * near) / np.hypot(near, right),
                         (y * near - bottom * z) / np.hypot(near, bottom), (top * z - y * near) / np.hypot(near, top)):
            outside |= distance < -radius
        geoms = self.scene.geoms
        for i in scene_index[outside]:
            geoms[i].type = mujoco.mjtGeom.mjGEOM_NONE

    def close(self) -> None:
        if getattr(self, "_context", None) is not None:
            self._context.free()
            self._context = None
        if getattr(self, "_gl", None) is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown: the GL library may be gone already
            pass


def _make_context(model: mujoco.MjModel, width: int, height: int, samples, tessellation):
    """An MjrContext with this camera's buffer size, sampling and tessellation.

    MuJoCo reads these from the model when the context is made, so they are
    set there for the moment and restored.
    """
    quality, global_ = model.vis.quality, model.vis.global_
    saved = (quality.offsamples, quality.numslices, quality.numstacks, global_.offwidth, global_.offheight)
    if samples is not None:
        quality.offsamples = samples
    if tessellation is not None:
        quality.numslices, quality.numstacks = tessellation
    global_.offwidth, global_.offheight = width, height
    try:
        return mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50)
    finally:
        (quality.offsamples, quality.numslices, quality.numstacks,
         global_.offwidth, global_.offheight) = saved


class CameraView(OffscreenCamera):
    """RGB frames (H, W, 3) uint8 of a named camera, for videos."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, camera: str,
                 shadows: bool = False):
        super().__init__(model, camera, width, height)
        self.set_flags(SHADOW=shadows, REFLECTION=False)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """The current frame, shape (height, width, 3), dtype uint8."""
        self.draw(data)
        return self.rgb[::-1].copy()
