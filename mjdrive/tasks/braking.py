"""Seed 000's braking task (IV.D.a): stop behind a car ahead without hitting it.

A straight stretch of the highway's middle lane; a parked car stands a random
gap ahead of the ego, which starts at a random speed. The policy sees
[d_obs, v, coll], where d_obs comes from the rendered depth and segmentation
images through :func:`mjdrive.perception.perceive` (or from the poses with
``ground_truth=True``, for tests), and chooses brake (0) or drive (1).

Reward, seed 000 eq. 4 (its "2" is a lost "and"):
    -20 [v < 1 and d_obs > far_distance] + 200 [v = 0 and d_obs < near_distance] - 400 [collision]
The reward judges the true gap (from the poses), the policy sees the
perceived one. The episode ends (terminated) on a collision or when the car
stands within ``near_distance`` of the obstacle, and is truncated at
``max_seconds``. Each action is held for ``decision_period``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjdrive.checks import check_interval, check_range
from mjdrive.perception import EgoState, PerceptionConfig, ground_truth_d_obs, perceive
from mjdrive.sensors import SensorConfig, SensorRig
from mjdrive.tasks.actions import BRAKING_ACTIONS, ActionConfig, table_controls
from mjdrive.tasks.base import (
    COLLISION,
    RUNNING,
    STOPPED,
    ObservationSpec,
    TaskBase,
    decisions_in,
    observation_vector,
    reject_route,
    summed,
)
from mjdrive.world import World

OBSERVATION_KEY = "braking_observation"


@dataclass(frozen=True)
class BrakingConfig:
    """The braking task (SI units); reward values from seed 000 eq. 4."""

    # Seed 000 eq. 4 rewards standing "within 150" and penalises stalling
    # "beyond 100", in CARLA units it does not state. In metres: stand within
    # 8 m (a few metres behind the car, as a driver queues). The paper's stall
    # threshold lies below its standing one (100 < 150), so there is no
    # distance at which standing still is free; 5 m keeps that ratio.
    near_distance: float = 8.0           # m
    far_distance: float = 5.0            # m
    stopped_speed: float = 0.1           # m/s: "v = 0"
    slow_speed: float = 1.0              # m/s: "v < 1"
    stop_reward: float = 200.0
    stall_penalty: float = -20.0
    collision_penalty: float = -400.0
    start_speed: tuple[float, float] = (0.0, 8.0)   # m/s, uniform: town speeds (the supervisor drives at 6)
    # The gap ahead at the start (m, bumper to bumper): uniform between a margin
    # beyond the stopping distance v^2 / (2 brake_decel) and the upper bound, so
    # every placement can be solved and close ones are as common as far ones.
    start_gap: tuple[float, float] = (2.0, 50.0)    # m: (margin, upper bound)
    brake_decel: float = 6.0                        # m/s^2 assumed for the stopping distance (the car does 9)
    start_s: tuple[float, float] = (5.0, 60.0)      # m along the lane, inside the first straight
    lane: int = 1                                   # the highway's middle lane
    max_seconds: float = 40.0                       # s of simulated time per episode
    # s each action is held (a whole number of control periods). At 0.05 s
    # (every control period) DQN had not learned to stop after 60k frames; at
    # 0.2 s it stopped in 100 % of evaluations after 25k (docs/results.md).
    decision_period: float = 0.2
    ground_truth: bool = False                      # d_obs from the poses instead of the cameras
    actions: ActionConfig = field(default_factory=lambda: ActionConfig(speed_limit=8.0))
    sensors: SensorConfig = field(default_factory=SensorConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)

    def validate(self) -> None:
        check_range("BrakingConfig.near_distance", self.near_distance, 0.5, 100.0, "m")
        check_range("BrakingConfig.far_distance", self.far_distance, 0.5, 100.0, "m")
        check_range("BrakingConfig.brake_decel", self.brake_decel, 1.0, 12.0, "m/s^2")
        check_range("BrakingConfig.max_seconds", self.max_seconds, 1.0, 3600.0, "s")
        check_interval("BrakingConfig.start_speed", self.start_speed, -1e-9, 40.0, "m/s")
        check_interval("BrakingConfig.start_gap", self.start_gap, 0.0, self.perception.max_range, "m")
        check_interval("BrakingConfig.start_s", self.start_s, -1e-9, 200.0, "m")
        self.actions.validate()
        self.sensors.validate()
        self.perception.validate()


def braking_observation_spec(perception: PerceptionConfig) -> ObservationSpec:
    """[d_obs (m), v (m/s), coll]: the braking policy's observation, here and in the supervisor's task."""
    return ObservationSpec(("d_obs", "v", "coll"), (0.0, 0.0, 0.0), (perception.max_range, 40.0, 1.0))


class BrakingTask(TaskBase):
    """One world of the braking task; see the module docstring."""

    name = "braking"
    observation_key = OBSERVATION_KEY
    policy_keys = (OBSERVATION_KEY,)
    info_keys = ("reason", "speed", "d_obs", "gap_true", "time")
    num_actions = len(BRAKING_ACTIONS)

    def __init__(self, config: BrakingConfig | None = None):
        self.config = config or BrakingConfig()
        self.config.validate()
        self.observation_specs = self.policy_specs(self.config)
        self.world = World("highway", mocap_cars=1)
        self.rig = None if self.config.ground_truth else SensorRig(self.world, self.config.sensors)
        self.controls_per_decision = int(round(self.config.decision_period / self.world.control_period))
        if self.controls_per_decision < 1 or abs(self.controls_per_decision * self.world.control_period
                                                 - self.config.decision_period) > 1e-9:
            raise ValueError(f"BrakingConfig.decision_period must be a positive multiple of the control period "
                             f"{self.world.control_period} s, got {self.config.decision_period}")
        self.max_decisions = decisions_in(self.config.max_seconds, self.config.decision_period)
        self._action = 0
        self._terms: dict[str, float] = {}
        self._reason = RUNNING
        self._collided = False
        self._ego: EgoState | None = None
        self._gap = 0.0
        self._d_obs = 0.0

    @classmethod
    def policy_specs(cls, config: BrakingConfig) -> dict[str, ObservationSpec]:
        return {OBSERVATION_KEY: braking_observation_spec(config.perception)}

    # --- episodes -----------------------------------------------------------------------

    def begin_episode(self, rng: np.random.Generator, route: int | None) -> None:
        """Place the ego and the parked car."""
        reject_route(self, route)
        cfg, world = self.config, self.world
        s = rng.uniform(*cfg.start_s)
        speed = rng.uniform(*cfg.start_speed)
        world.reset(cfg.lane, s=s, speed=speed)
        margin, far = cfg.start_gap
        gap = rng.uniform(min(far, margin + speed ** 2 / (2.0 * cfg.brake_decel)), far)
        rear = -float(world.footprint[:, 0].min())
        obstacle_s = s + world.ego_front + gap + rear
        world.set_mocap_poses(np.array([world.route.start_pose(obstacle_s)]), np.array([True]))
        mujoco.mj_forward(world.model, world.data)
        self._collided = False
        self._read_gap()

    # --- one decision: brake (0) or drive (1), held for decision_period ---------------

    def apply(self, action: int) -> None:
        self._action = action
        self._terms = {"stall": 0.0, "stop": 0.0, "collision": 0.0}

    def controls(self):
        speed = self.world.car.speed(self.world.data)
        return table_controls(BRAKING_ACTIONS[self._action], speed, self.config.actions)

    def after_control_step(self) -> bool:
        """Rewards add up over the periods a decision lasts; it ends early on standing or a collision."""
        cfg, world = self.config, self.world
        self._collided = world.contacts.collided
        self._read_gap()
        gap, speed = self._gap, world.car.speed(world.data)
        self._terms["stall"] += cfg.stall_penalty * float(speed < cfg.slow_speed and gap > cfg.far_distance)
        # Standing near the car: without touching it (a car pressed against it stands at gap 0).
        self._terms["stop"] += cfg.stop_reward * float(speed < cfg.stopped_speed and gap < cfg.near_distance
                                                        and not self._collided)
        self._terms["collision"] += cfg.collision_penalty * float(self._collided)
        self._reason = COLLISION if self._collided else STOPPED if self._terms["stop"] else RUNNING
        return self._reason != RUNNING

    def _read_gap(self) -> None:
        """The ego's state and the true gap (m) from the bumper to the parked car, from the poses:
        what the reward judges."""
        world = self.world
        world.frenet()  # tracks progress, which perception's corridor starts from
        self._ego = EgoState.of(world)
        self._gap = ground_truth_d_obs(world.network, self._ego, world.traffic_footprints(), self.config.perception)

    def end_reason(self) -> int:
        return self._reason

    def reward(self, reason: int) -> tuple[float, dict[str, float]]:
        return summed(self._terms)

    def observe(self) -> dict[str, np.ndarray]:
        """[d_obs, v, coll]: d_obs perceived from the rendered images, or the true gap with
        ``ground_truth``."""
        world = self.world
        self._d_obs = self._gap if self.rig is None else perceive(self.rig.render(), world.network, self._ego,
                                                                  self.config.perception).d_obs
        values = {"d_obs": self._d_obs, "v": world.car.speed(world.data), "coll": float(self._collided)}
        return {OBSERVATION_KEY: observation_vector(self.observation_specs[OBSERVATION_KEY], values)}

    def info(self) -> dict[str, float]:
        world = self.world
        return {"speed": world.car.speed(world.data), "d_obs": self._d_obs, "gap_true": self._gap,
                "time": world.time}
