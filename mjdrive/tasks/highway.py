"""Seed 002's highway task: highway-env's ``highway-v0`` on the physical car.

Three lanes, 40 s episodes, a decision each second. The policy sees the V x F
kinematics table (:mod:`mjdrive.tasks.neighbours`) and picks one of five
meta-actions (:mod:`mjdrive.tasks.meta_actions`), which classical controllers
carry out on the MuJoCo car at the control rate until the next decision.
Traffic is IDM + MOBIL (:mod:`mjdrive.traffic.highway`), 20 to 80 vehicles
spread over the kilometre the ego can cover in an episode, so the count sets
the density the ego meets.

Reward, seed 002 Table 2, in highway-env's form:
    r = -1 [crashed] + 0.1 lane / (lanes - 1) + 0.3 clip((v - 16) / (27 - 16), 0, 1)
        + 0.2 [lane change]
mapped from [-1, 0.1 + 0.3] onto [0, 1] and clipped, so a step earns at most 1
and a 40 s episode at most 40, as the paper counts. lane is the target lane
(0 = leftmost, so the right lane pays) and v the speed along the road, both as
highway-env takes them. highway-env accepts ``lane_change_reward`` but has no
such term; here it pays when the ego crosses into another lane and the gap
ahead there is longer than the one it left (an overtaking move, not any
change: a reward for any change pays for zig-zagging).

Episodes end (terminated) on a collision or off the road, and are truncated at
``seconds``; a truncated episode is a success (40 s without a crash).
:class:`MetaActionTask` holds what this task and seed 004's
(:mod:`mjdrive.tasks.multilane`) share. A film or rule sees every control
period through ``on_control_step``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjdrive.checks import check_interval, check_range
from mjdrive.roads import HighwayConfig, make_highway
from mjdrive.scene import SceneConfig
from mjdrive.tasks.base import (
    COLLISION,
    OFF_ROAD,
    RUNNING,
    ObservationSpec,
    TaskBase,
    decisions_in,
    reject_route,
)
from mjdrive.tasks.meta_actions import META_ACTIONS, MetaActionConfig, MetaActionDriver
from mjdrive.tasks.neighbours import (
    KinematicsConfig,
    RoadState,
    ego_road_state,
    kinematics_spec,
    kinematics_table,
    leader,
    traffic_road_state,
)
from mjdrive.traffic import HighwayTrafficConfig, MOBILConfig
from mjdrive.world import World

OBSERVATION_KEY = "highway_observation"
LEADER_KEY = "leader"
"""[gap (m), ego speed (m/s), leader speed (m/s)] of the car ahead in the ego's lane: what a
rule-based collision-avoidance layer reads (``agents.rules.avoidance``), beside any policy's own observation."""
LEADER_RANGE = 200.0  # m: the leader gap reads this when nobody is ahead


def leader_spec() -> ObservationSpec:
    return ObservationSpec(("gap", "speed", "leader_speed"), (0.0, 0.0, 0.0), (LEADER_RANGE, 60.0, 60.0))


@dataclass(frozen=True)
class HighwayRewardConfig:
    """Seed 002 Table 2's reward shaping."""

    collision: float = -1.0
    right_lane: float = 0.1
    high_speed: float = 0.3
    lane_change: float = 0.2
    speed_range: tuple[float, float] = (16.0, 27.0)  # m/s, where high_speed grows from 0 to 1
    normalize: bool = True                           # map onto [0, 1] per step (highway-env's default)

    def validate(self) -> None:
        check_interval("HighwayRewardConfig.speed_range", self.speed_range, 0.0, 100.0, "m/s")


def highway_reward(config: HighwayRewardConfig, crashed: bool, target_lane: int, lanes: int,
                   forward_speed: float, overtook: bool) -> tuple[float, dict[str, float]]:
    """(reward, terms) of one decision; each term is the 0..1 quantity its coefficient multiplies."""
    low, high = config.speed_range
    terms = {
        "collision": float(crashed),
        "right_lane": target_lane / max(lanes - 1, 1),
        "high_speed": float(np.clip((forward_speed - low) / (high - low), 0.0, 1.0)),
        "lane_change": float(overtook),
    }
    raw = sum(getattr(config, name) * value for name, value in terms.items())
    if config.normalize:
        lo, hi = config.collision, config.right_lane + config.high_speed
        raw = float(np.clip((raw - lo) / (hi - lo), 0.0, 1.0))
    return float(raw), terms


