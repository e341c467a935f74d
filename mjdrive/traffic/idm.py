"""Car following (IDM) and lane changing (MOBIL), vectorised over vehicles.

IDM: M. Treiber, A. Hennecke, D. Helbing, "Congested traffic states in
empirical observations and microscopic simulations", Phys. Rev. E 62, 1805
(2000). Parameter values: M. Treiber, A. Kesting, "Traffic Flow Dynamics"
(Springer, 2013), Table 11.2 (highway): T = 1.0 s, s0 = 2 m, delta = 4,
a = 1.0 m/s^2, b = 1.5 m/s^2; a = 1.5 m/s^2 is used here, between the book's
1.0 and highway-env's comfortable 3.0.

MOBIL: A. Kesting, M. Treiber, D. Helbing, "General lane-changing model
MOBIL for car-following models", Transportation Research Record 1999, 86-94
(2007): change lane if the change is safe (the new follower brakes no harder
than b_safe) and
    a_c' - a_c + p (a_n' - a_n + a_o' - a_o) > a_th (+/- a_bias for keep-right).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

NO_LEADER_GAP = 1e6  # m: the gap used when nothing is ahead


@dataclass(frozen=True)
class IDMConfig:
    """Intelligent Driver Model parameters (SI units)."""

    max_accel: float = 1.5        # a (m/s^2)
    comfort_decel: float = 1.5    # b (m/s^2)
    time_headway: float = 1.0     # T (s)
    min_gap: float = 2.0          # s0 (m), bumper to bumper at standstill
    delta: float = 4.0            # acceleration exponent
    max_decel: float = 9.0        # m/s^2, the physical limit the model's output is clipped to


def idm_acceleration(speed, desired_speed, gap, leader_speed, config: IDMConfig) -> np.ndarray:
    """IDM acceleration (m/s^2) for arrays of equal shape.

    Args:
        speed, desired_speed, leader_speed: m/s.
        gap: bumper-to-bumper distance to the leader (m); ``NO_LEADER_GAP``
            (or more) where there is none.
    """
    speed = np.asarray(speed, dtype=float)
    closing = speed - np.asarray(leader_speed, dtype=float)
    wanted = config.min_gap + np.maximum(
        0.0, speed * config.time_headway
        + speed * closing / (2.0 * np.sqrt(config.max_accel * config.comfort_decel)))
    free = 1.0 - (speed / np.maximum(desired_speed, 0.1)) ** config.delta
    interaction = (wanted / np.maximum(gap, 0.1)) ** 2
    accel = config.max_accel * (free - interaction)
    return np.minimum(np.maximum(accel, -config.max_decel), config.max_accel)


def idm_acceleration_one(speed: float, desired_speed: float, gap: float, leader_speed: float,
                         config: IDMConfig) -> float:
    """:func:`idm_acceleration` of one vehicle (m/s^2), in Python floats, several times faster.

    The same number as :func:`idm_acceleration` on scalars, which numpy computes in scalar
    arithmetic (its powers are C's ``pow``, as Python's ``**`` is); ``np.maximum(a, b)`` is
    written ``max(b, a)``, which agrees with it on a tie of 0.0 and -0.0.
    """
    closing = speed - leader_speed
    wanted = config.min_gap + max(
        speed * config.time_headway + speed * closing / (2.0 * math.sqrt(config.max_accel * config.comfort_decel)),
        0.0)
    free = 1.0 - (speed / max(0.1, desired_speed)) ** config.delta
    interaction = (wanted / max(0.1, gap)) ** 2
    accel = config.max_accel * (free - interaction)
    return min(config.max_accel, max(-config.max_decel, accel))


@dataclass(frozen=True)
class MOBILConfig:
    """MOBIL lane-change parameters (Kesting, Treiber, Helbing 2007)."""

    # p: weight of the others' gains. 0 as in highway-env (seed 002's simulator):
    # with p > 0 a slow car also moves over to let a faster one by.
    politeness: float = 0.0
    threshold: float = 0.2        # a_th (m/s^2): the least advantage worth a change
    safe_decel: float = 4.0       # b_safe (m/s^2): the most the new follower may have to brake
    keep_right_bias: float = 0.2  # a_bias (m/s^2): favours the right lane (European rules)
    cooldown: float = 3.0         # s between a vehicle's lane changes
    duration: float = 3.0         # s a lane change takes, centre to centre
    decision_period: float = 0.5  # s between lane-change decisions (drivers do not re-decide at 20 Hz)


def mobil_gain(a_self, a_self_new, a_new_follower, a_new_follower_new, a_old_follower,
               a_old_follower_new, config: MOBILConfig) -> tuple[np.ndarray, np.ndarray]:
    """(incentive, safe) of a lane change for arrays of accelerations (m/s^2).

    ``_new`` values are after the change. The keep-right bias is added by the caller.
    """
    incentive = (a_self_new - a_self + config.politeness * (
        a_new_follower_new - a_new_follower + a_old_follower_new - a_old_follower))
    safe = a_new_follower_new >= -config.safe_decel
    return incentive, safe
