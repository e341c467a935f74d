"""Seed 004's task: a four-lane highway with Poisson traffic.

The policy sees seed 004's state: gap and speed of the six surrounding
vehicles (ahead and behind in the ego's lane and the lanes to either side;
a missing lane reads as the sensing range at speed 0), and the ego's speed,
acceleration and lane (counted from the right, as the paper's L_0). It picks
one of the five meta-actions (lane left, idle, lane right, accelerate,
decelerate: seed 004 section V.A), here over target speeds 0 to the 22.22 m/s
limit in 20 km/h steps.

Traffic: seed 004 inserts slow cars (11.1 m/s) at 0.1/s and fast ones at
0.01/s (:class:`~mjdrive.traffic.PoissonConfig`) and lets the road fill for
60 s before the ego enters at step 60 of 160. Here the road starts with
``initial_vehicles`` cars spread around the ego, in place of that warm-up,
and insertion runs through the ego's 100 s.

Reward: seed 004 Table 1, its rows tried in order (each row is an "else"):
see :func:`multilane_reward`. The paper does not give d_proximity; 20 m here.
The collision-avoidance layer that seed 004 runs outside learning is on the
learning side (``agents.rules.avoidance``); it reads :data:`~mjdrive.tasks.highway.LEADER_KEY`
and :data:`LANE_GAPS_KEY`, which the policy does not see.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjdrive.checks import check_interval, check_range
from mjdrive.tasks.base import ObservationSpec
from mjdrive.tasks.highway import MetaActionTask
from mjdrive.tasks.meta_actions import MetaActionConfig
from mjdrive.tasks.neighbours import (
    lane_gaps,
    lane_gaps_spec,
    surrounding,
    surrounding_spec,
)
from mjdrive.traffic import HighwayTrafficConfig, PoissonConfig

OBSERVATION_KEY = "multilane_observation"
LANE_GAPS_KEY = "lane_gaps"
"""The ego's target lane (the one it is in or changing into) and the lanes to its left and right,
(16,): for each, whether it exists (1/0), then gap (m) and speed (m/s) of the nearest vehicle ahead
and behind in it; then the ego's offset from the target lane's centre (lane widths, left positive):
:func:`~mjdrive.tasks.neighbours.lane_gaps`. What a collision-avoidance layer checks before and
during a lane change (``agents.rules.avoidance``), beside the policy's own observation."""
SPEED_LIMIT = 22.22  # m/s, seed 004 VII.A


@dataclass(frozen=True)
class MultilaneRewardConfig:
    """Seed 004 Table 1 (rows 1-11), with the thresholds the paper leaves open (SI units)."""

    collision: float = -101.0                 # row 1
    stopped: float = -50.0                    # row 2: v = 0
    close_ahead: float = -5.0                 # row 3: not in the leftmost lane, d1 < d_proximity
    overtake: float = 50.0                    # row 4: 50 - d5, not rightmost, d5 < d_proximity, a > 0
    idle_overtaking_lane: float = -1.5        # row 5: -1.5 d5, not rightmost, d5 > d_proximity
    brake_when_close_left: float = 0.5        # row 6: leftmost lane, d1 < d_proximity, a < 0
    accelerate_when_close_left: float = -0.5  # row 7: leftmost lane, d1 < d_proximity, a > 0
    speeding: float = -1.0                    # row 8: v > limit
    accelerating: float = 1.0                 # row 9: a > 0
    at_limit: float = 2.0                     # row 10: v = limit
    proximity: float = 20.0                   # m: d_proximity (not given by the paper)
    speed_limit: float = SPEED_LIMIT          # m/s
    speed_tolerance: float = 0.5              # m/s within which "v = limit" holds
    stopped_speed: float = 0.1                # m/s below which "v = 0" holds
    accel_threshold: float = 0.1              # m/s^2 beyond which a > 0 (or a < 0) holds

    def validate(self) -> None:
        check_range("MultilaneRewardConfig.proximity", self.proximity, 0.0, 500.0, "m")
        check_range("MultilaneRewardConfig.speed_limit", self.speed_limit, 1.0, 60.0, "m/s")


def multilane_reward(config: MultilaneRewardConfig, collided: bool, speed: float, accel: float,
                     lane_from_right: int, lanes: int, gap_ahead: float, gap_right_ahead: float) -> tuple[float, int]:
    """(reward, Table 1 row) of one decision; 11 is "else: 0".

    ``gap_ahead`` is seed 004's d1 (the car ahead in the ego's lane) and ``gap_right_ahead`` its d5
    (the car ahead one lane to the right), both in metres. Read in order, as the table's "else"s
    say, rows 6 and 7 (the leftmost lane) are reached only when d5 is not beyond d_proximity,
    and row 7 only at d5 = d_proximity exactly: otherwise rows 4 and 5 come first.
    """
    c = config
    leftmost, rightmost = lane_from_right == lanes - 1, lane_from_right == 0
    speeding_up, slowing = accel > c.accel_threshold, accel < -c.accel_threshold
    rows = (
        (collided, c.collision),
        (speed < c.stopped_speed, c.stopped),
        (not leftmost and gap_ahead < c.proximity, c.close_ahead),
        (not rightmost and gap_right_ahead < c.proximity and speeding_up, c.overtake - gap_right_ahead),
        (not rightmost and gap_right_ahead > c.proximity, c.idle_overtaking_lane * gap_right_ahead),
        (leftmost and gap_ahead < c.proximity and slowing, c.brake_when_close_left),
        (leftmost and gap_ahead < c.proximity and speeding_up, c.accelerate_when_close_left),
        (speed > c.speed_limit + c.speed_tolerance, c.speeding),
        (speeding_up, c.accelerating),
        (abs(speed - c.speed_limit) <= c.speed_tolerance, c.at_limit),
    )
    for row, (holds, value) in enumerate(rows, start=1):
        if holds:
            return float(value), row
    return 0.0, 11


