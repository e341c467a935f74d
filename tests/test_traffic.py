"""Traffic invariants over simulated minutes: no overlaps, safe following, MOBIL,
signals, pedestrians only on crosswalks, determinism."""

import numpy as np
import pytest

import mjdrive  # noqa: F401
from mjdrive.roads import HighwayConfig, make_highway, make_town
from mjdrive.traffic import (EgoOnRoad, HighwayTraffic, HighwayTrafficConfig, IDMConfig, MOBILConfig,
                             PedestrianConfig, PoissonConfig, TownTraffic, TownTrafficConfig, idm_acceleration)
from mjdrive.traffic.pedestrians import CROSSING

FOOTPRINT = np.array([[2.3, 0.9], [2.3, -0.9], [-2.2, -0.9], [-2.2, 0.9]])
DT = 0.05


def overlapping(poses: np.ndarray, shrink: float = 0.05) -> int:
    """Pairs of car footprints (oriented rectangles at poses (K, 3)) that intersect (separating axes)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    corners = poses[:, None, :2] + np.einsum("cj,kij->kci", FOOTPRINT * (1 - shrink),
                                             np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], 1))
    count = 0
    for i in range(len(poses)):
        near = np.flatnonzero(np.hypot(*(poses[:, :2] - poses[i, :2]).T) < 6.0)
        for j in near[near > i]:
            axes = np.array([[c[i], s[i]], [-s[i], c[i]], [c[j], s[j]], [-s[j], c[j]]])
            a, b = corners[i] @ axes.T, corners[j] @ axes.T
            if np.all((a.max(0) > b.min(0)) & (b.max(0) > a.min(0))):
                count += 1
    return count


def test_idm_follower_keeps_its_minimum_gap_behind_a_braking_leader():
    config = IDMConfig()
    leader_s, leader_v = 60.0, 25.0
    s, v = 0.0, 25.0
    gaps = []
    for _ in range(int(40 / DT)):
        leader_v = max(leader_v - 4.0 * DT, 0.0)  # hard braking to a stop
        leader_s += leader_v * DT
        gap = leader_s - s - 4.5
        a = idm_acceleration(np.array([v]), np.array([25.0]), np.array([gap]), np.array([leader_v]), config)[0]
        v = max(v + a * DT, 0.0)
        s += v * DT
        gaps.append(leader_s - s - 4.5)
    assert min(gaps) >= config.min_gap * 0.95
    assert v < 0.1  # it came to rest behind the leader


@pytest.fixture
def highway():
    network = make_highway(HighwayConfig(length=4000.0, curve_angle=0.2))
    return network


def test_highway_traffic_never_overlaps_over_minutes(highway):
    traffic = HighwayTraffic(highway, HighwayTrafficConfig(vehicles=80), 80, FOOTPRINT)
    ego = EgoOnRoad(s=200.0, d=0.0, speed=22.0)
    traffic.spawn(ego, seed=3)
    changes, worst = 0, 0
    for _ in range(int(150 / DT)):  # 2.5 simulated minutes
        ego.s += ego.speed * DT
        before = traffic.target.copy()
        traffic.step(DT, ego)
        changes += int((traffic.target != before).sum())
        a = np.flatnonzero(traffic.active)
        same = np.abs(traffic.d[a, None] - traffic.d[None, a]) < 2 * traffic.half_width
        close = np.abs(traffic.s[a, None] - traffic.s[None, a]) < traffic.front + traffic.rear
        np.fill_diagonal(same, False)
        worst = max(worst, int((same & close).sum()))
    assert worst == 0
    assert changes > 20  # MOBIL is at work in 80-car traffic


def mobil_scene(highway, neighbour: bool):
    """A car stuck behind a slow leader in the right lane; the lane to its left free or blocked."""
    config = HighwayTrafficConfig(vehicles=0)
    traffic = HighwayTraffic(highway, config, 3, FOOTPRINT)
    traffic.spawn(EgoOnRoad(s=3000.0, d=4.0, speed=0.0), seed=0)
    traffic._insert(np.array([2]), np.array([100.0]), np.array([28.0]))  # our car
    traffic._insert(np.array([2]), np.array([130.0]), np.array([12.0]))  # slow leader
    traffic.speed[:2] = [25.0, 12.0]
    if neighbour:
        traffic._insert(np.array([1]), np.array([100.0]), np.array([12.0]))  # alongside, left
        traffic.speed[2] = 12.0
    return traffic


def test_mobil_overtakes_a_slow_leader_when_the_left_lane_is_free(highway):
    traffic = mobil_scene(highway, neighbour=False)
    for _ in range(int(4 / DT)):
        traffic.step(DT)
    assert traffic.target[0] == 1  # moves left to pass
    assert traffic.target[1] == 2  # the slow car keeps right


def test_mobil_stays_when_the_target_lane_is_occupied(highway):
    traffic = mobil_scene(highway, neighbour=True)
    for _ in range(int(2 / DT)):
        traffic.step(DT)
        traffic.s[2] = traffic.s[0]  # the neighbour stays alongside
        traffic.speed[2] = traffic.speed[0]
        assert traffic.target[0] == 2


def test_poisson_mode_inserts_slow_ahead_and_fast_behind_and_removes_far(highway):
    config = HighwayTrafficConfig(vehicles=0, poisson=PoissonConfig(slow_rate=0.5, fast_rate=0.2))
    traffic = HighwayTraffic(highway, config, 40, FOOTPRINT)
    ego = EgoOnRoad(s=500.0, d=0.0, speed=18.0)
    traffic.spawn(ego, seed=5)
    seen = set()
    for _ in range(int(120 / DT)):
        ego.s += ego.speed * DT
        traffic.step(DT, ego)
        a = np.flatnonzero(traffic.active)
        assert np.all(np.abs(traffic.s[a] - ego.s) <= config.poisson.remove_beyond + 30.0)
        seen |= {round(float(v), 2) for v in traffic.desired[a]}
    assert {11.1, 22.22} <= seen


def town_traffic(seed=0, pedestrians=0, vehicles=25):
    town = make_town()
    config = TownTrafficConfig(vehicles=vehicles, pedestrians=PedestrianConfig(count=pedestrians))
    traffic = TownTraffic(town, config, vehicles, FOOTPRINT)
    far = np.array([-100.0, -100.0, 0.0])  # the ego out of the way
    traffic.reset(far, 0.0, seed)
    return town, traffic, far


def test_town_cars_never_overlap_and_stop_at_red():
    town, traffic, ego = town_traffic(seed=1)

    def to_stop_line():
        lane = traffic.lane
        return traffic.lane_length[lane] - traffic.stop_back[lane] - traffic.s - traffic.front

    crossed_on_red, crossed = 0, 0
    for step in range(int(180 / DT)):  # 3 simulated minutes
        lane_before, before = traffic.lane.copy(), to_stop_line()
        # could still stop at the tyres' limit: only those must not run a red light
        could_stop = before > traffic.speed ** 2 / (2.0 * traffic.config.idm.max_decel)
        traffic.advance(DT, ego, 0.0)
        poses = traffic.poses()[traffic.active]
        assert overlapping(poses) == 0, f"overlap at t = {traffic.time:.1f} s"
        signalled = traffic.lane_approach[lane_before] >= 0
        after = np.where(traffic.lane == lane_before, to_stop_line(), -1.0)
        over = np.flatnonzero(traffic.active & signalled & (before > 0) & (after <= 0))
        lights = traffic.signals.lights(traffic.time - DT)
        crossed += len(over)
        on_red = lights[traffic.lane_approach[lane_before[over]]] == 0
        crossed_on_red += int(np.sum(on_red & could_stop[over]))
    assert crossed > 20 and crossed_on_red == 0
    assert traffic.speed[traffic.active].mean() > 0.5  # and traffic flows


def test_pedestrians_cross_only_at_crosswalks_during_the_walk_phase():
    town, traffic, ego = town_traffic(seed=2, pedestrians=40, vehicles=5)
    walks = [a.crosswalk for j in town.junctions for a in j.approaches]
    crossings = 0
    previous = traffic.pedestrians.mode.copy()
    for _ in range(int(150 / DT)):
        traffic.advance(DT, ego, 0.0)
        walkers = traffic.pedestrians
        xy = walkers.poses()[:, :2]
        on_road = town.layout.on_road(xy)
        in_walk = np.zeros(len(xy), dtype=bool)
        for walk in walks:
            in_walk |= walk.contains(xy)
        assert not np.any(on_road & ~in_walk)
        crossing = walkers.mode == CROSSING
        started = np.flatnonzero(crossing & (previous != CROSSING))
        walking = traffic.signals.walking(traffic.time)
        for i in started:  # a crossing starts only in the junction's walk phase, when cars have red
            assert walking[walkers.crossings[walkers.crossing[i]].junction]
        crossings += len(started)
        previous = walkers.mode.copy()
    assert crossings > 0
    speeds = traffic.pedestrians.speed
    assert speeds.min() >= 1.0 and speeds.max() <= 1.5


@pytest.mark.parametrize("make", ["highway", "town"])
def test_same_seed_same_trajectories(make, highway):
    def run(seed):
        """The active cars' final poses, and how far (m) each car active throughout moved."""
        if make == "highway":
            traffic = HighwayTraffic(highway, HighwayTrafficConfig(vehicles=40), 40, FOOTPRINT)
            ego = EgoOnRoad(s=200.0, d=0.0, speed=20.0)
            traffic.spawn(ego, seed=seed)
        else:
            _, traffic, ego = town_traffic(seed=seed, pedestrians=10)
        start, started = traffic.poses().copy(), traffic.active.copy()
        for _ in range(400):  # 20 s
            if make == "highway":
                ego.s += 1.0
                traffic.step(DT, ego)
            else:
                traffic.advance(DT, ego, 0.0)
        throughout = started & traffic.active
        moved = np.hypot(*(traffic.poses()[throughout, :2] - start[throughout, :2]).T)
        return traffic.poses()[traffic.active], moved

    first, moved = run(7)
    np.testing.assert_array_equal(first, run(7)[0])
    # Two frozen runs would also be equal: the cars must have driven. Highway cars want 20-30 m/s:
    # 200 m in 20 s is half the slowest; town cars also wait at red lights (measured ~60 m).
    assert moved.size > 0 and np.median(moved) > (200.0 if make == "highway" else 20.0)  # m
    assert not np.array_equal(first, run(8)[0])


