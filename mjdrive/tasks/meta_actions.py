"""highway-env's five discrete meta-actions, carried out on the physical car.

A meta-action moves one of two targets, as highway-env's ``MDPVehicle`` does:
the target lane (lane left / lane right; ignored where there is no lane) and
the target speed, an index into ``target_speeds`` (faster / slower; idle
keeps both). Between decisions, two classical controllers hold the car to
them every control period: :class:`~mjdrive.controllers.LaneKeeper` steers
towards the target lane's centre (a lane change is the same pursuit with a
new offset) and a PI controller (:class:`~mjdrive.controllers.SpeedPID`) works
throttle and brake towards the target speed, approached at bounded
acceleration so a "slower" does not slam the brakes on the cars behind.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjdrive.checks import check_range
from mjdrive.controllers import FollowerConfig, LaneKeeper, SpeedPID
from mjdrive.vehicle import CarParams, Controls

# highway-env's DiscreteMetaAction order (ACTIONS_ALL).
LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER = range(5)
META_ACTIONS = ("lane left", "idle", "lane right", "faster", "slower")


@dataclass(frozen=True)
class MetaActionConfig:
    """How the meta-actions drive the car (SI units)."""

    target_speeds: tuple[float, ...] = (11.0, 19.0, 27.0)  # m/s, seed 002 Table 2
    lookahead_time: float = 1.5     # s of travel to the steering goal point: a lane change takes ~3 s
    lookahead_min: float = 10.0     # m
    # The speed target moves up at max_accel and down at max_decel. highway-env's speed
    # control (a = (v* - v) / 0.6 s, unbounded) sheds 6.5 of 8 m/s in the first second of a
    # "slower"; 9 m/s^2 (this car's braking limit) comes close, 5 m/s^2 was measured to
    # leave DQN more rear-end collisions (docs/results.md).
    max_accel: float = 3.0          # m/s^2
    max_decel: float = 9.0          # m/s^2
    speed: FollowerConfig = field(default_factory=lambda: FollowerConfig(speed_kp=0.5, speed_ki=0.1))

    def validate(self) -> None:
        speeds = self.target_speeds
        if not speeds or any(not (0.0 <= v <= 60.0) for v in speeds) or list(speeds) != sorted(speeds):
            raise ValueError(f"MetaActionConfig.target_speeds must be increasing speeds in [0, 60] m/s, "
                             f"got {speeds!r}")
        check_range("MetaActionConfig.lookahead_time", self.lookahead_time, 0.1, 10.0, "s")
        check_range("MetaActionConfig.lookahead_min", self.lookahead_min, 1.0, 100.0, "m")
        check_range("MetaActionConfig.max_accel", self.max_accel, 0.1, 20.0, "m/s^2")
        check_range("MetaActionConfig.max_decel", self.max_decel, 0.1, 20.0, "m/s^2")


class MetaActionDriver:
    """Holds the car to a target lane and target speed set by meta-actions.

    Args:
        reference: the road's reference line (a :class:`~mjdrive.roads.Path`).
        lane_offsets: lateral offset of each lane centre from it (m, left positive), (L,);
            lane 0 is the leftmost.
        car: the ego's parameters.
    """

    def __init__(self, reference, lane_offsets: np.ndarray, car: CarParams, config: MetaActionConfig):
        config.validate()
        self.config = config
        self.offsets = np.asarray(lane_offsets, dtype=float)
        self.steering = LaneKeeper(reference, car, config.lookahead_time, config.lookahead_min)
        self.pedals = SpeedPID(config.speed)
        self.target_lane = 0
        self.speed_index = 0
        self.speed_command = 0.0  # m/s: the ramped target the PI controller tracks

    @property
    def target_speed(self) -> float:
        """The speed (m/s) the car is heading for."""
        return float(self.config.target_speeds[self.speed_index])

    def reset(self, lane: int, speed: float) -> None:
        """Start in ``lane`` at ``speed`` (m/s), aiming for the nearest target speed."""
        self.target_lane = int(lane)
        self.speed_index = int(np.argmin(np.abs(np.asarray(self.config.target_speeds) - speed)))
        self.speed_command = float(speed)
        self.pedals.reset()

    def act(self, action: int) -> bool:
        """Apply meta-action ``action`` (0-4, see ``META_ACTIONS``) to the targets; False if it
        could not apply (no lane there, or no faster/slower target speed)."""
        if not (isinstance(action, (int, np.integer)) and 0 <= action < len(META_ACTIONS)):
            raise ValueError(f"meta-action must be an integer in [0, {len(META_ACTIONS) - 1}], got {action!r}")
        if action in (LANE_LEFT, LANE_RIGHT):
            lane = self.target_lane + (-1 if action == LANE_LEFT else 1)
            if not 0 <= lane < len(self.offsets):
                return False
            self.target_lane = lane
        elif action in (FASTER, SLOWER):
            index = self.speed_index + (1 if action == FASTER else -1)
            if not 0 <= index < len(self.config.target_speeds):
                return False
            self.speed_index = index
        return True

    def controls(self, pose: np.ndarray, speed: float, dt: float) -> Controls:
        """Controls for the next ``dt`` seconds from pose [x, y, yaw] and forward speed (m/s)."""
        cfg = self.config
        gap = self.target_speed - self.speed_command
        self.speed_command += float(np.clip(gap, -cfg.max_decel * dt, cfg.max_accel * dt))
        throttle, brake = self.pedals.pedals(self.speed_command, speed, dt)
        steer = self.steering.steer(pose, speed, float(self.offsets[self.target_lane]))
        return Controls(throttle=throttle, steer=steer, brake=brake)