@dataclass(frozen=True)
class MultilaneConfig:
    """Seed 004's task (SI units)."""

    lanes: int = 4                          # seed 004: a 4-lane highway
    seconds: float = 100.0                  # the ego drives steps 60-160 of seed 004's 160 one-second steps
    initial_vehicles: int = 10              # cars on the road when the ego enters (in place of the warm-up)
    decision_period: float = 1.0            # s: seed 004's time step
    control_period: float = 0.1
    road_length: float = 2700.0             # m: 22.22 m/s x 100 s from start_s, and room ahead
    start_s: float = 120.0
    start_speed: float = SPEED_LIMIT
    start_lane: int = -1                    # -1: a random lane each episode
    spawn_behind: float = 100.0             # m: the initial cars spread over this stretch ...
    spawn_ahead: float = 300.0              # ... around the ego (Poisson's remove_beyond is 300 m)
    traffic_speed: tuple[float, float] = (11.1, SPEED_LIMIT)  # m/s: the initial cars, between the two kinds
    sensing_range: float = 100.0            # m: "the highest value" a gap reads
    scenery_seed: int = 0
    poisson: PoissonConfig = field(default_factory=PoissonConfig)
    actions: MetaActionConfig = field(default_factory=lambda: MetaActionConfig(
        target_speeds=(0.0, 5.56, 11.11, 16.67, SPEED_LIMIT)))
    reward: MultilaneRewardConfig = field(default_factory=MultilaneRewardConfig)

    def validate(self) -> None:
        check_range("MultilaneConfig.lanes", self.lanes, 2, 6, integer=True)
        check_range("MultilaneConfig.seconds", self.seconds, 1.0, 3600.0, "s")
        check_range("MultilaneConfig.initial_vehicles", self.initial_vehicles, 0, self.poisson.pool, integer=True)
        check_range("MultilaneConfig.decision_period", self.decision_period, 0.05, 10.0, "s")
        check_range("MultilaneConfig.control_period", self.control_period, 0.005, self.decision_period, "s")
        check_range("MultilaneConfig.start_s", self.start_s, self.spawn_behind, self.road_length - 50.0, "m")
        check_range("MultilaneConfig.start_lane", self.start_lane, -1, self.lanes - 1, integer=True)
        check_range("MultilaneConfig.sensing_range", self.sensing_range, 1.0, 1000.0, "m")
        check_interval("MultilaneConfig.traffic_speed", self.traffic_speed, 0.0, 60.0, "m/s")
        self.actions.validate()
        self.reward.validate()

    def traffic(self) -> HighwayTrafficConfig:
        return HighwayTrafficConfig(vehicles=self.initial_vehicles, desired_speed=self.traffic_speed,
                                    spawn_behind=self.spawn_behind, spawn_ahead=self.spawn_ahead,
                                    poisson=self.poisson)


class MultilaneTask(MetaActionTask):
    """Seed 004's task; see the module docstring."""

    name = "multilane"
    observation_key = OBSERVATION_KEY
    policy_keys = (OBSERVATION_KEY,)

    def __init__(self, config: MultilaneConfig | None = None):
        config = config or MultilaneConfig()
        config.validate()
        super().__init__(config, config.traffic())
        self.observation_specs[LANE_GAPS_KEY] = lane_gaps_spec(config.sensing_range, 40.0)

    @classmethod
    def policy_spec(cls, config: MultilaneConfig) -> ObservationSpec:
        """The policy's observation for ``config``, known without building a world."""
        return surrounding_spec(config.sensing_range, 40.0, config.lanes)

    def _vehicles(self, rng) -> int:
        return self.config.initial_vehicles

    def measure(self) -> None:
        super().measure()
        self.six = surrounding(self.ego, self.others, self.config.lanes, self.config.sensing_range,
                               self.car_length)
        """Gap and speed of the six surrounding vehicles at the last read, (6, 2)."""

    def lane_gaps(self) -> np.ndarray:
        """The lane the ego is in or changing into (the driver's target lane) and those beside it at
        the last read, (16,): see :func:`~mjdrive.tasks.neighbours.lane_gaps`."""
        return lane_gaps(self.ego, self.others, self.driver.target_lane, self.offsets, self.lane_width,
                         self.world.traffic.half_width, self.config.sensing_range, self.car_length)

    def observe(self) -> dict[str, np.ndarray]:
        observations = super().observe()
        spec = self.observation_specs[LANE_GAPS_KEY]
        observations[LANE_GAPS_KEY] = np.clip(self.lane_gaps(), spec.low, spec.high).astype(np.float32)
        return observations

    def _lane_from_right(self) -> int:
        return self.config.lanes - 1 - int(self.ego.lane[0])

    def _observe(self) -> np.ndarray:
        spec = self.observation_specs[OBSERVATION_KEY]
        vector = np.concatenate([self.six.ravel(),
                                 [float(self.ego.speed[0]), self.accel, float(self._lane_from_right())]])
        return np.clip(vector, spec.low, spec.high).astype(np.float32)

    def reward(self, reason: int) -> tuple[float, dict[str, float]]:
        """Seed 004 Table 1: the first row that holds."""
        six = self.six
        value, row = multilane_reward(self.config.reward, self._decision["collided"], float(self.ego.speed[0]), self.accel,
                                      self._lane_from_right(), self.config.lanes, six[0, 0], six[4, 0])
        return value, {"row": float(row)}
