"""Sensor cameras: depth + semantic segmentation in one offscreen pass, and grayscale.

MuJoCo's segmentation pass (``mjRND_SEGMENT`` + ``mjRND_IDCOLOR``) paints
every geom in a colour that encodes its index in the visual scene; the depth
buffer of that same pass gives the depth, so one render yields both images
(``mjr_readPixels`` returns colour and depth together). Shadows, reflections
and multisampling are off: they would cost time and, for multisampling, blend
the id colours at edges. Without shadows nothing out of view shows, so geoms
wholly outside the view are not drawn at all
(:meth:`~mjdrive.render.OffscreenCamera.cull_unseen`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from mjdrive.render import OffscreenCamera
from mjdrive.semantics import geom_classes

# Tessellation of spheres and cylinders for sensor rendering (MuJoCo's default
# is 28 slices x 16 stacks): at 128 x 128 pixels a 10-sided tree looks round.
SLICES, STACKS = 10, 5
# Geom groups a sensor sees: 0 (the scene, car bodies) and 1; not 2, the cars'
# visual details (windows, lights, rims), nor 3, collision-only shapes.
SENSOR_GROUPS = (1, 1, 0, 0, 0, 0)


@dataclass(frozen=True)
class CameraFrame:
    """One rendered frame and the geometry needed to back-project it.

    Attributes:
        depth: planar depth along the optical axis (m), shape (H, W), float32.
        classes: semantic class id per pixel, shape (H, W), uint8 (0 = sky).
        geom_ids: model geom id per pixel, shape (H, W), int32 (-1 = none).
        position: camera position in the world (m), shape (3,).
        rotation: camera axes in the world as columns (right, up, backward),
            shape (3, 3); the camera looks along -column 2.
        focal: focal length (pixels); the principal point is the image centre.
    """

    depth: np.ndarray
    classes: np.ndarray
    geom_ids: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    focal: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth.shape

    def ray_directions(self) -> np.ndarray:
        """Per-pixel ray direction in camera coordinates with unit depth: (H, W, 3).

        Pixel (row, col) centres map to x right, y up, z = -1 (forward).
        """
        height, width = self.depth.shape
        cols = (np.arange(width) + 0.5 - 0.5 * width) / self.focal
        rows = (0.5 * height - np.arange(height) - 0.5) / self.focal
        x, y = np.meshgrid(cols, rows)
        return np.stack([x, y, -np.ones_like(x)], axis=-1)

    def distance(self) -> np.ndarray:
        """Range from the camera along each pixel's ray (m), shape (H, W)."""
        rays = self.ray_directions()
        return self.depth * np.sqrt(rays[..., 0] ** 2 + rays[..., 1] ** 2 + 1.0)

    def world_points(self, mask: np.ndarray | None = None) -> np.ndarray:
        """World coordinates (m) of the pixels in ``mask`` (all if None): shape (K, 3)."""
        rays = self.ray_directions()
        depth = self.depth
        if mask is not None:
            rays, depth = rays[mask], depth[mask]
        else:
            rays, depth = rays.reshape(-1, 3), depth.reshape(-1)
        return self.position + (rays * depth[:, None]) @ self.rotation.T


class DepthSegmentationCamera(OffscreenCamera):
    """Renders a named model camera to (depth, classes) offscreen, one pass per frame.

    Args:
        model: the compiled model (its ``vis.map.znear/zfar`` set the depth range).
        camera: name of the camera in the model.
        width, height: image size in pixels.
    """

    def __init__(self, model: mujoco.MjModel, camera: str, width: int = 128, height: int = 128):
        super().__init__(model, camera, width, height, samples=0,
                         tessellation=(SLICES, STACKS), groups=SENSOR_GROUPS, cull=True)
        self.set_flags(SEGMENT=True, IDCOLOR=True, SHADOW=False, REFLECTION=False, SKYBOX=False)
        self._classes_of_geom = geom_classes(model).astype(np.uint8)
        self._lookup: tuple[np.ndarray, np.ndarray] | None = None
        extent = model.stat.extent
        self.near = float(model.vis.map.znear * extent)
        self.far = float(model.vis.map.zfar * extent)

    def render(self, data: mujoco.MjData) -> CameraFrame:
        """Render the current state; returns a :class:`CameraFrame`."""
        self.draw(data, with_depth=True)
        # Rows come bottom-up from OpenGL. Segmentation ids stay below 2^16 for
        # any scene this size, so the blue channel is always zero.
        segid = self.rgb[::-1, :, 0].astype(np.int32) | (self.rgb[::-1, :, 1].astype(np.int32) << 8)
        to_geom, to_class = self._segid_lookup()
        segid = np.minimum(segid, len(to_geom) - 1)
        fovy = np.radians(self.model.cam_fovy[self.camera_id])
        return CameraFrame(
            depth=self._metric_depth(self.depth[::-1]),
            classes=to_class[segid],
            geom_ids=to_geom[segid],
            position=data.cam_xpos[self.camera_id].copy(),
            rotation=data.cam_xmat[self.camera_id].reshape(3, 3).copy(),
            focal=0.5 * self.height / np.tan(0.5 * fovy),
        )

    def _segid_lookup(self) -> tuple[np.ndarray, np.ndarray]:
        """Maps from segmentation id (index + 1 in the visual scene, 0 = none) to
        model geom id (-1 = none) and to semantic class, shapes (ngeom + 1,).

        The scene lists geoms in model order and its content only changes when
        the number of visual geoms does, so the maps are rebuilt only then.
        """
        count = self.scene.ngeom
        if self._lookup is None or len(self._lookup[0]) != count + 1:
            to_geom = np.full(count + 1, -1, dtype=np.int32)
            for geom in self.scene.geoms[:count]:
                if geom.segid >= 0 and geom.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                    to_geom[geom.segid + 1] = geom.objid
            to_class = np.where(to_geom >= 0, self._classes_of_geom[np.maximum(to_geom, 0)], 0)
            self._lookup = (to_geom, to_class.astype(np.uint8))
        return self._lookup

    def _metric_depth(self, buffer: np.ndarray) -> np.ndarray:
        """Window depth in [0, 1] (0 at the near plane) -> planar depth in metres.

        A single-sampled buffer uses the standard mapping; MuJoCo's reversed-Z
        applies only to its multisampled float buffers. tests/test_sensors.py
        checks the result against known distances.
        """
        near, far = self.near, self.far
        return (near * far / (far - buffer.astype(np.float64) * (far - near))).astype(np.float32)


class GrayscaleCamera(OffscreenCamera):
    """Renders a named model camera as a grayscale image (seed 003's input).

    Shadows, reflections and multisampling are off, as for every sensor camera.
    Grey is ITU-R BT.601 luma (OpenCV's RGB-to-gray weights).
    """

    def __init__(self, model: mujoco.MjModel, camera: str, width: int = 128, height: int = 128):
        super().__init__(model, camera, width, height, samples=0,
                         tessellation=(SLICES, STACKS), groups=SENSOR_GROUPS, cull=True)
        self.set_flags(SHADOW=False, REFLECTION=False)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """The current frame, shape (height, width), dtype uint8, top row first."""
        self.draw(data)
        return cv2.cvtColor(self.rgb[::-1], cv2.COLOR_RGB2GRAY)
