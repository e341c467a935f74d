"""Classical route following: pure-pursuit steering and PID speed control.

This is the driver of ``mjdrive rollout`` and, discretised, the sub-optimal
guide policy pi_sub of seed 000's driving reward (eq. 5). It reads only the
route geometry and the car's pose and speed.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from mjdrive.roads import Route, wrap_angle
from mjdrive.traffic.idm import IDMConfig, idm_acceleration_one
from mjdrive.vehicle import CarParams, Controls


@dataclass(frozen=True)
class FollowerConfig:
    """Route follower tuning (SI units)."""

    cruise_speed: float = 8.33        # m/s (30 km/h: seed 003's town speed)
    max_lateral_accel: float = 2.0    # m/s^2 allowed in curves; sets turn speeds
    max_decel: float = 2.0            # m/s^2 planned braking before curves
    lookahead_min: float = 4.0        # m
    lookahead_time: float = 0.6       # s; lookahead = max(min, time * speed)
    speed_kp: float = 0.4             # throttle or brake per m/s of speed error
    speed_ki: float = 0.1             # per m of integrated error
    integral_limit: float = 5.0       # m, anti-windup bound of the integral
    idm: IDMConfig = field(default_factory=IDMConfig)  # how it follows a leader
    follow_horizon: float = 1.0       # s: the IDM acceleration is turned into a target speed this far ahead

    def validate(self) -> None:
        for name in ("cruise_speed", "max_lateral_accel", "max_decel", "lookahead_min", "lookahead_time"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"FollowerConfig.{name} must be a finite number > 0, got {value}")


def speed_profile(route: Route, config: FollowerConfig, spacing: float = 1.0):
    """Target speed along the route: (s (K,), v (K,)) in m and m/s.

    Capped by the cruise speed and by ``max_lateral_accel`` on curves
    (v^2 |k| <= a), then lowered so that every curve can be reached braking
    at ``max_decel`` at most.
    """
    s = np.arange(0.0, route.length + spacing, spacing)
    k = np.abs(route.path.curvature(s))
    v = np.minimum(config.cruise_speed, np.sqrt(config.max_lateral_accel / np.maximum(k, 1e-9)))
    for i in range(len(v) - 2, -1, -1):  # backward pass: reachable by braking
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * config.max_decel * spacing))
    return s, v


class PurePursuit:
    """Pure-pursuit steering about the rear axle (Coulter, CMU-RI-TR-92-01, 1992)."""

    def __init__(self, route: Route, car: CarParams, config: FollowerConfig):
        self.route, self.car, self.config = route, car, config

    def steer(self, pose: np.ndarray, speed: float, s: float) -> float:
        """CARLA steer in [-1, 1] (negative = left) for pose [x, y, yaw] at progress ``s`` (m)."""
        wheelbase = self.car.wheelbase
        x, y, yaw = (float(v) for v in pose)
        rear_x = x - 0.5 * wheelbase * math.cos(yaw)
        rear_y = y - 0.5 * wheelbase * math.sin(yaw)
        lookahead = max(self.config.lookahead_min, self.config.lookahead_time * abs(speed))
        goal_x, goal_y = self.route.path.point_at(float(s - 0.5 * wheelbase + lookahead))
        dx, dy = goal_x - rear_x, goal_y - rear_y
        alpha = wrap_angle(math.atan2(dy, dx) - yaw)
        delta = math.atan2(2.0 * wheelbase * math.sin(alpha), max(math.hypot(dx, dy), 1e-6))
        return min(max(-delta / self.car.max_steer, -1.0), 1.0)


class SpeedPID:
    """PI speed control mapped onto throttle and brake (never both)."""

    def __init__(self, config: FollowerConfig):
        self.config = config
        self.integral = 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def pedals(self, target: float, speed: float, dt: float) -> tuple[float, float]:
        """(throttle, brake), each in [0, 1], to bring ``speed`` to ``target`` (m/s)."""
        error = target - speed
        limit = self.config.integral_limit
        self.integral = min(max(self.integral + error * dt, -limit), limit)
        u = self.config.speed_kp * error + self.config.speed_ki * self.integral
        if target < 0.05 and speed < 0.3:
            return 0.0, 1.0  # hold still at a stop
        return min(max(u, 0.0), 1.0), min(max(-u, 0.0), 1.0)


class RouteFollower:
    """Drives a route: the profile's target speed, pure-pursuit steering.

    Stops at the end of the route (target speed falls to 0 over the last metres).
    """

    def __init__(self, route: Route, car: CarParams, config: FollowerConfig | None = None):
        self.config = config or FollowerConfig()
        self.config.validate()
        self.route = route
        self._s, self._v = speed_profile(route, self.config)
        stop = np.sqrt(2.0 * self.config.max_decel * np.maximum(route.length - self._s, 0.0))
        self._v = np.minimum(self._v, stop)
        self._s_list, self._v_list = self._s.tolist(), self._v.tolist()  # for target_speed
        self.steering = PurePursuit(route, car, self.config)
        self.speed = SpeedPID(self.config)

    def target_speed(self, s: float) -> float:
        """Planned speed (m/s) at progress ``s`` (m): ``np.interp`` of the profile, in Python
        floats (the same number, with numpy's own arithmetic and end cases)."""
        xs, vs, s = self._s_list, self._v_list, float(s)
        j = bisect.bisect_right(xs, s) - 1  # xs[j] <= s < xs[j + 1]
        if j < 0:
            return vs[0]
        if j >= len(xs) - 1:
            return vs[-1]
        if xs[j] == s:
            return vs[j]
        slope = (vs[j + 1] - vs[j]) / (xs[j + 1] - xs[j])
        return slope * (s - xs[j]) + vs[j]

    def __call__(self, pose: np.ndarray, speed: float, s: float, dt: float,
                 leader: tuple[float, float] | None = None) -> Controls:
        """Controls for the current pose [x, y, yaw], speed (m/s), progress (m) and period (s).

        ``leader`` = (gap m, speed m/s) of whatever is ahead in the lane (a car,
        or a stop line as a standing leader): the target speed then follows IDM
        (``FollowerConfig.idm``) one second ahead, so the car keeps its distance.
        """
        target = self.target_speed(s)
        if leader is not None:
            gap, leader_speed = leader
            accel = idm_acceleration_one(speed, max(target, 0.1), gap, leader_speed, self.config.idm)
            target = min(target, max(0.0, speed + accel * self.config.follow_horizon))
        throttle, brake = self.speed.pedals(target, speed, dt)
        return Controls(throttle=throttle, steer=self.steering.steer(pose, speed, s), brake=brake)


class LaneKeeper:
    """Pure-pursuit steering towards a lateral offset of a reference path: lane keeping,
    and lane changes when the offset jumps to another lane's.

    The goal point lies ``lookahead`` metres ahead of the car's projection on the
    path, at the wanted offset; the lookahead grows with speed, which sets how
    gently a lane change goes (about two lookahead times, centre to centre).
    """

    def __init__(self, reference, car: CarParams, lookahead_time: float = 1.5, lookahead_min: float = 10.0):
        self.reference, self.car = reference, car
        self.lookahead_time, self.lookahead_min = lookahead_time, lookahead_min

    def steer(self, pose: np.ndarray, speed: float, offset: float) -> float:
        """CARLA steer in [-1, 1] (negative = left) for pose [x, y, yaw] (m, rad), speed (m/s)
        and the wanted lateral ``offset`` from the reference (m, left positive)."""
        wheelbase = self.car.wheelbase
        x, y, yaw = (float(v) for v in pose)
        rear_x = x - 0.5 * wheelbase * math.cos(yaw)
        rear_y = y - 0.5 * wheelbase * math.sin(yaw)
        s, _, _ = self.reference.project(np.array([[x, y]]))
        lookahead = max(self.lookahead_min, self.lookahead_time * abs(speed))
        goal, _ = self.reference.pose_at(s + lookahead, np.array([offset]))
        dx, dy = goal[0, 0] - rear_x, goal[0, 1] - rear_y
        alpha = float(wrap_angle(math.atan2(dy, dx) - yaw))
        delta = math.atan2(2.0 * wheelbase * math.sin(alpha), max(math.hypot(dx, dy), 1e-6))
        return min(max(-delta / self.car.max_steer, -1.0), 1.0)
