"""The ego's sensor rig: depth + segmentation camera, grayscale camera, collision,
lane invasion, rangefinder beams (seed 001's three by default), and the car's own motion.

Cameras render only when a reading asks for them (``read(camera=True)``),
never on physics substeps. Everything else is cheap and read every time.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mjdrive.camera import CameraFrame, DepthSegmentationCamera, GrayscaleCamera
from mjdrive.checks import check_range
from mjdrive.scene import COLLISION_GROUP, FRONT_CAMERA
from mjdrive.world import World

BEAM_RAY_SPACING = np.radians(1.0)  # rad: the widest gap between two rays of one wide beam (a cone is
                                    # 0.14 m wide at 0.5 m: seen surely within 8 m)


@dataclass(frozen=True)
class SensorConfig:
    """Sensor settings (SI units).

    The camera defaults follow seed 000's CARLA set-up scaled to this CPU:
    128 x 128 pixels and a 90 degree field of view.
    """

    camera_width: int = 128          # pixels
    camera_height: int = 128         # pixels
    camera_fovy: float = np.pi / 2   # rad, vertical field of view
    # Seed 001's three proximity sensors: straight ahead and 30 degrees either side.
    ray_angles: tuple[float, ...] = (0.0, np.pi / 6, -np.pi / 6)  # rad, + = left, one per beam
    ray_height: float = 0.5          # m above the ground at the front bumper
    ray_range: float = 50.0          # m; a beam that hits nothing reads this
    # Optional second ray per beam at this height (m; 0 = none), the beam reading the nearer
    # hit: a low ray sees curbs (0.15 m), which a ray at car-body height passes over.
    ray_low_height: float = 0.0
    # Level beams: horizontal in the car's heading whatever its pitch and roll, from the
    # heights above the ground, so that a low beam never dips into the road.
    ray_level: bool = False
    # Each beam's full width at ray_height (rad; 0 = one thin ray): a beam as wide as a proximity
    # sensor's cone reads the nearest thing among rays at most BEAM_RAY_SPACING apart across it,
    # so that it sees a cone in the car's path between two thin rays' lines. The low ray stays
    # thin: wide, it would read the curb beside the lane (6.8 m ahead for a 30 degree beam).
    beam_width: float = 0.0

    def validate(self) -> None:
        for name in ("camera_width", "camera_height"):
            check_range(f"SensorConfig.{name}", getattr(self, name), 8, 2048, "pixels")
        check_range("SensorConfig.camera_fovy", self.camera_fovy, 0.1, 3.0, "rad")
        check_range("SensorConfig.ray_range", self.ray_range, 0.5, 500.0, "m")
        check_range("SensorConfig.ray_height", self.ray_height, 0.02, 3.0, "m")
        if self.ray_low_height:
            check_range("SensorConfig.ray_low_height", self.ray_low_height, 0.02, self.ray_height, "m")
        check_range("SensorConfig.beam_width", self.beam_width, 0.0, np.pi / 2, "rad")


@dataclass(frozen=True)
class Collision:
    """Collision during the last control period: flag, other object's class, impulse (N s)."""

    collided: bool
    other_class: int
    impulse: float


@dataclass(frozen=True)
class LaneInvasion:
    """Lane events since the previous reading.

    Attributes:
        crossed_marking: a corner of the car's footprint crossed the edge of
            its route lane (a lane marking, or a curb in town).
        left_road: the car's centre left the drivable surface.
        outside_lane: whether a corner is outside the lane right now.
    """

    crossed_marking: bool
    left_road: bool
    outside_lane: bool


@dataclass(frozen=True)
class SensorReading:
    """One reading of the whole rig; ``camera`` is None unless it was asked for."""

    camera: CameraFrame | None
    collision: Collision
    lane_invasion: LaneInvasion
    rays: np.ndarray          # (beams,) m, the range of each of ray_angles
    speed: float              # m/s, signed forward speed
    acceleration: np.ndarray  # (2,) m/s^2, forward and leftward
    yaw_rate: float           # rad/s, + = turning left


