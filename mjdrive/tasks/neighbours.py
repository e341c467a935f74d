"""The ego and the vehicles around it in road coordinates, and the tables the highway
tasks observe: seed 002's kinematics table and seed 004's six surrounding vehicles.

Road coordinates: ``s`` along the reference line (m), ``d`` across it (m, left
positive, as everywhere in mjdrive). The tables follow highway-env's frame
instead: x forward, y to the right, so lane index and y grow together.
These are the simulator's states, as highway-env and SUMO give them; no
camera is involved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.tasks.base import ObservationSpec


@dataclass(frozen=True)
class RoadState:
    """Vehicles in road coordinates, each field of shape (N,).

    Attributes:
        s: progress along the reference line (m).
        d: lateral offset (m, left positive).
        speed: speed along the road (m/s).
        lateral_speed: rate of change of d (m/s, left positive).
        lane: nearest lane index (0 = leftmost).
    """

    s: np.ndarray
    d: np.ndarray
    speed: np.ndarray
    lateral_speed: np.ndarray
    lane: np.ndarray


def ego_road_state(world, offsets: np.ndarray) -> RoadState:
    """The ego of a highway ``world`` in road coordinates, one row."""
    reference = world.network.reference
    pose = world.car.pose(world.data)
    s, d, _ = reference.project(pose[None, :2])
    heading = reference.heading(s)[0]
    vx, vy = world.car.velocity(world.data)[:2]
    along = vx * np.cos(heading) + vy * np.sin(heading)
    across = -vx * np.sin(heading) + vy * np.cos(heading)
    return RoadState(s, d, np.array([along]), np.array([across]), nearest_lane(d, offsets))


def traffic_road_state(traffic) -> RoadState:
    """The active vehicles of a :class:`~mjdrive.traffic.HighwayTraffic` in road coordinates."""
    idx = np.flatnonzero(traffic.active)
    goal = traffic.offsets[traffic.target[idx]]
    rate = traffic.lane_width / traffic.config.mobil.duration
    lateral = np.where(np.abs(goal - traffic.d[idx]) > 1e-6, np.sign(goal - traffic.d[idx]) * rate, 0.0)
    d = traffic.d[idx]
    return RoadState(traffic.s[idx], d, traffic.speed[idx], lateral, nearest_lane(d, traffic.offsets))


def nearest_lane(d: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Index of the lane centre nearest each lateral offset ``d`` (m)."""
    return np.argmin(np.abs(np.asarray(d)[:, None] - np.asarray(offsets)[None, :]), axis=1)


# --- seed 002: the kinematics table ----------------------------------------------------------

FEATURES = ("presence", "x", "y", "vx", "vy")


@dataclass(frozen=True)
class KinematicsConfig:
    """Seed 002's V x F observation (highway-env's ``Kinematics``), SI units.

    The table is clipped to these bounds and the Q-network divides by them, which is
    highway-env's normalisation. highway-env's defaults are wider (x +-200 m, relative
    speeds +-80 m/s); with those, a car 10 m ahead and one 20 m ahead differ by 0.05 in
    the network's input, and DQN learned to brake for neither in 20k steps
    (docs/results.md). The ego's own speed keeps the wide range, so 20 and 27 m/s stay apart.
    As in highway-env (``see_behind=False``), vehicles more than two car lengths behind
    are not seen: the slots go to what is ahead and alongside.
    """

    vehicles: int = 5                   # V: the ego and the 4 nearest others (highway-env's default)
    perception_distance: float = 200.0  # m (highway-env's PERCEPTION_DISTANCE)
    see_behind: bool = False
    x_range: float = 50.0               # m: others' relative x within +-this
    v_range: float = 20.0               # m/s: others' relative velocities within +-this
    ego_speed_range: float = 40.0       # m/s: the ego's own speed within +-this (highway-env's MAX_SPEED)

    def validate(self, lanes: int) -> None:
        from mjdrive.checks import check_range

        check_range("KinematicsConfig.vehicles", self.vehicles, 1, 32, integer=True)
        check_range("KinematicsConfig.perception_distance", self.perception_distance, 1.0, 2000.0, "m")
        check_range("KinematicsConfig.x_range", self.x_range, 1.0, 2000.0, "m")
        check_range("KinematicsConfig.v_range", self.v_range, 1.0, 200.0, "m/s")
        check_range("KinematicsConfig.ego_speed_range", self.ego_speed_range, 1.0, 200.0, "m/s")


