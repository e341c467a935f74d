"""A rollout: the ego follows a route with the classical controller, filmed offscreen.

``mjdrive rollout`` without ``--policy`` runs it; films of trained policies
(``--policy NAME``) share its :class:`Filmer` and :class:`RolloutConfig` from
the learning side (``agents.film``). Everything the user can get wrong is
checked before the first frame renders.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from tqdm import tqdm

from mjdrive.controllers import FollowerConfig, RouteFollower
from mjdrive.perception import EgoState, PerceptionConfig, ground_truth_d_obs, perceive
from mjdrive.render import CameraView
from mjdrive.roads import NETWORKS
from mjdrive.scene import CHASE_CAMERA, SceneConfig
from mjdrive.sensors import SensorRig
from mjdrive.traffic import HighwayTrafficConfig, PedestrianConfig, TownTrafficConfig
from mjdrive.video import VideoWriter
from mjdrive.visualize import sensor_tile
from mjdrive.world import DEFAULT_CONTROL_PERIOD, World

# Cruise speeds per scene (m/s): 30 km/h in town (seed 003), 90 km/h on the highway.
CRUISE_SPEED = {"town": 8.33, "highway": 25.0}


@dataclass(frozen=True)
class RolloutConfig:
    """What to drive and how to film it."""

    scene: str = "town"
    route: int = 0
    seconds: float = 20.0          # simulated seconds (s) filmed; the car stops at the route's end
    out: str = "videos/rollout.mp4"
    width: int = 640
    height: int = 360
    fps: float = 20.0
    seed: int = 0                  # scenery seed (buildings, trees)
    shadows: bool = False          # shadows cost 3x render time on a CPU; see docs
    sensors: bool = False          # tile depth, segmentation, masks and d_obs beside the chase view
    ground_truth: bool = False     # with sensors: also show d_obs from the poses (for checking)
    traffic: int = 0               # other vehicles (IDM + MOBIL on the highway; lights in town)
    pedestrians: int = 0           # walkers on the town's sidewalks

    def validate(self) -> None:
        if self.scene not in NETWORKS:
            raise ValueError(f"scene must be one of {sorted(NETWORKS)}, got {self.scene!r}")
        if not (np.isfinite(self.seconds) and 0 < self.seconds <= 3600):
            raise ValueError(f"seconds must be in (0, 3600], got {self.seconds}")
        # A frame shows the world after a control step, so at most one per step.
        max_fps = 1.0 / DEFAULT_CONTROL_PERIOD
        if not (np.isfinite(self.fps) and 1 <= self.fps <= max_fps):
            raise ValueError(f"fps must be in [1, {max_fps:g}] (the control rate), got {self.fps}")
        if not (0 <= self.traffic <= 200):
            raise ValueError(f"traffic must be in [0, 200] vehicles, got {self.traffic}")
        if not (0 <= self.pedestrians <= 200):
            raise ValueError(f"pedestrians must be in [0, 200], got {self.pedestrians}")
        if self.pedestrians and self.scene != "town":
            raise ValueError("pedestrians walk the town's sidewalks: use --scene town")
        if round(self.seconds * self.fps) < 1:
            raise ValueError(f"seconds x fps must give at least one frame, got {self.seconds} s at {self.fps} fps")
        if self.ground_truth and not self.sensors:
            raise ValueError("ground_truth shows d_obs from the poses beside the sensor panels: it needs sensors")
        for name in ("width", "height"):
            value = getattr(self, name)
            if not (16 <= value <= 1920 and value % 2 == 0):
                raise ValueError(f"{name} must be an even number of pixels in [16, 1920], got {value}")


@dataclass
class RolloutSummary:
    """What happened: distance (m), lateral error (m), heading error (deg), collisions."""

    scene: str
    route: str
    frames: int = 0
    sim_seconds: float = 0.0
    distance: float = 0.0
    mean_abs_d: float = 0.0
    max_abs_phi_deg: float = 0.0
    collisions: int = 0
    completed: bool = False
    path: str = ""
    d_trace: list[float] = field(default_factory=list, repr=False)

    def lines(self) -> list[str]:
        return [
            f"video        {self.path} ({self.frames} frames)",
            f"scene/route  {self.scene} / {self.route}",
            f"simulated    {self.sim_seconds:.1f} s, route {'completed' if self.completed else 'not completed'}",
            f"distance     {self.distance:.1f} m",
            f"mean |d|     {self.mean_abs_d:.3f} m",
            f"max |phi|    {self.max_abs_phi_deg:.1f} deg",
            f"collisions   {self.collisions}",
        ]


def overlay(frame: np.ndarray, text: str) -> np.ndarray:
    """Draw status lines (separated by newlines) at the top-left of an RGB frame (in place)."""
    scale = max(0.4, frame.shape[0] / 720)
    lines = text.splitlines()
    step = int(40 * scale)
    width = max(cv2.getTextSize(line, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] for line in lines)
    box = frame[:step * len(lines) + int(12 * scale), :width + int(20 * scale)]
    box[:] = box // 3  # darken behind the text so it reads on any background
    for i, line in enumerate(lines):
        origin = (int(10 * scale), int(28 * scale) + step * i)
        cv2.putText(frame, line, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return frame


class Filmer:
    """Renders one video frame of ``world``: the chase view, and with sensors the tiled panels."""

    def __init__(self, world: World, config: RolloutConfig):
        self.world = world
        self.camera = CameraView(world.model, config.width, config.height, CHASE_CAMERA, config.shadows)
        self.rig = SensorRig(world) if config.sensors else None
        self.perception = PerceptionConfig()
        self.ground_truth = config.ground_truth
        self.size = (config.width + (config.height if config.sensors else 0), config.height)

    def frame(self, text: str) -> np.ndarray:
        chase = overlay(self.camera.render(self.world.data), text)
        if self.rig is None:
            return chase
        world = self.world
        camera = self.rig.render()
        ego = EgoState.of(world)
        percept = perceive(camera, world.network, ego, self.perception)
        truth = None
        if self.ground_truth:
            truth = ground_truth_d_obs(world.network, ego, world.traffic_footprints(), self.perception)
        return sensor_tile(chase, camera.classes, percept, self.perception.max_range, truth)

    def close(self) -> None:
        self.camera.close()
        if self.rig is not None:
            self.rig.close()


def _traffic(config: RolloutConfig):
    """The traffic configuration a rollout asks for, or None."""
    if config.traffic == 0 and config.pedestrians == 0:
        return None
    if config.scene == "highway":
        return HighwayTrafficConfig(vehicles=config.traffic)
    return TownTrafficConfig(vehicles=config.traffic, pedestrians=PedestrianConfig(count=config.pedestrians))


def run_rollout(config: RolloutConfig, progress: bool = True) -> RolloutSummary:
    """Drive ``config.route`` of ``config.scene`` and write the video to ``config.out``.

    Raises ValueError/IndexError for bad settings and OSError for an
    unwritable path, all before rendering; an interrupted run leaves no file.
    """
    config.validate()
    world = World(config.scene, scene_config=SceneConfig(seed=config.seed), traffic=_traffic(config))
    world.reset(config.route, seed=config.seed)
    follower = RouteFollower(world.route, world.car.params,
                             FollowerConfig(cruise_speed=CRUISE_SPEED[config.scene]))
    summary = RolloutSummary(config.scene, world.route.name)
    frame_period = 1.0 / config.fps
    total_frames = int(round(config.seconds * config.fps))
    abs_d, abs_phi, in_collision = [], [], False
    filmer = Filmer(world, config)
    with VideoWriter(config.out, config.fps, filmer.size) as video, \
            tqdm(total=total_frames, desc="rendering", unit="frame", disable=not progress) as bar:
        next_frame = 0.0
        while video.frames_written < total_frames:
            state = world.frenet()
            speed = world.car.speed(world.data)
            if world.time + 1e-9 >= next_frame:
                text = (f"t {world.time:5.1f} s  v {3.6 * speed:5.1f} km/h  d {state.d[0]:+.2f} m  "
                        f"phi {np.degrees(state.phi[0]):+5.1f} deg")
                video.write(filmer.frame(text))
                next_frame += frame_period
                bar.update(1)
            abs_d.append(abs(state.d[0]))
            abs_phi.append(abs(state.phi[0]))
            # At the route's end the follower holds the car still; filming goes on.
            summary.completed |= bool(state.s[0] >= world.route.length - 0.5)
            touching = len(world.collisions()) > 0
            summary.collisions += touching and not in_collision  # count onsets, not steps
            in_collision = touching
            summary.distance += abs(speed) * world.control_period
            leader = world.traffic.ego_leader if world.traffic is not None else None
            world.step(follower(world.car.pose(world.data), speed, state.s[0], world.control_period, leader))
    filmer.close()
    summary.frames = video.frames_written
    summary.sim_seconds = world.time
    summary.mean_abs_d = float(np.mean(abs_d))
    summary.max_abs_phi_deg = float(np.degrees(np.max(abs_phi)))
    summary.path = str(video.path)
    summary.d_trace = [float(v) for v in abs_d]
    return summary
