"""Town traffic: IDM cars on the lane graph, through signalised junctions, both ways.

Every car is (lane, s) on the town's lanes and plans two lanes ahead, chosen
at random among the successors (so it turns left, right or goes straight,
and drives every street in both directions). Its leader is the nearest car
(or the ego) ahead along that plan; a red or yellow light on its approach
is a standing leader at the stop line. All updates are numpy over all cars.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjdrive.checks import check_interval, check_range
from mjdrive.roads import RoadNetwork
from mjdrive.traffic.idm import NO_LEADER_GAP, IDMConfig, idm_acceleration
from mjdrive.traffic.pedestrians import PedestrianConfig, Pedestrians
from mjdrive.traffic.signals import GREEN, YELLOW, SignalConfig, Signals

_LANE_KEY = 1e5  # m; sort key = lane * _LANE_KEY + s


def _town_idm() -> IDMConfig:
    # Urban values (Treiber & Kesting 2013, Table 11.2 "city"): a = 1.0, b = 1.5, T = 1.0 s, s0 = 2 m.
    return IDMConfig(max_accel=1.0, comfort_decel=1.5, time_headway=1.0, min_gap=2.0)


@dataclass(frozen=True)
class TownTrafficConfig:
    """Town traffic settings (SI units)."""

    vehicles: int = 20
    desired_speed: tuple[float, float] = (7.0, 10.0)   # m/s (25-36 km/h), drawn per car
    turn_speed: float = 5.0                            # m/s, most a car takes a junction at
    spawn_gap: float = 6.0                             # m, least bumper-to-bumper gap at spawn
    ego_clearance: float = 20.0                        # m kept free around the ego at spawn
    idm: IDMConfig = field(default_factory=_town_idm)
    signals: SignalConfig = field(default_factory=SignalConfig)
    pedestrians: PedestrianConfig = field(default_factory=lambda: PedestrianConfig(count=0))

    def validate(self, capacity: int) -> None:
        check_range("TownTrafficConfig.vehicles", self.vehicles, 0, capacity, integer=True)
        check_interval("TownTrafficConfig.desired_speed", self.desired_speed, 0.0, 20.0, "m/s")


class TownTraffic:
    """Cars on the town's lane graph, updated once per control period.

    Args:
        network: the town (with ``junctions``).
        capacity: the most cars at once (the world's kinematic car pool).
        footprint: a car's footprint corners in its own frame (4, 2) m.
    """

    def __init__(self, network: RoadNetwork, config: TownTrafficConfig, capacity: int,
                 footprint: np.ndarray):
        if not network.junctions:
            raise ValueError(f"town traffic needs a network with junctions; {network.name!r} has none")
        config.validate(capacity)
        self.network, self.config, self.capacity = network, config, capacity
        self.signals = Signals(network, config.signals)
        self.pedestrians = Pedestrians(network, config.pedestrians, self.signals)
        self.front = float(footprint[:, 0].max())
        self.rear = float(-footprint[:, 0].min())
        self.half_width = float(footprint[:, 1].max())
        lanes = network.lanes
        self.lane_length = np.array([lane.length for lane in lanes])
        self.is_street = np.array([lane.name.startswith("street") for lane in lanes])
        self.lane_curvature = np.array([abs(lane.path.k[0]) for lane in lanes])
        # Which signalised approach (index into Signals' approaches) each lane arrives on.
        self.lane_approach = np.full(len(lanes), -1)
        self.stop_back = np.zeros(len(lanes))
        k = 0
        for junction in network.junctions:
            for approach in junction.approaches:
                self.lane_approach[approach.incoming] = k
                self.stop_back[approach.incoming] = approach.stop_back
                k += 1
        self._successors = [np.array(network.successors[i], dtype=int) for i in range(len(lanes))]
        self._table = network._all_segments._table  # one segment per town lane, in lane order
        if len(network._all_segments.segments) != len(lanes):
            raise ValueError("town traffic expects every lane to be a single line or arc")
        n = capacity
        self.active = np.zeros(n, dtype=bool)
        self.lane = np.zeros(n, dtype=int)
        self.s = np.zeros(n)
        self.speed = np.zeros(n)
        self.desired = np.zeros(n)
        self.plan = np.zeros((n, 2), dtype=int)
        self.time = 0.0
        self.rng = np.random.default_rng(0)
        self.ego_leader: tuple[float, float] = (NO_LEADER_GAP, 0.0)
        self._ego_lane, self._ego_s = -1, 0.0

    # --- populating -----------------------------------------------------------------------

    def reset(self, ego_pose: np.ndarray, ego_speed: float, seed: int | None = None) -> None:
        """Remove everyone and spawn ``config.vehicles`` on the streets, clear of the ego."""
        self.rng = np.random.default_rng(seed)
        self.time = 0.0
        self.active[:] = False
        self.pedestrians.reset(None if seed is None else seed + 1)
        self._locate_ego(ego_pose)
        streets = np.flatnonzero(self.is_street)
        pitch = self.front + self.rear + self.config.spawn_gap
        placed = 0
        attempts = 0
        while placed < self.config.vehicles:
            attempts += 1
            if attempts > 100 * max(1, self.config.vehicles):
                raise ValueError(f"could not place {self.config.vehicles} cars {pitch:.1f} m apart "
                                 "in the town; use fewer")
            lane = int(self.rng.choice(streets))
            s = float(self.rng.uniform(self.rear, self.lane_length[lane] - self.front - 6.0))
            same = self.active & (self.lane == lane)
            if np.any(np.abs(self.s[same] - s) < pitch):
                continue
            if lane == self._ego_lane and abs(s - self._ego_s) < self.config.ego_clearance:
                continue
            i = placed
            self.active[i], self.lane[i], self.s[i] = True, lane, s
            self.desired[i] = self.rng.uniform(*self.config.desired_speed)
            self.speed[i] = 0.5 * self.desired[i]
            self.plan[i, 0] = self.rng.choice(self._successors[lane])
            self.plan[i, 1] = self.rng.choice(self._successors[self.plan[i, 0]])
            placed += 1
        self.ego_leader = self._ego_leader(self._entries(ego_speed), ego_speed)

    def _locate_ego(self, pose: np.ndarray) -> None:
        lane, s, _ = self.network.locate(np.asarray(pose, dtype=float)[None])
        self._ego_lane, self._ego_s = int(lane[0]), float(s[0])

    # --- the update ---------------------------------------------------------------------------

    def advance(self, dt: float, ego_pose: np.ndarray, ego_speed: float) -> None:
        """Advance every car by ``dt`` seconds, the ego (pose, speed) as it is now."""
        self.time += dt
        self.pedestrians.advance(dt, self.time)
        self._locate_ego(ego_pose)
        idx = np.flatnonzero(self.active)
        entries = self._entries(ego_speed)
        self.ego_leader = self._ego_leader(entries, ego_speed)
        if len(idx) == 0:
            return
        gap, leader_speed = self._leaders(entries, idx, self.lane[idx], self.s[idx], self.plan[idx])
        gap, leader_speed = self._obey_signals(idx, gap, leader_speed)
        desired = self._desired_speed(idx)
        accel = idm_acceleration(self.speed[idx], desired, gap, leader_speed, self.config.idm)
        new_speed = np.maximum(self.speed[idx] + accel * dt, 0.0)
        self.s[idx] += 0.5 * (self.speed[idx] + new_speed) * dt
        self.speed[idx] = new_speed
        self._change_lanes(idx)

    def _entries(self, ego_speed: float):
        """Cars and the ego by (lane, s), sorted: (key, owner, s, speed); owner -1 = ego."""
        idx = np.flatnonzero(self.active)
        owner, lane, s, speed = idx, self.lane[idx], self.s[idx], self.speed[idx]
        if self._ego_lane >= 0:
            owner = np.append(owner, -1)
            lane = np.append(lane, self._ego_lane)
            s = np.append(s, self._ego_s)
            speed = np.append(speed, ego_speed)
        key = lane * _LANE_KEY + s
        order = np.argsort(key, kind="stable")
        return key[order], owner[order], s[order], speed[order]

    def _first_on(self, entries, lane: np.ndarray, after: np.ndarray):
        """The first entry on each ``lane`` with s > ``after``: (found, s, speed), each (K,)."""
        key, owner, s, speed = entries
        if len(key) == 0:
            return np.zeros(len(lane), dtype=bool), np.zeros(len(lane)), np.zeros(len(lane))
        pos = np.searchsorted(key, lane * _LANE_KEY + after, side="right")
        p = np.minimum(pos, len(key) - 1)
        found = (pos < len(key)) & ((key[p] // _LANE_KEY).astype(int) == lane)
        return found, s[p], speed[p]

    def _leaders(self, entries, idx, lane, s, plan):
        """Gap (m) and speed (m/s) of the nearest road user ahead along the lane and the
        two planned after it."""
        length = self.front + self.rear
        found, s_other, v_other = self._first_on(entries, lane, s)
        gap = np.where(found, s_other - s - length, NO_LEADER_GAP)
        speed = np.where(found, v_other, self.speed[idx])
        to_end = self.lane_length[lane] - s
        for step in range(2):
            ahead, s_other, v_other = self._first_on(entries, plan[:, step], np.full(len(idx), -1.0))
            take = ~found & ahead
            gap = np.where(take, to_end + s_other - length, gap)
            speed = np.where(take, v_other, speed)
            found |= ahead
            to_end = to_end + self.lane_length[plan[:, step]]
        return gap, speed

    def _ego_leader(self, entries, ego_speed: float) -> tuple[float, float]:
        """(gap m, speed m/s) of what is ahead of the ego: a car on its lane or on
        any lane that follows it, or its approach's stop line when that light is
        not green. For classical controllers and ground truth."""
        if self._ego_lane < 0:
            return NO_LEADER_GAP, ego_speed
        length = self.front + self.rear
        lane, s = self._ego_lane, self._ego_s
        found, s_other, v_other = self._first_on(entries, np.array([lane]), np.array([s]))
        if found[0]:
            best = (float(s_other[0] - s - length), float(v_other[0]))
        else:
            best = (NO_LEADER_GAP, ego_speed)
            nexts = self._successors[lane]
            found, s_other, v_other = self._first_on(entries, nexts, np.full(len(nexts), -1.0))
            for ok, so, vo in zip(found, s_other, v_other):
                gap = float(self.lane_length[lane] - s + so - length)
                if ok and gap < best[0]:
                    best = (gap, float(vo))
        to_line = self.ego_stop_line()
        if to_line < best[0]:
            best = (to_line, 0.0)
        return best

    def ego_stop_line(self) -> float:
        """Gap (m) from the ego's front bumper to the stop line ahead when its light
        is not green, else ``NO_LEADER_GAP``: the map and signal state, as CARLA's
        ``get_traffic_light_state`` and waypoints give a driving stack."""
        lane = self._ego_lane
        approach = self.lane_approach[lane] if lane >= 0 else -1
        if approach < 0 or self.signals.lights(self.time)[approach] == GREEN:
            return NO_LEADER_GAP
        to_line = float(self.lane_length[lane] - self.stop_back[lane] - self._ego_s - self.front)
        return max(to_line, 0.0) if to_line > -0.5 else NO_LEADER_GAP

    def _obey_signals(self, idx, gap, leader_speed):
        """A red light, or a yellow one the car can stop for, is a standing leader at the stop line."""
        lights = self.signals.lights(self.time)
        approach = self.lane_approach[self.lane[idx]]
        has_light = approach >= 0
        state = np.where(has_light, lights[np.maximum(approach, 0)], GREEN)
        to_line = self.lane_length[self.lane[idx]] - self.stop_back[self.lane[idx]] - self.s[idx] - self.front
        speed = self.speed[idx]
        # On yellow a car stops if it can at its comfortable deceleration; on red if
        # it can at all (a car already too close to stop goes on, as drivers do).
        can_stop = to_line > speed ** 2 / (2.0 * self.config.idm.comfort_decel)
        can_stop_at_all = to_line > speed ** 2 / (2.0 * self.config.idm.max_decel)
        stop = (state != GREEN) & np.where(state == YELLOW, can_stop, can_stop_at_all)
        closer = stop & (to_line < gap)
        return np.where(closer, np.maximum(to_line, 0.0), gap), np.where(closer, 0.0, leader_speed)

    def _desired_speed(self, idx) -> np.ndarray:
        """Cruise on streets; slow to ``turn_speed`` on a turning connector and before it."""
        desired = self.desired[idx].copy()
        turning = self.lane_curvature[self.lane[idx]] > 0
        next_turn = self.is_street[self.lane[idx]] & (self.lane_curvature[self.plan[idx, 0]] > 0)
        near_end = self.lane_length[self.lane[idx]] - self.s[idx] < 20.0
        slow = turning | (next_turn & near_end)
        return np.where(slow, np.minimum(desired, self.config.turn_speed), desired)

    def _change_lanes(self, idx) -> None:
        """Cars past their lane's end move on to their plan's next lane (and plan one more)."""
        while True:
            over = idx[self.s[idx] > self.lane_length[self.lane[idx]]]
            if len(over) == 0:
                return
            self.s[over] -= self.lane_length[self.lane[over]]
            self.lane[over] = self.plan[over, 0]
            self.plan[over, 0] = self.plan[over, 1]
            for i in over:  # a handful per step
                self.plan[i, 1] = self.rng.choice(self._successors[self.plan[i, 0]])

    # --- output ------------------------------------------------------------------------------

    def poses(self) -> np.ndarray:
        """World poses [x, y, yaw] of all ``capacity`` slots, (capacity, 3); inactive rows are garbage."""
        lane = self.lane
        s = np.minimum(np.maximum(self.s, 0.0), self.lane_length[lane])
        x, y = self._table.points(s, lane)
        heading = self._table.h0[lane] + self._table.k[lane] * s
        return np.column_stack([x, y, heading])
