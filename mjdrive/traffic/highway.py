"""Highway traffic: IDM car following and MOBIL lane changes on exact curved lanes.

Every vehicle lives in the road's own coordinates: progress ``s`` along the
reference line and lateral offset ``d`` from it (lanes are exact parallel
offsets), so lane-centre tracking on curves is exact and neighbour search is
a sort. All updates are numpy over all vehicles; nothing loops per vehicle.
The ego is one more road user in the neighbour search: traffic follows it,
and yields to it, like any other vehicle, but the traffic model never moves it.

Two ways to populate the road:
- a fixed count spawned around the ego (seed 002's 20-80 vehicles on 3 lanes);
- Poisson insertion (seed 004): slow cars appear ahead of the ego, fast ones
  behind, and cars far from the ego are removed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjdrive.checks import check_interval, check_range
from mjdrive.roads import RoadNetwork
from mjdrive.traffic.idm import NO_LEADER_GAP, IDMConfig, MOBILConfig, idm_acceleration, mobil_gain

_LANE_KEY = 1e7  # m; sort key = lane * _LANE_KEY + s keeps lanes apart
# The sentinel entries' owner, lane and s or speed (see _Entries).
_SENTINEL, _NO_LANE, _ZERO = np.array([-2]), np.array([-1]), np.array([0.0])


@dataclass(frozen=True)
class PoissonConfig:
    """Seed 004's insertion of slow and fast cars (rates per second, speeds in m/s).

    Seed 004 gives 55.55 m/s for the fast cars but also a 22.22 m/s speed limit
    that all its cars keep; the fast cars here drive at the limit.
    """

    slow_rate: float = 0.1
    slow_speed: float = 11.1
    fast_rate: float = 0.01
    fast_speed: float = 22.22
    insert_ahead: float = 150.0    # m ahead of the ego where slow cars appear
    insert_behind: float = 100.0   # m behind the ego where fast cars appear
    remove_beyond: float = 300.0   # m from the ego beyond which cars are removed
    pool: int = 40                 # kinematic cars kept for insertion


@dataclass(frozen=True)
class HighwayTrafficConfig:
    """Highway traffic settings (SI units)."""

    vehicles: int = 40                             # seed 002 sweeps 20, 40, 60, 80
    desired_speed: tuple[float, float] = (20.0, 30.0)  # m/s, drawn uniformly per vehicle
    spawn_behind: float = 100.0                    # m behind the ego ...
    spawn_ahead: float = 600.0                     # ... to m ahead of it
    spawn_gap: float = 8.0                         # m, least bumper-to-bumper gap at spawn
    ego_clearance: float = 20.0                    # m kept free before and behind the ego at spawn
    idm: IDMConfig = field(default_factory=IDMConfig)
    mobil: MOBILConfig = field(default_factory=MOBILConfig)
    poisson: PoissonConfig | None = None           # set for seed 004's mode (then vehicles = 0)

    def validate(self, capacity: int) -> None:
        check_range("HighwayTrafficConfig.vehicles", self.vehicles, 0, capacity, integer=True)
        check_interval("HighwayTrafficConfig.desired_speed", self.desired_speed, 0.0, 60.0, "m/s")


@dataclass(frozen=True)
class _Entries:
    """Everyone on the road by lane, sorted by key = lane * ``_LANE_KEY`` + s; arrays of shape (E,).

    A vehicle changing lanes is in both lanes; the ego is in every lane its body
    overlaps (``ego_lanes``). Everyone has the same footprint (the ego is the same car).
    The first and last entries are sentinels (keys -inf and +inf, lane -1, owner -2),
    so that a search stepping past the first or last vehicle needs no bounds check.

    Attributes:
        key: the sort key (m).
        owner: vehicle index; -1 the ego, -2 a sentinel.
        lane: lane index of the entry; -1 a sentinel.
        s: progress along the reference (m).
        speed: m/s.
        ego_lanes: the lanes holding an entry of the ego.
    """

    key: np.ndarray
    owner: np.ndarray
    lane: np.ndarray
    s: np.ndarray
    speed: np.ndarray
    ego_lanes: list[int]


@dataclass
class EgoOnRoad:
    """The ego in road coordinates: s, d (m), speed (m/s), half width (m).

    The ego is the same car as the traffic, so it has the traffic's length.
    """

    s: float
    d: float
    speed: float
    half_width: float = 0.9


class HighwayTraffic:
    """Vehicles on a one-way multi-lane road, updated once per control period.

    Args:
        network: a road with ``reference`` and ``lane_offsets`` (the highway).
        capacity: the most vehicles at once (the world's kinematic car pool).
        footprint: a vehicle's footprint corners in its own frame (4, 2) m.
    """

    def __init__(self, network: RoadNetwork, config: HighwayTrafficConfig, capacity: int,
                 footprint: np.ndarray):
        if network.reference is None:
            raise ValueError(f"highway traffic needs a road with a reference line; {network.name!r} has none")
        config.validate(capacity)
        self.network, self.config, self.capacity = network, config, capacity
        self.reference = network.reference
        self.offsets = np.asarray(network.lane_offsets, dtype=float)
        self.lane_width = float(network.lanes[0].width)
        self.front = float(footprint[:, 0].max())
        self.rear = float(-footprint[:, 0].min())
        self.half_width = float(footprint[:, 1].max())
        self.length = self.front + self.rear
        n = capacity
        self.active = np.zeros(n, dtype=bool)
        self.s = np.zeros(n)
        self.d = np.zeros(n)
        self.speed = np.zeros(n)
        self.desired = np.zeros(n)
        self.lane = np.zeros(n, dtype=int)
        self.target = np.zeros(n, dtype=int)
        self.since_change = np.zeros(n)
        self.accel = np.zeros(n)
        self.time = 0.0
        self._until_decision = 0.0
        self.rng = np.random.default_rng(0)
        self.vehicles = config.vehicles
        """How many vehicles :meth:`spawn` places (``config.vehicles`` unless :meth:`set_vehicles`)."""
        self.ego_leader: tuple[float, float] = (NO_LEADER_GAP, 0.0)
        """(gap m, speed m/s) of what was ahead of the ego at the last step, for
        classical controllers and ground truth (a learning agent uses its sensors)."""

    # --- populating ------------------------------------------------------------------------

    def set_vehicles(self, count: int) -> None:
        """Spawn ``count`` vehicles from the next reset on (at most the capacity)."""
        check_range("vehicles", count, 0, self.capacity, integer=True)
        self.vehicles = int(count)

    def reset(self, ego_pose: np.ndarray, ego_speed: float, seed: int | None = None) -> None:
        """Remove everyone, then spawn ``config.vehicles`` around the ego at pose
        [x, y, yaw]; deterministic in ``seed``."""
        self.spawn(self.ego_on_road(ego_pose, ego_speed), seed)

    def advance(self, dt: float, ego_pose: np.ndarray, ego_speed: float) -> None:
        """Advance every vehicle by ``dt`` seconds, the ego (pose [x, y, yaw], speed) as it is now."""
        self.step(dt, self.ego_on_road(ego_pose, ego_speed))

    def spawn(self, ego: EgoOnRoad, seed: int | None = None) -> None:
        """Remove everyone, then spawn :attr:`vehicles` around the ego, deterministic in ``seed``."""
        self.rng = np.random.default_rng(seed)
        self.active[:] = False
        self.time = 0.0
        self._until_decision = 0.0
        self.since_change[:] = self.config.mobil.cooldown
        lanes, s = self._spawn_slots(ego, self.vehicles)
        self._insert(lanes, s, self.rng.uniform(*self.config.desired_speed, len(s)), ego)
        self.ego_leader = self._leader_of(ego, self._entries(ego))

    def _spawn_slots(self, ego: EgoOnRoad, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Lane and s (m) of ``count`` vehicles spread over the stretch around the ego,
        at least ``spawn_gap`` apart and clear of the ego."""
        cfg = self.config
        lanes = np.sort(self.rng.integers(0, len(self.offsets), count))
        start = max(0.0, ego.s - cfg.spawn_behind)
        end = min(self.reference.length - self.front, ego.s + cfg.spawn_ahead)
        pitch = self.front + self.rear + cfg.spawn_gap
        ego_lane = self.lane_of(np.array([ego.d]))[0]
        out_lane, out_s = [], []
        for lane in range(len(self.offsets)):
            n = int((lanes == lane).sum())
            blocked = (ego.s - cfg.ego_clearance, ego.s + cfg.ego_clearance) if lane == ego_lane else None
            out_s.append(_spread(self.rng, n, start, end, pitch, blocked))
            out_lane.append(np.full(len(out_s[-1]), lane))
        return np.concatenate(out_lane).astype(int), np.concatenate(out_s)

    def _insert(self, lanes: np.ndarray, s: np.ndarray, desired: np.ndarray,
                ego: EgoOnRoad | None = None) -> None:
        free = np.flatnonzero(~self.active)[:len(s)]
        if len(free) < len(s):
            raise ValueError(f"more vehicles ({len(s)}) than free kinematic cars ({len(free)})")
        self.active[free] = True
        self.lane[free] = self.target[free] = lanes
        self.s[free], self.d[free] = s, self.offsets[lanes]
        self.desired[free] = desired
        self.since_change[free] = self.config.mobil.cooldown
        # Start no faster than lets each car stop behind whatever is ahead (the ego
        # included) at its comfortable deceleration, and near the equilibrium speed.
        self.speed[free] = desired
        gaps, leader_speed = self._leaders(self._entries(ego), free)
        idm = self.config.idm
        room = np.maximum(gaps - idm.min_gap, 0.0)
        stoppable = np.sqrt(leader_speed ** 2 + 2.0 * idm.comfort_decel * room)
        self.speed[free] = np.minimum.reduce([desired, stoppable, room / idm.time_headway + leader_speed])

    def lane_of(self, d: np.ndarray) -> np.ndarray:
        """Nearest lane index to lateral offsets ``d`` (m)."""
        return np.argmin(np.abs(np.asarray(d)[:, None] - self.offsets[None, :]), axis=1)

    # --- the update ----------------------------------------------------------------------------

    def step(self, dt: float, ego: EgoOnRoad | None = None) -> None:
        """Advance every vehicle by ``dt`` seconds, the ego taken as it is now."""
        self.time += dt
        self.since_change += dt
        if self.config.poisson is not None and ego is not None:
            self._poisson(dt, ego)
        idx = np.flatnonzero(self.active)
        entries = self._entries(ego)
        if ego is not None:
            self.ego_leader = self._leader_of(ego, entries)
        if len(idx) == 0:
            return
        gaps, leader_speed = self._leaders(entries, idx)
        accel = idm_acceleration(self.speed[idx], self.desired[idx], gaps, leader_speed, self.config.idm)
        self.accel[idx] = accel
        if self._decision_clock(dt):
            self._change_lanes(entries, idx, accel)  # nobody has moved since the entries were taken
        self._move(dt, idx, accel)
        gone = self.active & (self.s > self.reference.length - self.front)
        self.active[gone] = False

    def _decision_clock(self, dt: float) -> bool:
        """True once every ``mobil.decision_period`` seconds: when lane changes are considered."""
        self._until_decision -= dt
        if self._until_decision > 1e-9:
            return False
        self._until_decision += self.config.mobil.decision_period
        return True

    def _ego_lanes(self, ego: EgoOnRoad) -> list[int]:
        """The lanes the ego's body overlaps."""
        reach = 0.5 * self.lane_width + ego.half_width
        return [lane for lane, offset in enumerate(self.offsets.tolist()) if abs(offset - ego.d) < reach]

    def _entries(self, ego: EgoOnRoad | None) -> _Entries:
        """Everyone on the road by lane, sorted (see :class:`_Entries`)."""
        idx = np.flatnonzero(self.active)
        lane = self.lane[idx]
        changing = idx[self.target[idx] != lane]
        vehicles = np.concatenate([idx, changing])
        ego_lanes = [] if ego is None else self._ego_lanes(ego)
        n = len(ego_lanes)
        # The sentinels first and last in the unsorted arrays too: a stable sort keeps them there.
        owner = np.concatenate([_SENTINEL, vehicles, np.full(n, -1), _SENTINEL])
        lanes = np.concatenate([_NO_LANE, lane, self.target[changing], np.array(ego_lanes, dtype=int), _NO_LANE])
        s = np.concatenate([_ZERO, self.s[vehicles], np.full(n, 0.0 if ego is None else ego.s), _ZERO])
        speed = np.concatenate([_ZERO, self.speed[vehicles], np.full(n, 0.0 if ego is None else ego.speed), _ZERO])
        key = lanes * _LANE_KEY + s
        key[0], key[-1] = -np.inf, np.inf
        order = np.argsort(key, kind="stable")
        return _Entries(key[order], owner[order], lanes[order], s[order], speed[order], ego_lanes)

    def _leaders(self, entries: _Entries, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gap (m) to and speed (m/s) of the nearest vehicle ahead of each of ``idx``
        in every lane it occupies."""
        s, speed, lane, target = self.s[idx], self.speed[idx], self.lane[idx], self.target[idx]
        gaps, speeds = self._ahead(entries, s, speed, lane)
        changing = target != lane
        if not changing.any():
            return gaps, speeds
        g2, v2 = self._ahead(entries, s, speed, target)
        closer = changing & (g2 < gaps)
        return np.where(closer, g2, gaps), np.where(closer, v2, speeds)

    def _ahead(self, entries: _Entries, s, speed, lanes) -> tuple[np.ndarray, np.ndarray]:
        """(gap m, speed m/s) of the nearest entry ahead of vehicles at ``s`` (m) in ``lanes``;
        (``NO_LEADER_GAP``, their own ``speed``) where there is none."""
        # side="right" passes over the vehicle's own entry, whose key is equal.
        pos = entries.key.searchsorted(lanes * _LANE_KEY + s, side="right")
        valid = entries.lane[pos] == lanes
        gaps = np.where(valid, entries.s[pos] - s - self.length, NO_LEADER_GAP)
        return gaps, np.where(valid, entries.speed[pos], speed)

    def _behind(self, entries: _Entries, s_query, lanes):
        """(owner, gap to us, speed) of the nearest entry behind ``s_query`` in ``lanes``."""
        pos = entries.key.searchsorted(lanes * _LANE_KEY + s_query, side="left") - 1
        valid = entries.lane[pos] == lanes
        gap = np.where(valid, s_query - entries.s[pos] - self.length, NO_LEADER_GAP)
        return np.where(valid, entries.owner[pos], -2), gap, np.where(valid, entries.speed[pos], 0.0)

    def _occupied(self, entries: _Entries, lanes, s_query) -> np.ndarray:
        """Whether anyone in ``lanes`` is within a car length plus the minimum gap of ``s_query``."""
        key = entries.key
        reach = self.length + self.config.idm.min_gap
        lo = key.searchsorted(lanes * _LANE_KEY + s_query - reach, side="left")
        hi = key.searchsorted(lanes * _LANE_KEY + s_query + reach, side="right")
        return hi > lo

    def _change_lanes(self, entries: _Entries, idx, accel) -> None:
        """MOBIL for every settled vehicle past its cooldown; at most one change each.

        The candidates' neighbours in their own lane and both adjacent lanes come
        from one search each, and all the IDM accelerations MOBIL compares from one
        call: in each of the three lanes, the follower's with us as its leader
        (``a_follow``) and with the leader ahead of us instead (``a_gone``); and ours
        behind the leader in each adjacent lane (``a_self_new``).
        """
        cfg = self.config.mobil
        settled = (self.target[idx] == self.lane[idx]) & (self.since_change[idx] >= cfg.cooldown)
        cand = idx[settled]
        n = len(cand)
        if n == 0:
            return
        a_self = accel[settled]
        lane, s, speed = self.lane[cand], self.s[cand], self.speed[cand]
        # Rows: the own lane, then the lane to the left (index - 1), then to the right,
        # clipped to the road (the ``ok`` mask drops those below).
        lanes = np.concatenate([lane, np.maximum(lane - 1, 0), np.minimum(lane + 1, len(self.offsets) - 1)])
        s3, speed3 = np.tile(s, 3), np.tile(speed, 3)
        lead_gap, lead_speed = self._ahead(entries, s3, speed3, lanes)
        owner, gap, follower_speed = self._behind(entries, s3, lanes)
        follower_desired = np.where(owner >= 0, self.desired[np.maximum(owner, 0)], follower_speed + 5.0)
        accels = idm_acceleration(
            np.concatenate([follower_speed, follower_speed, speed3[n:]]),
            np.concatenate([follower_desired, follower_desired, np.tile(self.desired[cand], 2)]),
            np.concatenate([gap, gap + lead_gap + self.length, lead_gap[n:]]),
            np.concatenate([speed3, lead_speed, lead_speed[n:]]),
            self.config.idm)
        none_behind = np.concatenate([owner == -2, owner == -2])
        accels[:6 * n][none_behind] = 0.0
        a_follow, a_gone = accels[:3 * n].reshape(3, n), accels[3 * n:6 * n].reshape(3, n)
        a_self_new = accels[6 * n:].reshape(2, n)
        occupied = self._occupied(entries, lanes[n:], s3[n:]).reshape(2, n)
        lead_gap, gap, lanes = lead_gap.reshape(3, n), gap.reshape(3, n), lanes.reshape(3, n)
        best_gain = np.full(n, -np.inf)
        best_lane = lane.copy()
        for k, (step, bias) in enumerate(((-1, -cfg.keep_right_bias), (+1, cfg.keep_right_bias))):  # left, right
            row = k + 1  # this lane's row in lanes, lead_gap, gap, a_follow and a_gone
            new = lanes[row]
            ok = (lane + step >= 0) & (lane + step < len(self.offsets))
            gain, safe = mobil_gain(a_self, a_self_new[k], a_gone[row], a_follow[row], a_follow[0], a_gone[0], cfg)
            gain = gain + bias
            # Room beside us (nobody overlapping, even at the same s) and safe for us
            # too: no hard braking behind the new leader (as highway-env checks).
            room = (~occupied[k] & (lead_gap[row] > self.config.idm.min_gap)
                    & (gap[row] > self.config.idm.min_gap) & (a_self_new[k] >= -cfg.safe_decel))
            better = ok & safe & room & (gain > cfg.threshold) & (gain > best_gain)
            best_gain = np.where(better, gain, best_gain)
            best_lane = np.where(better, new, best_lane)
        moving = np.flatnonzero(best_lane != lane)
        keep = self._without_conflicts(cand[moving], best_lane[moving])
        movers = cand[moving][keep]
        self.target[movers] = best_lane[moving][keep]
        self.since_change[movers] = 0.0

    def _without_conflicts(self, movers: np.ndarray, lanes: np.ndarray) -> np.ndarray:
        """Which lane-change decisions to keep, (len(movers),) bool.

        Each MOBIL decision saw the road before the others; two cars moving into
        one lane from either side at once are both kept only if they are a safe
        distance apart (otherwise the one further ahead goes).
        """
        pitch = self.front + self.rear + self.config.idm.min_gap
        keep = np.zeros(len(movers), dtype=bool)
        for lane in np.unique(lanes):
            group = np.flatnonzero(lanes == lane)
            last = np.inf
            for k in group[np.argsort(-self.s[movers[group]])]:
                if last - self.s[movers[k]] >= pitch:
                    keep[k] = True
                    last = self.s[movers[k]]
        return keep

    def _move(self, dt: float, idx, accel) -> None:
        speed = self.speed[idx]
        new_speed = np.maximum(speed + accel * dt, 0.0)
        advance = 0.5 * (speed + new_speed) * dt  # exact for constant acceleration until a stop
        if self.reference.straight:  # every lane as long as the reference: the factor below is 1
            self.s[idx] += advance
        else:  # arc length along a lane at offset d is (1 - k d) times the reference's
            k = self.reference.curvature(self.s[idx])
            self.s[idx] += advance / np.maximum(1.0 - k * self.d[idx], 0.5)
        self.speed[idx] = new_speed
        # Lateral: slide towards the target lane centre at a constant rate.
        target, d = self.target[idx], self.d[idx]
        goal = self.offsets[target]
        rate = self.lane_width / self.config.mobil.duration
        d += np.minimum(np.maximum(goal - d, -rate * dt), rate * dt)
        self.d[idx] = d
        arrived = idx[(np.abs(goal - d) < 1e-6) & (target != self.lane[idx])]
        self.lane[arrived] = self.target[arrived]

    def _poisson(self, dt: float, ego: EgoOnRoad) -> None:
        cfg = self.config.poisson
        far = self.active & (np.abs(self.s - ego.s) > cfg.remove_beyond)
        self.active[far] = False
        for rate, speed, at in ((cfg.slow_rate, cfg.slow_speed, ego.s + cfg.insert_ahead),
                                (cfg.fast_rate, cfg.fast_speed, ego.s - cfg.insert_behind)):
            for _ in range(self.rng.poisson(rate * dt)):
                lane = int(self.rng.integers(len(self.offsets)))
                if 0 <= at <= self.reference.length - self.front and self._free(lane, at, ego) \
                        and (~self.active).any():
                    self._insert(np.array([lane]), np.array([at]), np.array([speed]), ego)

    def _free(self, lane: int, s: float, ego: EgoOnRoad) -> bool:
        """Whether a vehicle fits at (lane, s) with the spawn gap to everyone."""
        entries = self._entries(ego)
        margin = self.length + self.config.spawn_gap
        return not np.any((entries.lane == lane) & (np.abs(entries.s - s) < margin))

    # --- output ----------------------------------------------------------------------------------

    def poses(self) -> np.ndarray:
        """World poses [x, y, yaw] of all ``capacity`` slots, (capacity, 3); inactive rows are garbage."""
        xy, heading = self.reference.pose_at(self.s, self.d)
        # Heading follows the lateral slide during a lane change.
        to_goal = self.offsets[self.target] - self.d
        lateral_rate = np.where(np.abs(to_goal) > 1e-6,
                                np.sign(to_goal) * (self.lane_width / self.config.mobil.duration), 0.0)
        poses = np.empty((self.capacity, 3))
        poses[:, :2] = xy
        poses[:, 2] = heading + np.arctan2(lateral_rate, np.maximum(self.speed, 1.0))
        return poses

    def _leader_of(self, ego: EgoOnRoad, entries: _Entries) -> tuple[float, float]:
        """(gap m, speed m/s) of the nearest vehicle ahead of the ego in the lanes it
        overlaps; (``NO_LEADER_GAP``, ego speed) if none."""
        key, owner = entries.key, entries.owner
        best = (NO_LEADER_GAP, ego.speed)
        for lane in entries.ego_lanes:
            # the first car after the ego in this lane's run of the sorted entries (the
            # sentinel's infinite key ends every run)
            pos = int(key.searchsorted(lane * _LANE_KEY + ego.s, side="right"))
            while key[pos] < (lane + 1) * _LANE_KEY and owner[pos] < 0:
                pos += 1  # the ego's own entry
            if key[pos] < (lane + 1) * _LANE_KEY:
                gap = float(entries.s[pos] - ego.s - self.length)
                if gap < best[0]:
                    best = (gap, float(entries.speed[pos]))
        return best

    def ego_on_road(self, pose: np.ndarray, speed: float) -> EgoOnRoad:
        """The ego's road coordinates from its pose [x, y, yaw] and forward speed (m/s)."""
        s, d, _ = self.reference.project(np.asarray(pose[:2])[None])
        return EgoOnRoad(float(s[0]), float(d[0]), float(speed), self.half_width)


def _spread(rng, count: int, start: float, end: float, pitch: float, blocked=None) -> np.ndarray:
    """``count`` positions in [start, end] at least ``pitch`` apart, avoiding ``blocked``."""
    if count == 0:
        return np.zeros(0)
    intervals = [(start, end)] if blocked is None else [(start, blocked[0]), (blocked[1], end)]
    intervals = [(a, b) for a, b in intervals if b - a > pitch]
    lengths = np.array([b - a for a, b in intervals])
    capacity = np.floor(lengths / pitch).astype(int)
    if capacity.sum() < count:
        raise ValueError(f"{count} vehicles do not fit {pitch:.1f} m apart in one lane of "
                         f"[{start:.0f}, {end:.0f}] m; lengthen the road or the spawn stretch")
    share = np.minimum(np.round(count * lengths / lengths.sum()).astype(int), capacity)
    while share.sum() < count:
        share[np.argmax(capacity - share)] += 1
    while share.sum() > count:
        share[np.argmax(share)] -= 1
    out = []
    for (a, b), n in zip(intervals, share):
        if n:
            slack = (b - a) - n * pitch
            offsets = np.sort(rng.uniform(0.0, slack, n))
            out.append(a + offsets + pitch * np.arange(n) + 0.5 * pitch)
    return np.concatenate(out) if out else np.zeros(0)