def kinematics_spec(config: KinematicsConfig, lanes: int, lane_width: float) -> ObservationSpec:
    """Names and bounds of the flattened table: row 0 the ego, then ``car1`` ... ``car{V-1}``."""
    y, v, e = lane_width * lanes, config.v_range, config.ego_speed_range
    ego_low, ego_high = (0.0, -config.x_range, -y, -e, -e), (1.0, config.x_range, y, e, e)
    low, high = (0.0, -config.x_range, -y, -v, -v), (1.0, config.x_range, y, v, v)
    rows = ["ego"] + [f"car{i}" for i in range(1, config.vehicles)]
    names = tuple(f"{row}.{feature}" for row in rows for feature in FEATURES)
    return ObservationSpec(names, ego_low + low * (config.vehicles - 1), ego_high + high * (config.vehicles - 1))


def kinematics_table(ego: RoadState, others: RoadState, offsets: np.ndarray, config: KinematicsConfig,
                     length: float) -> np.ndarray:
    """The V x F table (float, unclipped, SI units).

    Row 0 is the ego: presence 1, x 0, y its offset to the right of the leftmost
    lane centre, vx and vy its speeds along and across the road (right positive).
    Rows 1.. are the nearest others (by distance) within ``perception_distance``,
    relative to the ego: x, y and velocities minus the ego's. ``see_behind=False``
    drops those more than two car lengths (``length``, m) behind. Empty rows are zeros.
    """
    table = np.zeros((config.vehicles, len(FEATURES)))
    ego_y = float(offsets[0] - ego.d[0])
    table[0] = (1.0, 0.0, ego_y, ego.speed[0], -ego.lateral_speed[0])
    dx = others.s - ego.s[0]
    dy = ego.d[0] - others.d
    distance = np.hypot(dx, dy)
    seen = distance < config.perception_distance
    if not config.see_behind:
        seen &= dx > -2.0 * length
    order = np.flatnonzero(seen)[np.argsort(distance[seen], kind="stable")][: config.vehicles - 1]
    rows = slice(1, 1 + len(order))
    table[rows, 0] = 1.0
    table[rows, 1] = dx[order]
    table[rows, 2] = dy[order]
    table[rows, 3] = others.speed[order] - ego.speed[0]
    table[rows, 4] = -(others.lateral_speed[order] - ego.lateral_speed[0])
    return table


# --- seed 004: the six surrounding vehicles ---------------------------------------------------

SIX = ("ahead", "behind", "left_ahead", "left_behind", "right_ahead", "right_behind")


def surrounding_spec(sensing_range: float, max_speed: float, lanes: int) -> ObservationSpec:
    """Seed 004's state: gap (m) and speed (m/s) of the six vehicles of :data:`SIX`, then the
    ego's speed (m/s), acceleration (m/s^2) and lane counted from the right (0 = rightmost)."""
    names = tuple(f"{who}.{what}" for who in SIX for what in ("gap", "speed")) + ("speed", "accel", "lane")
    low = (0.0, 0.0) * len(SIX) + (0.0, -10.0, 0.0)
    high = (sensing_range, max_speed) * len(SIX) + (max_speed, 10.0, float(lanes - 1))
    return ObservationSpec(names, low, high)


def surrounding(ego: RoadState, others: RoadState, lanes: int, sensing_range: float,
                length: float) -> np.ndarray:
    """Gap and speed of the nearest vehicle ahead and behind in the ego's lane and the lanes to its
    left and right, (6, 2), in :data:`SIX` order.

    Gaps are bumper to bumper along the road (m, at least 0). Seed 004's rule for a lane that
    does not exist (the ego is in the leftmost or rightmost lane): gap = the sensing range and
    speed 0; the same stands for "nobody within range".
    """
    out = np.zeros((len(SIX), 2))
    lane = int(ego.lane[0])
    for k, (side, direction) in enumerate(((0, 1), (0, -1), (-1, 1), (-1, -1), (1, 1), (1, -1))):
        out[k] = (sensing_range, 0.0)
        target = lane + side
        if not 0 <= target < lanes:
            continue
        ahead = (others.s - ego.s[0]) * direction
        mine = (others.lane == target) & (ahead > 0.0) & (ahead - length < sensing_range)
        if mine.any():
            j = np.flatnonzero(mine)[np.argmin(ahead[mine])]
            out[k] = (max(ahead[j] - length, 0.0), others.speed[j])
    return out


