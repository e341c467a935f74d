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
    TIME_LIMIT,
    ObservationSpec,
    StepResult,
    observation_vector,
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


class BrakingTask:
    """One world of the braking task; see the module docstring."""

    observation_key = OBSERVATION_KEY  # what its policy reads
    info_keys = ("reason", "speed", "d_obs", "gap_true")
    num_actions = len(BRAKING_ACTIONS)

    def __init__(self, config: BrakingConfig | None = None):
        self.config = config or BrakingConfig()
        self.config.validate()
        self.observation_specs = {OBSERVATION_KEY: braking_observation_spec(self.config.perception)}
        self.world = World("highway", mocap_cars=1)
        self.rig = None if self.config.ground_truth else SensorRig(self.world, self.config.sensors)
        self._steps_left = 0
        self._repeat = int(round(self.config.decision_period / self.world.control_period))
        if self._repeat < 1 or abs(self._repeat * self.world.control_period - self.config.decision_period) > 1e-9:
            raise ValueError(f"BrakingConfig.decision_period must be a positive multiple of the control period "
                             f"{self.world.control_period} s, got {self.config.decision_period}")

    def reset(self, seed: int) -> dict[str, np.ndarray]:
        """Place the ego and the parked car from ``seed``; returns the first observations."""
        cfg, world = self.config, self.world
        rng = np.random.default_rng(seed)
        s = rng.uniform(*cfg.start_s)
        speed = rng.uniform(*cfg.start_speed)
        world.reset(cfg.lane, s=s, speed=speed)
        margin, far = cfg.start_gap
        gap = rng.uniform(min(far, margin + speed ** 2 / (2.0 * cfg.brake_decel)), far)
        rear = -float(world.footprint[:, 0].min())
        obstacle_s = s + world.ego_front + gap + rear
        world.set_mocap_poses(np.array([world.route.start_pose(obstacle_s)]), np.array([True]))
        mujoco.mj_forward(world.model, world.data)
        self._steps_left = int(round(cfg.max_seconds / world.control_period))
        ego = self._ego()
        return self._observe(ego, self._true_gap(ego), collided=False)[0]

    def step(self, action: int) -> StepResult:
        """Brake (0) or drive (1) for ``decision_period``."""
        if not (isinstance(action, (int, np.integer)) and 0 <= action < self.num_actions):
            raise ValueError(f"braking action must be 0 (brake) or 1 (drive), got {action!r}")
        cfg, world = self.config, self.world
        terms = {"stall": 0.0, "stop": 0.0, "collision": 0.0}
        for _ in range(self._repeat):  # the action is held for decision_period; rewards add up
            speed = world.car.speed(world.data)
            world.step(table_controls(BRAKING_ACTIONS[action], speed, cfg.actions))
            self._steps_left -= 1
            collided = world.contacts.collided
            ego = self._ego()
            gap = self._true_gap(ego)
            speed = world.car.speed(world.data)
            terms["stall"] += cfg.stall_penalty * float(speed < cfg.slow_speed and gap > cfg.far_distance)
            # Standing near the car: without touching it (a car pressed against it stands at gap 0).
            terms["stop"] += cfg.stop_reward * float(speed < cfg.stopped_speed and gap < cfg.near_distance
                                                      and not collided)
            terms["collision"] += cfg.collision_penalty * float(collided)
            reason = COLLISION if collided else STOPPED if terms["stop"] else RUNNING
            if reason != RUNNING or self._steps_left <= 0:
                break
        observations, d_obs = self._observe(ego, gap, collided)
        truncated = reason == RUNNING and self._steps_left <= 0
        if truncated:
            reason = TIME_LIMIT
        return StepResult(observations, float(sum(terms.values())), reason in (COLLISION, STOPPED), truncated,
                          terms, {"reason": reason, "speed": speed, "d_obs": d_obs, "gap_true": gap})

    def _ego(self) -> EgoState:
        self.world.frenet()  # tracks progress, which perception's corridor starts from
        return EgoState.of(self.world)

    def _true_gap(self, ego: EgoState) -> float:
        """The gap (m) from the bumper to the parked car, from the poses: what the reward judges."""
        world = self.world
        return ground_truth_d_obs(world.network, ego, world.traffic_footprints(), self.config.perception)

    def _observe(self, ego: EgoState, gap: float, collided: bool):
        """(observations, d_obs m): d_obs perceived from the rendered images, or the true ``gap``
        with ``ground_truth``."""
        world = self.world
        d_obs = gap if self.rig is None else perceive(self.rig.render(), world.network, ego,
                                                      self.config.perception).d_obs
        values = {"d_obs": d_obs, "v": world.car.speed(world.data), "coll": float(collided)}
        return {OBSERVATION_KEY: observation_vector(self.observation_specs[OBSERVATION_KEY], values)}, d_obs

    def close(self) -> None:
        if self.rig is not None:
            self.rig.close()