@dataclass(frozen=True)
class HighwayTaskConfig:
    """Seed 002's task (SI units): Table 2 for the road, the episode and the reward."""

    lanes: int = 3                                  # Table 2
    seconds: float = 40.0                           # Table 2: episode duration
    vehicles: tuple[int, ...] = (20, 40, 60, 80)    # Table 2's range: one drawn per training episode
    decision_period: float = 1.0                    # s (highway-env's policy_frequency 1 Hz)
    control_period: float = 0.1                     # s the controllers hold their output (10 Hz)
    road_length: float = 1500.0                     # m: the ego covers up to 27 m/s x 40 s from start_s
    start_s: float = 120.0                          # m along the road where the ego starts
    start_speed: float = 25.0                       # m/s (highway-env's ego starts at 25)
    start_lane: int = -1                            # -1: a random lane each episode
    # Traffic spread over the stretch around the ego it can reach in 40 s: at 40
    # vehicles that is 36 per km over three lanes, about highway-env's density 1,
    # which seed 002 says its 40 vehicles amount to; 20-80 give 18-73 per km.
    spawn_behind: float = 100.0                     # m
    spawn_ahead: float = 1000.0                     # m
    traffic_speed: tuple[float, float] = (20.0, 30.0)  # m/s, each car's desired speed, uniform
    scenery_seed: int = 0
    # MOBIL judges a change safe by the braking it imposes on the new follower as if that were
    # an IDM car; the ego is not, so traffic cuts in no harder than highway-env lets it
    # (LANE_CHANGE_MAX_BRAKING_IMPOSED = 2 m/s^2).
    mobil: MOBILConfig = field(default_factory=lambda: MOBILConfig(safe_decel=2.0))
    actions: MetaActionConfig = field(default_factory=MetaActionConfig)
    observation: KinematicsConfig = field(default_factory=KinematicsConfig)
    reward: HighwayRewardConfig = field(default_factory=HighwayRewardConfig)

    def validate(self) -> None:
        check_range("HighwayTaskConfig.lanes", self.lanes, 2, 6, integer=True)
        check_range("HighwayTaskConfig.seconds", self.seconds, 1.0, 3600.0, "s")
        if not self.vehicles or any(not (isinstance(v, int) and 0 <= v <= 200) for v in self.vehicles):
            raise ValueError(f"HighwayTaskConfig.vehicles must be counts in [0, 200], got {self.vehicles!r}")
        check_range("HighwayTaskConfig.decision_period", self.decision_period, 0.05, 10.0, "s")
        check_range("HighwayTaskConfig.control_period", self.control_period, 0.005, self.decision_period, "s")
        ratio = self.decision_period / self.control_period
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(f"HighwayTaskConfig.decision_period ({self.decision_period} s) must be a whole "
                             f"number of control periods ({self.control_period} s)")
        check_range("HighwayTaskConfig.start_s", self.start_s, self.spawn_behind, self.road_length - 50.0, "m")
        check_range("HighwayTaskConfig.start_speed", self.start_speed, 0.0, 60.0, "m/s")
        check_range("HighwayTaskConfig.start_lane", self.start_lane, -1, self.lanes - 1, integer=True)
        check_interval("HighwayTaskConfig.traffic_speed", self.traffic_speed, 0.0, 60.0, "m/s")
        self.actions.validate()
        self.observation.validate(self.lanes)
        self.reward.validate()

    def traffic(self) -> HighwayTrafficConfig:
        return HighwayTrafficConfig(vehicles=max(self.vehicles), desired_speed=self.traffic_speed,
                                    spawn_behind=self.spawn_behind, spawn_ahead=self.spawn_ahead,
                                    mobil=self.mobil)