def test_world_traffic_moves_kinematic_cars_and_the_ego_can_hit_them():
    from mjdrive.semantics import SemanticClass
    from mjdrive.vehicle import Controls
    from mjdrive.world import World

    network = make_highway(HighwayConfig(length=2000.0))
    # No lane changes (no gain reaches the threshold): the cars ahead in the ego's lane stay in it, so
    # the hit does not hang on a glancing contact with a car pulling out (one that MuJoCo 4.1 registered
    # and 4.2 missed by millimetres).
    no_lane_changes = MOBILConfig(threshold=1e9)
    world = World(network, traffic=HighwayTrafficConfig(vehicles=30, mobil=no_lane_changes))
    world.reset(route=1, s=100.0, speed=25.0, seed=4)
    traffic = world.traffic
    start = traffic.poses()[traffic.active].copy()
    hit = []
    # 15 s at full throttle, no braking: the ego (up to 40 m/s) runs into the car ahead (<= 30 m/s).
    for _ in range(300):
        world.step(Controls(throttle=1.0))
        hit.append(world.contacts.strongest_class)
    moved = np.hypot(*(traffic.poses()[traffic.active][:, :2] - start[:, :2]).T)
    assert np.median(moved) > 50.0  # traffic drove on
    rows = world.road_users.car_rows[traffic.active]
    np.testing.assert_allclose(world.data.mocap_pos[rows, :2], traffic.poses()[traffic.active][:, :2])
    assert SemanticClass.VEHICLE in hit


