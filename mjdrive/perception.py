"""Seed 000's preprocessing (section IV.A, Fig. 2): depth + segmentation -> d_obs.

1. Drop the pixels that belong to the opposing lanes: back-project pixels
   with their depth into the world and ask the road network which lanes, and
   which directions of travel, they fall in.
2. A distance map: the range from the camera along each pixel's ray.
3. Binary masks of vehicles and of pedestrians.
4. Per class, the mean distance within its mask inside a region of interest
   ahead (``statistic="mean"``; the default is a low percentile, see
   :class:`PerceptionConfig`); d_obs is the minimum over the classes, or
   ``max_range`` when nothing is seen.

Choices where the paper is silent, kept in :class:`PerceptionConfig`:
distances are measured from the ego's front bumper along its heading (a gap,
what a braking policy needs), not from the camera; the region of interest is
the ego's route lane ahead (half a lane width plus a margin either side of
its centre, up to ``max_range``), found from the same back-projection.

Pure functions of images and road geometry: nothing here renders or reads
MuJoCo state. :func:`ground_truth_d_obs` computes the same quantity from
object poses, for tests and for measuring perception error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.camera import CameraFrame
from mjdrive.roads import RoadNetwork, Route
from mjdrive.semantics import SemanticClass

STATISTICS = ("mean", "median", "p10", "min")


@dataclass(frozen=True)
class PerceptionConfig:
    """Perception settings (SI units)."""

    # Seed 000 compares d_obs with thresholds of 100 and 150 in CARLA's own
    # units; 60 m is about what a 128-pixel camera resolves a car at.
    max_range: float = 60.0
    obstacle_classes: tuple[int, ...] = (SemanticClass.VEHICLE, SemanticClass.PEDESTRIAN)
    drop_opposing_lanes: bool = True
    corridor_margin: float = 0.5   # m beyond half a lane width either side of its centre
    # Seed 000 takes the mean; the 10th percentile of the pixels' distances is
    # the default because the mean was measured 0.3-0.4 m long (a car's cabin
    # stands 0.85 m behind its tail, and its side shows when seen at an angle):
    # see docs/perception.md and scripts/eval_perception.py.
    statistic: str = "p10"
    min_pixels: int = 3            # a class needs this many pixels in the region to count

    def validate(self) -> None:
        if self.statistic not in STATISTICS:
            raise ValueError(f"PerceptionConfig.statistic must be one of {STATISTICS}, got {self.statistic!r}")
        if not (1.0 <= self.max_range <= 500.0):
            raise ValueError(f"PerceptionConfig.max_range must be in [1, 500] m, got {self.max_range}")
        if not (0.0 <= self.corridor_margin <= 5.0):
            raise ValueError(f"PerceptionConfig.corridor_margin must be in [0, 5] m, got {self.corridor_margin}")


@dataclass(frozen=True)
class EgoState:
    """What perception needs to know of the ego: pose [x, y, yaw], route and progress.

    Attributes:
        pose: [x, y, yaw] of the car's origin (m, rad).
        front: distance (m) from the origin forward to the front bumper.
        route: the route the ego follows.
        s: the ego's progress along it (m).
    """

    pose: np.ndarray
    front: float
    route: Route
    s: float

    @classmethod
    def of(cls, world) -> EgoState:
        """The ego of a :class:`~mjdrive.world.World` as it stands (progress as last tracked)."""
        return cls(world.car.pose(world.data), world.ego_front, world.route, world.progress)

    @property
    def heading(self) -> np.ndarray:
        return np.array([np.cos(self.pose[2]), np.sin(self.pose[2])])

    @property
    def bumper(self) -> np.ndarray:
        return self.pose[:2] + self.front * self.heading


@dataclass(frozen=True)
class Percept:
    """What perception made of one frame.

    Attributes:
        d_obs: distance (m) from the front bumper to the closest obstacle ahead.
        per_class: class id -> that class's distance (m), for classes seen.
        distance_map: range (m) from the camera along each pixel's ray, (H, W).
        masks: class id -> (H, W) bool mask of that class in the raw image.
        opposing: (H, W) bool, obstacle pixels dropped as opposing-lane traffic.
        used: (H, W) bool, the obstacle pixels that entered d_obs.
    """

    d_obs: float
    per_class: dict[int, float]
    distance_map: np.ndarray
    masks: dict[int, np.ndarray]
    opposing: np.ndarray
    used: np.ndarray


def perceive(frame: CameraFrame, network: RoadNetwork, ego: EgoState,
             config: PerceptionConfig | None = None) -> Percept:
    """Seed 000's pipeline on one depth + segmentation frame; see the module docstring."""
    config = config or PerceptionConfig()
    config.validate()
    distance_map = frame.distance()
    masks = {int(c): frame.classes == c for c in config.obstacle_classes}
    obstacle = np.logical_or.reduce(list(masks.values()))
    rows, cols = np.nonzero(obstacle)
    opposing = np.zeros_like(obstacle)
    used = np.zeros_like(obstacle)
    per_class: dict[int, float] = {}
    if len(rows):
        points = frame.world_points(obstacle)[:, :2]  # row-major order, as np.nonzero
        keep = np.ones(len(points), dtype=bool)
        if config.drop_opposing_lanes:
            _, against = network.lane_directions(points, ego.pose[2],
                                                 near=(*ego.pose[:2], config.max_range + 10.0))
            opposing[rows[against], cols[against]] = True
            keep &= ~against
        keep &= _in_corridor(points, network, ego, config)
        gaps = (points - ego.bumper) @ ego.heading
        keep &= (gaps > -1.0) & (gaps <= config.max_range)
        used[rows[keep], cols[keep]] = True
        pixel_class = frame.classes[rows, cols]
        for cls in masks:
            selected = gaps[keep & (pixel_class == cls)]
            if len(selected) >= config.min_pixels:
                per_class[cls] = _statistic(selected, config.statistic)
    d_obs = min([config.max_range, *per_class.values()])
    return Percept(float(np.clip(d_obs, 0.0, config.max_range)), per_class, distance_map,
                   masks, opposing, used)


