"""Seed 003's camera steering task: steer from a camera image and the speed alone.

The policy sees the front camera as an ``image_size`` square image (uint8) and
the car's speed, and picks one of 13 steering
values evenly spread over [-0.75, 0.75] (CARLA steer, negative = left). A PI
speed controller holds 30 km/h underneath (seed 003 IV.D), easing off behind
the car or red light ahead (the traffic model's gap, IDM), so that a crash is
the steering's doing. Decisions run at 20 Hz, seed 003's loop rate.

Which image (``image``, :data:`IMAGE_INPUTS`): seed 003's 128 x 128 grayscale
frame (``gray``, one channel), or the same camera's segmentation and depth, the
mission's own sensors: ``masks`` (road, lane-marking and obstacle masks, 0 or
255) and ``masks_depth`` (the same and a depth channel, 255 at the camera
falling to 0 at ``depth_range``). ``frame_stack`` > 1 stacks the last frames
along the channels, oldest first (the first frame of an episode repeated), so
that the policy can see how the view moves; the image is (channels x
frame_stack, image_size, image_size).

Seed 003 gives the reward only in words: "positive rewards encourage smooth
lane-following and target-speed maintenance; collision and lane-departure
events trigger penalty signals". Per step here:
    lane_reward * max(0, 1 - |d| / lane_reward_width)
  + speed_reward * max(0, 1 - |v - v_target| / v_target)
  + progress_reward * v cos(phi) / v_target
  + guide_reward * max(0, 1 - |steer - steer_guide| / guide_width)
  + collision_penalty [collision] + departure_penalty [departure]
where a departure is |d| > departure_distance (into the oncoming lane) or the
car's centre leaving the road (over the curb on the right). ``steer_guide`` is the
pure-pursuit steer along the route (seed 000's guide pi_sub, clipped to the bins'
range) at the decision: a reward from the route's geometry, which the policy never
sees, for turning as the road turns (off by default: seed 003 has no such term).
Episodes end on a collision, a lane departure, the route's end, or after
``max_steps``. A camera cannot tell where a route turns, so the task drives
the town's straight routes (3-6), through two intersections each, among traffic.
With ``command`` the policy is also told the manoeuvre at the next junction (follow
the lane, turn left, turn right, go straight: CARLA's conditional driving), and the
turning routes (0-2, ``routes=(0, 1, 2)``) become drivable; there ``curve_speed``
lets the speed controller slow for the corners as CARLA's local planner does (the
route's speed profile under ``speed_control.max_lateral_accel``): a right turn at
30 km/h would ask some 11 m/s^2 of the tyres. The speed term then rewards the
planned speed.
The town is ``town`` (a :class:`~mjdrive.roads.town.TownConfig`: blocks, pitch, lane
width, ...; ``task.town.lane_width=3.0``): the routes exist in every layout it accepts;
``lane_reward_width`` and ``departure_distance`` are metres, not lane widths.

``action_mode="continuous"`` takes CARLA's controls directly, (throttle, steer,
brake) in [0, 1] x [-1, 1] x [0, 1], for continuous-control learners: the policy
holds the speed itself (no PID, no easing off behind traffic), and the reward
is the same.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from mjdrive.checks import check_range
from mjdrive.controllers import FollowerConfig, PurePursuit, SpeedPID, speed_profile
from mjdrive.roads import wrap_angle
from mjdrive.roads.town import STRAIGHT_ROUTES, TownConfig, make_town
from mjdrive.scene import SceneConfig
from mjdrive.semantics import SemanticClass
from mjdrive.sensors import SensorConfig, SensorRig
from mjdrive.tasks.base import (
    COLLISION,
    COMPLETED,
    CONTROL_SPEC,
    OFF_ROAD,
    RUNNING,
    ImageSpec,
    ObservationSpec,
    TaskBase,
    check_action_mode,
    observation_vector,
    start_on_route,
    summed,
)
from mjdrive.traffic import TownTrafficConfig
from mjdrive.traffic.idm import IDMConfig, idm_acceleration
from mjdrive.vehicle import Controls
from mjdrive.world import World

OBSERVATION_KEY = "pixels"
SPEED_KEY = "pixels_speed"
COMMAND_KEY = "pixels_command"
# The high-level command at the next junction, one-hot (CARLA's conditional driving): in this order.
COMMANDS = ("follow_lane", "turn_left", "turn_right", "go_straight")
FOLLOW_LANE, TURN_LEFT, TURN_RIGHT, GO_STRAIGHT = range(len(COMMANDS))

# The channels of each camera input, in order: a mask channel is 255 where the pixel is of
# one of its classes, depth is 255 * (1 - depth / depth_range) clipped to [0, 255].
IMAGE_INPUTS: dict[str, tuple[str, ...]] = {
    "gray": ("gray",),                                               # seed 003
    "masks": ("road", "lane_marking", "obstacle"),
    "masks_depth": ("road", "lane_marking", "obstacle", "depth"),
}
MASK_CLASSES: dict[str, tuple[SemanticClass, ...]] = {
    "road": (SemanticClass.ROAD,),
    "lane_marking": (SemanticClass.LANE_MARKING,),
    "obstacle": (SemanticClass.VEHICLE, SemanticClass.PEDESTRIAN, SemanticClass.PROP),
}


@dataclass(frozen=True)
class PixelConfig:
    """The camera steering task (SI units); seed 003's values where it gives them. ``town`` is the
    town's layout (:class:`~mjdrive.roads.town.TownConfig`, ``task.town.lane_width=3.0``)."""

    steering_bins: int = 13              # seed 003: thirteen steering commands ...
    max_steer: float = 0.75              # ... spanning -0.75 to +0.75 (CARLA steer)
    target_speed: float = 30.0 / 3.6     # m/s: the PID holds 30 km/h (seed 003 IV.D)
    image_size: int = 128                # pixels: 128 x 128 grayscale (seed 003 IV)
    image: str = "gray"                  # which camera image: a key of IMAGE_INPUTS (seed 003: gray)
    depth_range: float = 50.0            # m: the depth channel's far end (masks_depth)
    frame_stack: int = 1                 # the last this many frames, stacked along the channels
    max_speed: float = 20.0              # m/s: the speed input's upper bound
    lane_reward: float = 1.0             # per step at the lane centre ...
    lane_reward_width: float = 1.75      # m: ... falling to 0 at this |d| (half a town lane)
    speed_reward: float = 0.5            # per step at the target speed
    progress_reward: float = 0.0         # per step at the target speed along the lane (v cos(phi) / v_target)
    guide_reward: float = 0.0            # per decision steering as the pure-pursuit guide does ...
    guide_width: float = 0.25            # ... falling to 0 this far from its steer (CARLA steer)
    collision_penalty: float = -100.0
    departure_penalty: float = -100.0
    departure_distance: float = 2.0      # m of |d| that is a lane departure, as is leaving the road (ends it)
    max_steps: int = 1000                # seed 003's longest episodes: about 1000 steps
    routes: tuple[int, ...] = STRAIGHT_ROUTES
    command: bool = False                # also give the policy the command at the next junction (COMMANDS) ...
    command_distance: float = 20.0       # m: ... from this far before the junction until through it
    curve_speed: bool = False            # the PID also slows for the route's curves (speed_control's limits)
    random_start: bool = True            # start anywhere along the first 70 % of the route ...
    start_offset: float = 0.5            # m: ... up to this far off the lane centre ...
    start_heading: float = 0.1           # rad: ... and turned up to this much
    traffic: int = 10                    # other cars in town (seed 003: NPC vehicles)
    follow_traffic: bool = True          # the speed controller slows behind the car or red light ahead
    control_period: float = 0.05         # s: the camera and controllers run at 20 Hz (seed 003 VI) ...
    action_repeat: int = 1               # ... and a decision holds for this many periods
    action_mode: str = "discrete"        # "discrete": the steering bins and the PID; "continuous": CARLA's controls
    scenery_seed: int = 0
    town: TownConfig = field(default_factory=TownConfig)  # the town's layout (blocks, pitch, lane width, ...)
    speed_control: FollowerConfig = field(default_factory=FollowerConfig)  # its speed_kp / speed_ki
    guide: FollowerConfig = field(default_factory=FollowerConfig)  # the guide's lookahead (guide_reward)
    idm: IDMConfig = field(default_factory=IDMConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)

    def validate(self) -> None:
        check_range("PixelConfig.steering_bins", self.steering_bins, 2, 101, integer=True)
        check_range("PixelConfig.max_steer", self.max_steer, 0.05, 1.0)
        check_range("PixelConfig.target_speed", self.target_speed, 0.5, 30.0, "m/s")
        check_range("PixelConfig.image_size", self.image_size, 16, 512, "pixels", integer=True)
        if self.image not in IMAGE_INPUTS:
            raise ValueError(f"PixelConfig.image must be one of {sorted(IMAGE_INPUTS)}, got {self.image!r}")
        check_range("PixelConfig.depth_range", self.depth_range, 1.0, 500.0, "m")
        check_range("PixelConfig.frame_stack", self.frame_stack, 1, 8, integer=True)
        check_range("PixelConfig.progress_reward", self.progress_reward, 0.0, 100.0)
        check_range("PixelConfig.guide_reward", self.guide_reward, 0.0, 100.0)
        check_range("PixelConfig.guide_width", self.guide_width, 0.01, 2.0, "CARLA steer")
        check_range("PixelConfig.max_speed", self.max_speed, self.target_speed, 70.0, "m/s")
        check_range("PixelConfig.lane_reward_width", self.lane_reward_width, 0.1, 10.0, "m")
        check_range("PixelConfig.departure_distance", self.departure_distance, 0.5, 10.0, "m")
        check_range("PixelConfig.max_steps", self.max_steps, 1, 100_000, integer=True)
        check_range("PixelConfig.start_offset", self.start_offset, 0.0, 1.5, "m")
        check_range("PixelConfig.start_heading", self.start_heading, 0.0, 0.5, "rad")
        check_range("PixelConfig.traffic", self.traffic, 0, 200, integer=True)
        check_range("PixelConfig.control_period", self.control_period, 0.01, 0.5, "s")
        default = SensorConfig()
        for name in ("camera_width", "camera_height"):
            size = getattr(self.sensors, name)
            if size not in (getattr(default, name), self.image_size):
                raise ValueError(f"PixelConfig.sensors.{name} ({size}) is set by PixelConfig.image_size "
                                 f"({self.image_size}), which wins: set image_size instead")
        check_range("PixelConfig.action_repeat", self.action_repeat, 1, 20, integer=True)
        check_range("PixelConfig.command_distance", self.command_distance, 0.0, 100.0, "m")
        if not self.routes or any(r not in range(7) for r in self.routes):
            raise ValueError(f"PixelConfig.routes must be town route indices in [0, 6], got {self.routes!r}")
        check_action_mode("PixelConfig", self.action_mode)
        self.speed_control.validate()
        self.guide.validate()
        self.sensors.validate()
        self.town.validate()


