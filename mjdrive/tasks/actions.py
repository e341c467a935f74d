"""Seed 000's discrete actions (Table I) and the speed governor they drive through.

Table I gives each action as CARLA controls (steer, throttle, brake). The
driving policy chooses among actions 1-5, the braking policy between 0
(brake) and 1 (drive), and the supervisor applies one of all six.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.checks import check_range
from mjdrive.vehicle import Controls

# Seed 000, Table I: index -> (description, steer, throttle, brake).
TABLE_I = (
    ("brake", 0.0, 0.0, 1.0),
    ("fully forward", 0.0, 0.5, 0.0),
    ("turn left", -0.6, 0.1, 0.0),
    ("turn right", 0.6, 0.1, 0.0),
    ("turn slightly left", -0.1, 0.4, 0.0),
    ("turn slightly right", 0.1, 0.4, 0.0),
)
BRAKE, FORWARD = 0, 1
DRIVING_ACTIONS = (1, 2, 3, 4, 5)
"""Table I indices the driving policy chooses among (its action k is Table I's DRIVING_ACTIONS[k])."""
BRAKING_ACTIONS = (BRAKE, FORWARD)
"""Table I indices of the braking policy's two actions: brake (0) and drive (1)."""


@dataclass(frozen=True)
class ActionConfig:
    """How Table I's actions become controls on this car (SI units).

    ``turn_steer`` replaces Table I's 0.6 for the two full turns. CARLA's
    default cars reach about 70 degrees of wheel angle at full lock; this car
    reaches 32, so 0.6 of it turns on a 7.8 m radius, wider than the town's
    6.25 m right turns; 0.8 turns on 5.6 m (see docs/results.md for the
    measured effect on the discretised guide).

    ``speed_limit``: Table I has no action that slows the car except brake,
    and its throttles (0.1 to 0.5) were measured to take it past 11 m/s (0.1)
    and 34 m/s (0.5) within 30 s. Like a car's speed limiter, throttle fades
    to zero over ``limiter_band`` below the limit, so the actions set the
    direction and the limit sets the pace.
    """

    turn_steer: float = 0.8        # CARLA steer units in [0, 1] for 'turn left/right'
    speed_limit: float = 6.0       # m/s (21.6 km/h): right turns of 6.25 m radius at 5.8 m/s^2 at most
    limiter_band: float = 1.0      # m/s

    def validate(self) -> None:
        check_range("ActionConfig.turn_steer", self.turn_steer, 0.0, 1.0)
        check_range("ActionConfig.speed_limit", self.speed_limit, 0.5, 70.0, "m/s")
        check_range("ActionConfig.limiter_band", self.limiter_band, 0.01, 10.0, "m/s")


def action_steer(index: int, config: ActionConfig) -> float:
    """CARLA steer of Table I action ``index`` after ``config.turn_steer``."""
    steer = TABLE_I[index][1]
    return float(np.sign(steer) * config.turn_steer) if abs(steer) == 0.6 else steer


def table_controls(index: int, speed: float, config: ActionConfig) -> Controls:
    """Controls for Table I action ``index`` (0-5) at the car's ``speed`` (m/s)."""
    if not (isinstance(index, (int, np.integer)) and 0 <= index < len(TABLE_I)):
        raise ValueError(f"action must be a Table I index in [0, {len(TABLE_I) - 1}], got {index!r}")
    _, _, throttle, brake = TABLE_I[index]
    headroom = (config.speed_limit - speed) / config.limiter_band
    throttle *= float(np.clip(headroom, 0.0, 1.0))
    return Controls(throttle=throttle, steer=action_steer(index, config), brake=brake)