def _in_corridor(points: np.ndarray, network: RoadNetwork, ego: EgoState,
                 config: PerceptionConfig) -> np.ndarray:
    """Whether points (K, 2) lie in the ego's route lane ahead, within the margin."""
    s, d, _ = ego.route.path.project(points, ego.s - 5.0, ego.s + config.max_range + 10.0)
    widths = np.array([network.lane(int(i)).width for i in ego.route.lane_at(s)])
    return (np.abs(d) <= 0.5 * widths + config.corridor_margin) & (s >= ego.s)


def _statistic(values: np.ndarray, name: str) -> float:
    if name == "mean":
        return float(values.mean())
    if name == "median":
        return float(np.median(values))
    if name == "p10":
        return float(np.percentile(values, 10))
    return float(values.min())


def ground_truth_d_obs(network: RoadNetwork, ego: EgoState, footprints: np.ndarray,
                       config: PerceptionConfig | None = None) -> float:
    """d_obs from object poses: the gap (m) from the ego's bumper to the nearest
    obstacle footprint in its route lane ahead, or ``max_range``.

    Args:
        footprints: corners of each obstacle's footprint in the world, (K, 4, 2) m.

    An obstacle counts if any point of its outline lies in the same corridor
    that :func:`perceive` looks in; its gap is measured along the ego's heading
    to the nearest such point. For testing and measuring perception only.
    """
    config = config or PerceptionConfig()
    footprints = np.asarray(footprints, dtype=float).reshape(-1, 4, 2)
    if not len(footprints):
        return config.max_range
    outline = _outline_points(footprints).reshape(-1, 2)
    inside = _in_corridor(outline, network, ego, config)
    gaps = (outline - ego.bumper) @ ego.heading
    ahead = inside & (gaps > -1.0)
    if not ahead.any():
        return config.max_range
    return float(np.clip(gaps[ahead].min(), 0.0, config.max_range))


def _outline_points(footprints: np.ndarray, per_edge: int = 8) -> np.ndarray:
    """Points along the edges of each footprint, (K, 4 * per_edge, 2)."""
    start = footprints
    end = np.roll(footprints, -1, axis=1)
    t = np.linspace(0.0, 1.0, per_edge, endpoint=False)[None, None, :, None]
    points = start[:, :, None, :] + t * (end - start)[:, :, None, :]
    return points.reshape(len(footprints), -1, 2)