def leader(ego: RoadState, others: RoadState, length: float, no_leader_gap: float) -> tuple[float, float]:
    """(gap m, speed m/s) of the nearest vehicle ahead in the ego's lane; (``no_leader_gap``, the
    ego's speed) if none."""
    ahead = others.s - ego.s[0]
    mine = (others.lane == ego.lane[0]) & (ahead > 0.0)
    if not mine.any():
        return no_leader_gap, float(ego.speed[0])
    j = np.flatnonzero(mine)[np.argmin(ahead[mine])]
    return float(max(ahead[j] - length, 0.0)), float(others.speed[j])


# --- the ego's lane and those beside it: what a lane change moves into ----------------------------

LANES = ("left", "target", "right")
LANE_FIELDS = ("exists", "ahead.gap", "ahead.speed", "behind.gap", "behind.speed")


def lane_gaps_spec(sensing_range: float, max_speed: float) -> ObservationSpec:
    """Names and bounds of :func:`lane_gaps`' vector (16,): for each lane of :data:`LANES`, the
    fields of :data:`LANE_FIELDS` (1/0, then m, m/s, m, m/s), then ``offset`` (lane widths)."""
    names = tuple(f"{lane}.{what}" for lane in LANES for what in LANE_FIELDS) + ("offset",)
    low = (0.0, 0.0, 0.0, 0.0, 0.0) * len(LANES) + (-2.0,)
    high = (1.0, sensing_range, max_speed, sensing_range, max_speed) * len(LANES) + (2.0,)
    return ObservationSpec(names, low, high)


def lane_gaps(ego: RoadState, others: RoadState, lane: int, offsets: np.ndarray, lane_width: float,
              half_width: float, sensing_range: float, length: float) -> np.ndarray:
    """The ego's target ``lane`` (the lane it is in, or changing into) and the lanes to its left and
    right, as a lane change finds them, in :func:`lane_gaps_spec`'s order (16,).

    Per lane of :data:`LANES`: whether it exists (1/0), then gap (m, bumper to bumper along the
    road, at least 0) and speed (m/s) of the nearest vehicle ahead of the ego in it and of the
    nearest one behind. Then ``offset``: how far the ego's centre is from the target lane's
    centre, in lane widths, left positive (mid-change, the side it comes from).

    A vehicle is in a lane if its body (``half_width``, m, either side of its centre) overlaps the
    lane, or if it is moving sideways towards it from less than a lane away (a lane change into
    it): one changing lanes counts in both, as the traffic model counts it. A vehicle level with
    the ego (same ``s``) counts as ahead, at gap 0. Nobody within ``sensing_range`` ahead or
    behind, and a lane that does not exist, read as the sensing range at the ego's own speed
    (no closing): unlike :func:`surrounding`'s speed 0, which a rule would read as a car
    standing at the range.
    """
    offsets = np.asarray(offsets, dtype=float)
    table = np.zeros((len(LANES), len(LANE_FIELDS)))
    speed = float(ego.speed[0])
    reach = 0.5 * lane_width + half_width
    ds = others.s - ego.s[0]
    gap = np.maximum(np.abs(ds) - length, 0.0)
    for k, side in enumerate((-1, 0, 1)):  # lane index - 1 is the lane to the left
        table[k] = (0.0, sensing_range, speed, sensing_range, speed)
        target = lane + side
        if not 0 <= target < len(offsets):
            continue
        table[k, 0] = 1.0
        across = offsets[target] - others.d
        moving_in = (others.lateral_speed != 0.0) & (np.sign(others.lateral_speed) == np.sign(across)) \
            & (np.abs(across) < lane_width)
        there = (np.abs(across) < reach) | moving_in
        for column, ahead in ((1, ds >= 0.0), (3, ds < 0.0)):
            mine = there & ahead & (gap < sensing_range)
            if mine.any():
                j = np.flatnonzero(mine)[np.argmin(gap[mine])]
                table[k, column:column + 2] = (gap[j], others.speed[j])
    offset = (float(ego.d[0]) - offsets[lane]) / lane_width
    return np.append(table.ravel(), offset)