class SensorRig:
    """The sensors of the ego in one :class:`World`."""

    def __init__(self, world: World, config: SensorConfig | None = None):
        self.config = config or SensorConfig()
        self.config.validate()
        self.world = world
        model = world.model
        self._camera_id = model.camera(FRONT_CAMERA).id
        model.cam_fovy[self._camera_id] = np.degrees(self.config.camera_fovy)
        self._camera: DepthSegmentationCamera | None = None  # made on first use
        self._gray: GrayscaleCamera | None = None
        self.renders = 0
        cfg = self.config
        heights = [(cfg.ray_height, cfg.beam_width)] + ([(cfg.ray_low_height, 0.0)] if cfg.ray_low_height else [])
        # per height: its origin in the chassis frame, each ray's beam and its direction (chassis frame)
        self._ray_sets = [(np.array([world.ego_front, 0.0, h]), *beam_rays(cfg.ray_angles, width))
                          for h, width in heights]
        self._own_geoms = model.body_rootid[model.geom_bodyid] == model.body_rootid[world.car.chassis_id]
        self._ray_groups = np.zeros(6, dtype=np.uint8)
        self._ray_groups[[0, COLLISION_GROUP]] = 1  # what a beam can hit: solid things
        self._was_outside = False
        self._was_on_road = True

    # --- the reading ----------------------------------------------------------------------

    def reset(self) -> None:
        """Forget lane-invasion history (call after ``world.reset``)."""
        self._was_outside = False
        self._was_on_road = True

    def read(self, camera: bool = False) -> SensorReading:
        """Read every sensor; renders the camera only if ``camera`` is True."""
        world, car, data = self.world, self.world.car, self.world.data
        contacts = world.contacts
        return SensorReading(
            camera=self.render() if camera else None,
            collision=Collision(contacts.collided, contacts.strongest_class, contacts.impulse),
            lane_invasion=self._lane_invasion(),
            rays=self.rays(),
            speed=car.speed(data),
            acceleration=self._planar_acceleration(),
            yaw_rate=car.yaw_rate(data),
        )

    def _planar_acceleration(self) -> np.ndarray:
        """Acceleration in the car's frame, [forward, leftward] (m/s^2)."""
        world = self.world
        yaw = world.car.pose(world.data)[2]
        ax, ay = world.car.acceleration(world.data)[:2]
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([c * ax + s * ay, -s * ax + c * ay])

    def render(self) -> CameraFrame:
        """Render the front depth + segmentation camera now."""
        if self._camera is None:
            cfg = self.config
            self._camera = DepthSegmentationCamera(self.world.model, FRONT_CAMERA,
                                                   cfg.camera_width, cfg.camera_height)
        self.renders += 1
        return self._camera.render(self.world.data)

    def render_gray(self) -> np.ndarray:
        """Render the front camera as grayscale now: (height, width) uint8."""
        if self._gray is None:
            cfg = self.config
            self._gray = GrayscaleCamera(self.world.model, FRONT_CAMERA, cfg.camera_width, cfg.camera_height)
        self.renders += 1
        return self._gray.render(self.world.data)

    def rays(self) -> np.ndarray:
        """Ranges (m) of the beams from the front bumper, shape (len(ray_angles),): the nearest
        solid thing along each (up to ``ray_range``), over its one or two heights and, for a
        wide beam (``beam_width``), over the rays across it at ``ray_height``."""
        data, cfg = self.world.data, self.config
        chassis = self.world.car.chassis_id
        rotation = data.xmat[chassis].reshape(3, 3)
        base = data.xpos[chassis]
        if cfg.ray_level:  # yaw only, heights above the ground
            yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
            c, s = np.cos(yaw), np.sin(yaw)
            rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            base = np.array([base[0], base[1], 0.0])
        beams = np.full(len(cfg.ray_angles), cfg.ray_range)
        for offset, beam_of_ray, chassis_directions in self._ray_sets:
            origin = base + rotation @ offset
            directions = chassis_directions @ rotation.T  # (rays, 3), world frame
            count = len(directions)
            geoms, distances = np.zeros(count, dtype=np.int32), np.zeros(count)
            mujoco.mj_multiRay(self.world.model, data, origin, directions.ravel(), self._ray_groups, 1, chassis,
                               geoms, distances, None, count, cfg.ray_range)
            hit = geoms >= 0
            reading = np.where(hit & (distances <= cfg.ray_range), distances, cfg.ray_range)
            for ray in np.flatnonzero(hit & self._own_geoms[np.maximum(geoms, 0)]):  # a wheel in the way: look past it
                reading[ray] = self._cast(origin, directions[ray], chassis)
            np.minimum.at(beams, beam_of_ray, reading)
        return beams

    def _cast(self, origin: np.ndarray, direction: np.ndarray, chassis: int) -> float:
        """Distance (m) along a unit ``direction`` to the first solid thing that is not the ego
        (its wheels are bodies of their own, which ``mj_ray`` cannot exclude at once)."""
        hit = np.zeros(1, dtype=np.int32)
        travelled = 0.0
        for _ in range(4):
            distance = mujoco.mj_ray(self.world.model, self.world.data, origin + travelled * direction, direction,
                                     self._ray_groups, 1, chassis, hit)
            if distance < 0 or travelled + distance > self.config.ray_range:
                return self.config.ray_range
            if not self._own_geoms[hit[0]]:
                return travelled + distance
            travelled += distance + 1e-3
        return self.config.ray_range  # only the ego's own parts in the way: nothing seen

    def _lane_invasion(self) -> LaneInvasion:
        world = self.world
        pose = world.car.pose(world.data)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        corners = pose[:2] + world.footprint @ np.array([[c, s], [-s, c]])
        state = world.frenet()
        corner_s, corner_d, _ = world.route.path.project(corners, state.s[0] - 10.0, state.s[0] + 10.0)
        half_width = 0.5 * world.network.lane(int(state.lane_id[0])).width
        outside = bool(np.any(np.abs(corner_d) > half_width))
        on_road = bool(state.on_road[0])
        reading = LaneInvasion(crossed_marking=outside and not self._was_outside,
                               left_road=self._was_on_road and not on_road,
                               outside_lane=outside)
        self._was_outside, self._was_on_road = outside, on_road
        return reading

    def close(self) -> None:
        for camera in (self._camera, self._gray):
            if camera is not None:
                camera.close()
        self._camera = self._gray = None


def beam_rays(angles: tuple[float, ...], width: float) -> tuple[np.ndarray, np.ndarray]:
    """The rays of beams pointing at ``angles`` (rad, + = left), each ``width`` rad wide: one ray per
    beam for width 0, else rays evenly across it at most :data:`BEAM_RAY_SPACING` apart, ends included.

    Returns ``(beam_of_ray, directions)``: each ray's beam index, shape (rays,), and its unit
    direction in the chassis frame, shape (rays, 3).
    """
    per_beam = 1 if width == 0.0 else int(np.ceil(width / BEAM_RAY_SPACING)) + 1
    offsets = np.linspace(-0.5 * width, 0.5 * width, per_beam)  # [0] for a thin beam
    ray_angles = (np.asarray(angles, dtype=float)[:, None] + offsets[None, :]).ravel()
    beam_of_ray = np.repeat(np.arange(len(angles)), per_beam)
    directions = np.column_stack([np.cos(ray_angles), np.sin(ray_angles), np.zeros(len(ray_angles))])
    return beam_of_ray, directions