def test_cars_spawned_behind_a_stopped_ego_stop_behind_it(highway):
    for seed in range(10):
        traffic = HighwayTraffic(highway, HighwayTrafficConfig(vehicles=60), 60, FOOTPRINT)
        ego = EgoOnRoad(s=300.0, d=0.0, speed=0.0)
        traffic.spawn(ego, seed=seed)
        for _ in range(int(10 / DT)):
            traffic.step(DT, ego)
            a = np.flatnonzero(traffic.active & (np.abs(traffic.d - ego.d) < 2 * traffic.half_width))
            assert not np.any(np.abs(traffic.s[a] - ego.s) < traffic.length), f"seed {seed}: a car ran into the ego"


def test_a_reset_replays_the_same_traffic(highway):
    traffic = HighwayTraffic(highway, HighwayTrafficConfig(vehicles=40), 40, FOOTPRINT)

    def run():
        ego = EgoOnRoad(s=200.0, d=0.0, speed=20.0)
        traffic.spawn(ego, seed=11)
        start, started = traffic.poses().copy(), traffic.active.copy()
        for _ in range(int(13 / DT)):  # not a whole number of decision periods
            ego.s += 1.0
            traffic.step(DT, ego)
        throughout = started & traffic.active
        moved = np.hypot(*(traffic.poses()[throughout, :2] - start[throughout, :2]).T)
        return traffic.poses()[traffic.active].copy(), moved

    first, moved = run()
    np.testing.assert_array_equal(first, run()[0])
    # and not because nothing moved: cars wanting 20-30 m/s cover over 130 m (10 m/s) in 13 s
    assert moved.size > 0 and np.median(moved) > 130.0  # m


def test_slow_walkers_cross_too():
    _, traffic, ego = town_traffic(seed=3, pedestrians=20, vehicles=0)
    traffic.pedestrians.config = PedestrianConfig(count=20, speed=(1.0, 1.0))
    traffic.pedestrians.reset(3)
    started = 0
    for _ in range(int(150 / DT)):
        before = traffic.pedestrians.mode.copy()
        traffic.advance(DT, ego, 0.0)
        started += int(np.sum((traffic.pedestrians.mode == CROSSING) & (before != CROSSING)))
    assert started > 0


def test_integer_settings_must_be_integers():
    with pytest.raises(ValueError, match=r"HighwayConfig.num_lanes must be an integer in \[1, 8\]"):
        make_highway(HighwayConfig(num_lanes=2.5))
    with pytest.raises(ValueError, match=r"TownConfig.sidewalk_width must be in"):
        from mjdrive.roads import TownConfig
        make_town(TownConfig(corner_radius=1.0))