def junction_commands(route) -> list[tuple[float, float, int]]:
    """The junctions along ``route`` (a :class:`~mjdrive.roads.network.Route`): for each lane of it
    that crosses a junction (a connector, named "node ..."), its start and end arc lengths (m) and
    its manoeuvre, TURN_LEFT, TURN_RIGHT or GO_STRAIGHT, from the heading it turns through."""
    junctions = []
    for lane, start in zip(route.lanes, route.lane_start):
        if not lane.name.startswith("node"):
            continue
        headings = lane.path.heading(np.array([0.0, lane.length]))
        turn = float(wrap_angle(headings[1] - headings[0]))  # rad, + = left
        manoeuvre = TURN_LEFT if turn > np.pi / 4 else TURN_RIGHT if turn < -np.pi / 4 else GO_STRAIGHT
        junctions.append((float(start), float(start + lane.length), manoeuvre))
    return junctions


def steering_values(config: PixelConfig) -> np.ndarray:
    """The CARLA steer of each action, (steering_bins,), evenly from -max_steer to +max_steer."""
    return np.linspace(-config.max_steer, config.max_steer, config.steering_bins)


class PixelTask(TaskBase):
    """One world of the camera steering task; see the module docstring."""

    name = "pixels"
    observation_key = OBSERVATION_KEY
    policy_keys = (OBSERVATION_KEY, SPEED_KEY)  # the image, then the speed
    info_keys = ("reason", "route", "speed", "d", "phi", "s", "x", "y", "steer", "guide_steer")

    def __init__(self, config: PixelConfig | None = None):
        self.config = cfg = config or PixelConfig()
        cfg.validate()
        self.observation_specs = self.policy_specs(cfg)
        self.steers = steering_values(cfg)
        self.num_actions = cfg.steering_bins
        self.control_spec = CONTROL_SPEC if cfg.action_mode == "continuous" else None
        self._given: Controls | None = None  # the continuous mode's controls for this decision
        sensors = replace(cfg.sensors, camera_width=cfg.image_size, camera_height=cfg.image_size)
        traffic = TownTrafficConfig(vehicles=cfg.traffic) if cfg.traffic else None
        self.world = World(make_town(cfg.town), control_period=cfg.control_period, traffic=traffic,
                           scene_config=SceneConfig(seed=cfg.scenery_seed))
        self.rig = SensorRig(self.world, sensors)
        self.speed_pid = SpeedPID(cfg.speed_control)
        self.controls_per_decision = cfg.action_repeat
        self.max_decisions = cfg.max_steps
        self._steer = 0.0
        self._guide: PurePursuit | None = None
        self._guide_steer = 0.0  # the guide's steer at this decision (guide_reward)
        self._collided = False
        self._state = None
        self._departed = False
        self._frames: deque[np.ndarray] = deque(maxlen=cfg.frame_stack)
        self.policy_keys = self.input_keys(cfg)
        self._junctions: list[tuple[float, float, int]] = []
        self._curve_profile: tuple[np.ndarray, np.ndarray] | None = None  # (s m, v m/s) with curve_speed

    @classmethod
    def policy_specs(cls, config: PixelConfig) -> dict:
        """The policy's inputs from the config alone: the image, the speed and, with ``command``, the
        command at the next junction."""
        size, channels = config.image_size, len(IMAGE_INPUTS[config.image]) * config.frame_stack
        specs = {OBSERVATION_KEY: ImageSpec((channels, size, size)),
                 SPEED_KEY: ObservationSpec(("v",), (0.0,), (config.max_speed,))}
        if config.command:
            specs[COMMAND_KEY] = ObservationSpec(COMMANDS, (0.0,) * len(COMMANDS), (1.0,) * len(COMMANDS))
        return specs

    @classmethod
    def action_count(cls, config: PixelConfig) -> int:
        return config.steering_bins

    # --- episodes ---------------------------------------------------------------------

    def begin_episode(self, rng: np.random.Generator, route: int | None) -> None:
        """On ``route`` (default: drawn from ``config.routes``), off the lane centre with ``random_start``."""
        cfg, world = self.config, self.world
        s, speed = start_on_route(world, rng, cfg.routes, cfg.random_start, cfg.target_speed, route)
        if cfg.random_start:  # off the centre line, so the policy meets corrections from the start
            x, y, yaw = world.route.start_pose(s)
            offset = rng.uniform(-cfg.start_offset, cfg.start_offset)
            turn = rng.uniform(-cfg.start_heading, cfg.start_heading)
            world.car.place(world.data, x - offset * np.sin(yaw), y + offset * np.cos(yaw), yaw + turn, speed)
        self.rig.reset()
        self.speed_pid.reset()
        self._frames.clear()
        self._state = None
        self._junctions = junction_commands(world.route)
        self._guide = PurePursuit(world.route, world.car.params, cfg.guide)
        if cfg.curve_speed:
            self._curve_profile = speed_profile(world.route, replace(cfg.speed_control, cruise_speed=cfg.target_speed))

    # --- one decision: a steering bin (0 = full left) held for action_repeat periods ----

    def apply(self, action: int | Controls) -> None:
        if isinstance(action, Controls):
            self._given, self._steer = action, action.steer
        else:
            self._steer = float(self.steers[action])
        self._guide_steer = self.guide_steer()
        self._collided = False

    def controls(self) -> Controls:
        if self._given is not None:
            return self._given
        world = self.world
        speed = world.car.speed(world.data)
        throttle, brake = self.speed_pid.pedals(self._target_speed(speed), speed, world.control_period)
        return Controls(throttle=throttle, steer=self._steer, brake=brake)

    def after_control_step(self) -> bool:
        self._collided = self._collided or self.world.contacts.collided
        return self._collided

    def measure(self) -> None:
        """The Frenet state, and whether the car departed: into the oncoming lane beyond
        departure_distance, or over the curb on the right (its centre off the road, 1.75 m
        from the lane centre in town); the on-road test runs only when |d| leaves it open."""
        self._state = state = self.world.frenet()
        self._departed = abs(float(state.d[0])) > self.config.departure_distance or not bool(state.on_road[0])

    def end_reason(self) -> int:
        if self._collided:
            return COLLISION
        if self._departed:
            return OFF_ROAD
        if self._state.s[0] >= self.world.route.length - 2.0:
            return COMPLETED
        return RUNNING

    def reward(self, reason: int) -> tuple[float, dict[str, float]]:
        cfg, world = self.config, self.world
        d, speed = float(self._state.d[0]), world.car.speed(world.data)
        return summed({
            "lane": cfg.lane_reward * max(0.0, 1.0 - abs(d) / cfg.lane_reward_width),
            "speed": cfg.speed_reward * max(0.0, 1.0 - abs(speed - self._planned_speed()) / cfg.target_speed),
            "progress": cfg.progress_reward * speed * float(np.cos(self._state.phi[0])) / cfg.target_speed,
            "guide": cfg.guide_reward * max(0.0, 1.0 - abs(self._steer - self._guide_steer) / cfg.guide_width),
            "collision": cfg.collision_penalty * float(self._collided),
            "departure": cfg.departure_penalty * float(self._departed and not self._collided),
        })

    def info(self) -> dict[str, float]:
        world, state = self.world, self._state
        x, y, _ = world.car.pose(world.data)
        return {"route": float(world.route_index), "speed": world.car.speed(world.data), "d": float(state.d[0]),
                "phi": float(state.phi[0]), "s": float(state.s[0]), "x": float(x), "y": float(y),
                "steer": self._steer, "guide_steer": self._guide_steer}

    def guide_steer(self) -> float:
        """The pure-pursuit guide's CARLA steer now along the route, clipped to +-max_steer."""
        world, limit = self.world, self.config.max_steer
        steer = self._guide.steer(world.car.pose(world.data), world.car.speed(world.data), world.progress)
        return min(max(steer, -limit), limit)

    def _planned_speed(self) -> float:
        """30 km/h or, with ``curve_speed``, the route's speed profile where the car is (m/s):
        slower in a curve, and braking for it at ``speed_control.max_decel`` before."""
        if not self.config.curve_speed:
            return self.config.target_speed
        s = float(self._state.s[0]) if self._state is not None else 0.0
        return float(np.interp(s, *self._curve_profile))

    def _target_speed(self, speed: float) -> float:
        """The planned speed, or less behind the car or red light ahead (IDM one second ahead)."""
        cfg, traffic, planned = self.config, self.world.traffic, self._planned_speed()
        if not cfg.follow_traffic or traffic is None:
            return planned
        gap, leader_speed = traffic.ego_leader
        accel = float(idm_acceleration(speed, planned, gap, leader_speed, cfg.idm))
        return min(planned, max(0.0, speed + accel))

    def observe(self) -> dict[str, np.ndarray]:
        """The policy's inputs now (renders the camera): image (C x frame_stack, H, W) uint8, speed (1,) m/s."""
        frame = self.camera_image()
        while len(self._frames) < self._frames.maxlen - 1:  # an episode's first frame stands in for the ones before
            self._frames.append(frame)
        self._frames.append(frame)
        speed = self.world.car.speed(self.world.data)
        observations = {OBSERVATION_KEY: np.concatenate(self._frames, axis=0),
                        SPEED_KEY: observation_vector(self.observation_specs[SPEED_KEY], {"v": speed})}
        if self.config.command:
            observations[COMMAND_KEY] = np.eye(len(COMMANDS), dtype=np.float32)[self.command()]
        return observations

    def command(self) -> int:
        """The command now (an index of COMMANDS): the next junction's manoeuvre from
        ``command_distance`` before it until the car is through, else follow the lane."""
        state = self._state if self._state is not None else self.world.frenet()
        s = float(state.s[0])
        for start, end, manoeuvre in self._junctions:
            if start - self.config.command_distance <= s < end:
                return manoeuvre
        return FOLLOW_LANE

    def camera_image(self) -> np.ndarray:
        """The front camera now as ``config.image``'s channels: (C, H, W) uint8."""
        cfg = self.config
        if cfg.image == "gray":
            return self.rig.render_gray()[None]
        frame = self.rig.render()
        channels = []
        for name in IMAGE_INPUTS[cfg.image]:
            if name == "depth":
                nearness = 1.0 - np.minimum(frame.depth, cfg.depth_range) / cfg.depth_range
                channels.append((255.0 * nearness).astype(np.uint8))
            else:
                channels.append(255 * np.isin(frame.classes, MASK_CLASSES[name]).astype(np.uint8))
        return np.stack(channels)