class MetaActionTask(TaskBase):
    """A highway world driven by meta-actions: what seed 002's and seed 004's tasks share.

    Subclasses give ``name``, ``observation_key``, :meth:`policy_spec`, :meth:`_observe` and
    :meth:`reward`; the observations are theirs and :data:`LEADER_KEY`.
    """

    observation_key = OBSERVATION_KEY
    num_actions = len(META_ACTIONS)
    info_keys = ("reason", "speed", "lane", "time", "s", "x", "y", "gap", "target_speed", "applied")

    def __init__(self, config, traffic: HighwayTrafficConfig):
        """``config``: a validated task config; ``traffic``: the traffic it asks for."""
        self.config = cfg = config
        self.observation_specs = {self.observation_key: self.policy_spec(cfg), LEADER_KEY: leader_spec()}
        network = make_highway(HighwayConfig(num_lanes=cfg.lanes, length=cfg.road_length))
        self.world = World(network, control_period=cfg.control_period, traffic=traffic,
                           scene_config=SceneConfig(seed=cfg.scenery_seed))
        self.offsets = np.asarray(network.lane_offsets, dtype=float)
        self.lane_width = float(network.lanes[0].width)
        self.car_length = self.world.traffic.length
        self.driver = MetaActionDriver(network.reference, self.offsets, self.world.car.params, cfg.actions)
        self.controls_per_decision = int(round(cfg.decision_period / self.world.control_period))
        self.max_decisions = decisions_in(cfg.seconds, cfg.decision_period)
        self.ego: RoadState | None = None
        self.others: RoadState | None = None
        self._previous_speed, self._previous_time = 0.0, 0.0
        self.accel = 0.0  # m/s^2 over the last decision
        self._leader = (LEADER_RANGE, 0.0)
        self._decision: dict = {}

    @classmethod
    def policy_spec(cls, config) -> ObservationSpec:
        """The policy's observation for ``config``, known without building a world."""
        raise NotImplementedError

    @classmethod
    def policy_specs(cls, config) -> dict[str, ObservationSpec]:
        return {cls.observation_key: cls.policy_spec(config)}

    # --- episodes -----------------------------------------------------------------------

    def begin_episode(self, rng: np.random.Generator, route: int | None) -> None:
        reject_route(self, route)
        cfg, world = self.config, self.world
        world.traffic.set_vehicles(self._vehicles(rng))
        lane = int(rng.integers(cfg.lanes)) if cfg.start_lane < 0 else cfg.start_lane
        world.reset(lane, s=cfg.start_s, speed=cfg.start_speed, seed=int(rng.integers(2**31)))
        self.driver.reset(lane, cfg.start_speed)
        self._previous_speed, self._previous_time = cfg.start_speed, 0.0
        self.measure()

    def _vehicles(self, rng) -> int:
        return int(rng.choice(self.config.vehicles))

    # --- one decision: a meta-action, carried out at the control rate -----------------

    def apply(self, action: int) -> None:
        self._decision = {"before": self.ego, "gap_before": self.leader()[0], "applied": self.driver.act(action),
                          "collided": False}

    def controls(self):
        world = self.world
        return self.driver.controls(world.car.pose(world.data), world.car.speed(world.data), world.control_period)

    def after_control_step(self) -> bool:
        self._decision["collided"] = self.world.contacts.collided
        return self._decision["collided"]

    def end_reason(self) -> int:
        off_road = abs(float(self.ego.d[0])) > 0.5 * self.config.lanes * self.lane_width + 1.0
        return COLLISION if self._decision["collided"] else OFF_ROAD if off_road else RUNNING

    def _overtook(self) -> bool:
        """The ego crossed into another lane during the decision, where the gap ahead is longer."""
        crossed = int(self.ego.lane[0]) != int(self._decision["before"].lane[0])
        return crossed and self.leader()[0] > self._decision["gap_before"]

    def info(self) -> dict[str, float]:
        world, ego = self.world, self.ego
        x, y, _ = world.car.pose(world.data)
        return {"speed": float(ego.speed[0]), "lane": float(ego.lane[0]), "time": world.time, "s": float(ego.s[0]),
                "x": x, "y": y, "gap": self.leader()[0], "target_speed": self.driver.target_speed,
                "applied": float(self._decision["applied"])}

    def measure(self) -> None:
        """Read the ego's and the traffic's road state, and the ego's acceleration since the last read."""
        world = self.world
        self.ego = ego_road_state(world, self.offsets)
        self.others = traffic_road_state(world.traffic)
        speed, elapsed = float(self.ego.speed[0]), world.time - self._previous_time
        self.accel = (speed - self._previous_speed) / elapsed if elapsed > 1e-9 else 0.0
        self._previous_speed, self._previous_time = speed, world.time
        gap, leader_speed = leader(self.ego, self.others, self.car_length, LEADER_RANGE)
        self._leader = (min(gap, LEADER_RANGE), leader_speed)

    def leader(self) -> tuple[float, float]:
        """(gap m, speed m/s) of the car ahead in the ego's lane at the last read, the gap capped at
        LEADER_RANGE."""
        return self._leader

    def observe(self) -> dict[str, np.ndarray]:
        gap, leader_speed = self.leader()
        spec = self.observation_specs[LEADER_KEY]
        vector = np.array([gap, float(self.ego.speed[0]), leader_speed])
        return {self.observation_key: self._observe(),
                LEADER_KEY: np.clip(vector, spec.low, spec.high).astype(np.float32)}

    def _observe(self) -> np.ndarray:
        raise NotImplementedError



class HighwayTask(MetaActionTask):
    """Seed 002's task; see the module docstring."""

    name = "highway"
    observation_key = OBSERVATION_KEY
    policy_keys = (OBSERVATION_KEY,)

    def __init__(self, config: HighwayTaskConfig | None = None):
        config = config or HighwayTaskConfig()
        config.validate()
        super().__init__(config, config.traffic())

    @classmethod
    def policy_spec(cls, config: HighwayTaskConfig) -> ObservationSpec:
        """The policy's observation for ``config``, known without building a world."""
        return kinematics_spec(config.observation, config.lanes, HighwayConfig().lane_width)

    def _observe(self) -> np.ndarray:
        spec = self.observation_specs[OBSERVATION_KEY]
        table = kinematics_table(self.ego, self.others, self.offsets, self.config.observation, self.car_length)
        return np.clip(table.ravel(), spec.low, spec.high).astype(np.float32)

    def reward(self, reason: int) -> tuple[float, dict[str, float]]:
        """Seed 002 Table 2."""
        return highway_reward(self.config.reward, self._decision["collided"], self.driver.target_lane,
                              self.config.lanes, float(self.ego.speed[0]), self._overtook())
