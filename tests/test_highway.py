"""Seed 002's and seed 004's highway tasks: meta-actions on the physical car, the observation
tables against hand-placed vehicles, every reward term, and traffic density."""

from dataclasses import replace

import numpy as np
import pytest

from mjdrive.tasks import HighwayTask, HighwayTaskConfig, MultilaneConfig, MultilaneTask
from mjdrive.tasks.base import COLLISION, TIME_LIMIT
from mjdrive.tasks.highway import LEADER_KEY, OBSERVATION_KEY, HighwayRewardConfig, highway_reward
from mjdrive.tasks.meta_actions import FASTER, IDLE, LANE_LEFT, LANE_RIGHT, SLOWER
from mjdrive.tasks.multilane import MultilaneRewardConfig, multilane_reward
from mjdrive.tasks.neighbours import KinematicsConfig, RoadState, kinematics_table, nearest_lane, surrounding


def empty_highway(**changes):
    """A highway task whose episodes start with no traffic, with room for 4 cars placed by hand."""
    task = HighwayTask(HighwayTaskConfig(vehicles=(4,), **changes))
    task.config = replace(task.config, vehicles=(0,))
    return task


@pytest.fixture(scope="module")
def empty_road():
    task = empty_highway(start_lane=0)
    yield task
    task.close()


def place(task, cars):
    """Put traffic cars at (lane, metres ahead of the ego, speed m/s) and re-read the state."""
    traffic, ego = task.world.traffic, task.ego
    traffic.active[:] = False
    lanes = np.array([lane for lane, _, _ in cars])
    s = np.array([ego.s[0] + ahead for _, ahead, _ in cars])
    traffic._insert(lanes, s, np.array([v for _, _, v in cars]))
    traffic.speed[: len(cars)] = [v for _, _, v in cars]
    task.measure()


# --- meta-actions on the car ----------------------------------------------------------------------


def test_lane_change_completes_within_three_seconds_without_collision(empty_road):
    task = empty_road
    task.reset(0)
    target = task.offsets[1]
    results = [task.step(LANE_RIGHT)] + [task.step(IDLE) for _ in range(2)]
    assert not any(r.terminated for r in results)
    assert abs(float(task.ego.d[0]) - target) < 0.5          # in the middle lane's centre after 3 s
    assert results[-1].info["lane"] == 1
    yaw = task.world.car.pose(task.world.data)[2]
    road = task.world.network.reference.heading(task.ego.s)[0]
    assert abs(np.degrees(yaw - road)) < 3.0                 # and running straight along it
    results = [task.step(LANE_LEFT)] + [task.step(IDLE) for _ in range(2)]
    assert abs(float(task.ego.d[0]) - task.offsets[0]) < 0.5
    assert not task.driver.act(LANE_LEFT)                    # there is no lane left of lane 0


def test_slower_and_faster_reach_the_target_speeds(empty_road):
    task = empty_road
    task.reset(1)                                            # 25 m/s, aiming for 27
    for _ in range(3):
        task.step(IDLE)
    assert abs(float(task.ego.speed[0]) - 27.0) < 0.5
    task.step(SLOWER)
    for _ in range(2):
        r = task.step(IDLE)
    assert r.info["target_speed"] == 19.0 and abs(r.info["speed"] - 19.0) < 0.5
    assert task.driver.act(FASTER)                           # 19 -> 27 m/s: there is a faster target
    assert task.driver.target_speed == 27.0
    assert not task.driver.act(FASTER)                       # 27 m/s is the top target speed
    assert task.driver.target_speed == 27.0                  # and a refused faster leaves it there


def test_an_empty_road_is_driven_for_the_whole_episode(empty_road):
    task = empty_road
    task.reset(2)
    steps = 0
    while True:
        result = task.step(IDLE)
        steps += 1
        if result.terminated or result.truncated:
            break
    assert result.truncated and result.info["reason"] == TIME_LIMIT and steps == 40
    assert result.info["time"] == pytest.approx(40.0)


# --- the observation tables --------------------------------------------------------------------------


def _road(s, d, speed, lateral=None, offsets=(4.0, 0.0, -4.0)):
    s, d = np.array(s, float), np.array(d, float)
    lateral = np.zeros(len(s)) if lateral is None else np.array(lateral, float)
    return RoadState(s, d, np.array(speed, float), lateral, nearest_lane(d, np.array(offsets)))


def test_kinematics_table_for_vehicles_placed_by_hand():
    offsets = np.array([4.0, 0.0, -4.0])                     # lane 0 is leftmost (d = +4)
    ego = _road([100.0], [0.0], [25.0])                      # middle lane
    others = _road([130.0, 90.0, 400.0, 105.0], [-4.0, 0.0, 0.0, 4.0], [20.0, 27.0, 30.0, 25.0],
                   lateral=[0.0, 0.0, 0.0, -1.0])
    table = kinematics_table(ego, others, offsets, KinematicsConfig(vehicles=5, see_behind=True), length=4.5)
    np.testing.assert_allclose(table[0], [1, 0, 4.0, 25.0, 0.0])                 # ego: 4 m right of lane 0
    np.testing.assert_allclose(table[1], [1, 5.0, -4.0, 0.0, 1.0])               # left lane, 5 m ahead, moving right
    np.testing.assert_allclose(table[2], [1, -10.0, 0.0, 2.0, 0.0])              # same lane, 10 m behind
    np.testing.assert_allclose(table[3], [1, 30.0, 4.0, -5.0, 0.0])              # right lane, 30 m ahead
    np.testing.assert_allclose(table[4], 0.0)                                    # 300 m away: out of range
    ahead_only = kinematics_table(ego, others, offsets, KinematicsConfig(vehicles=5, see_behind=False), 4.5)
    assert ahead_only[2, 1] == 30.0 and ahead_only[3, 0] == 0.0                  # 10 m behind > 2 lengths


def test_the_task_observes_the_cars_it_carries(empty_road):
    task = empty_road
    task.reset(3)
    place(task, [(1, 30.0, 20.0), (0, -6.0, 26.0), (0, -20.0, 26.0), (2, 80.0, 20.0)])
    observation = task.observe()
    table = observation[OBSERVATION_KEY].reshape(5, 5)
    ego_speed = float(task.ego.speed[0])
    np.testing.assert_allclose(table[1], [1, -6.0, 0.0, 26.0 - ego_speed, 0.0], atol=0.05)  # alongside
    np.testing.assert_allclose(table[2], [1, 30.0, 4.0, 20.0 - ego_speed, 0.0], atol=0.05)
    np.testing.assert_allclose(table[3], [1, 50.0, 8.0, 20.0 - ego_speed, 0.0], atol=0.05)  # x clipped to 50 m
    np.testing.assert_allclose(table[4], 0.0)                # 20 m behind is not seen
    gap, speed, leader_speed = observation[LEADER_KEY]
    assert gap == pytest.approx(200.0) and leader_speed == pytest.approx(speed)  # nobody ahead in lane 0
    place(task, [(0, 30.0, 20.0)])
    gap, _, leader_speed = task.observe()[LEADER_KEY]
    assert gap == pytest.approx(30.0 - task.car_length, abs=0.05) and leader_speed == pytest.approx(20.0)


def test_surrounding_six_with_the_missing_lane_rule():
    ego = _road([100.0], [4.0], [20.0])                      # leftmost lane: no lane to the left
    others = _road([120.0, 80.0, 150.0, 95.0], [4.0, 4.0, 0.0, 0.0], [15.0, 22.0, 11.0, 21.0])
    six = surrounding(ego, others, lanes=3, sensing_range=100.0, length=5.0)
    np.testing.assert_allclose(six, [[15.0, 15.0], [15.0, 22.0],       # own lane ahead / behind
                                     [100.0, 0.0], [100.0, 0.0],       # no left lane
                                     [45.0, 11.0], [0.0, 21.0]])       # right lane: ahead; overlapping behind


# --- rewards ------------------------------------------------------------------------------------------


def test_each_highway_reward_term_fires_on_its_condition():
    config = HighwayRewardConfig()
    base, terms = highway_reward(config, False, target_lane=0, lanes=3, forward_speed=10.0, overtook=False)
    assert terms == {"collision": 0.0, "right_lane": 0.0, "high_speed": 0.0, "lane_change": 0.0}
    assert base == pytest.approx(1.0 / 1.4)                 # raw 0 mapped from [-1, 0.4]
    _, terms = highway_reward(config, False, 2, 3, 10.0, False)
    assert terms["right_lane"] == 1.0
    _, terms = highway_reward(config, False, 0, 3, 21.5, False)
    assert terms["high_speed"] == pytest.approx(0.5)
    best, _ = highway_reward(config, False, 2, 3, 30.0, False)
    assert best == pytest.approx(1.0)                       # a step earns at most 1: 40 per 40 s episode
    changed, terms = highway_reward(config, False, 1, 3, 10.0, True)
    assert terms["lane_change"] == 1.0 and changed > base
    crash, terms = highway_reward(config, True, 2, 3, 30.0, False)
    assert terms["collision"] == 1.0 and crash == pytest.approx(0.4 / 1.4)
    raw, _ = highway_reward(replace(config, normalize=False), True, 0, 3, 10.0, False)
    assert raw == -1.0


@pytest.mark.parametrize("row, kwargs", [
    (1, dict(collided=True)),
    (2, dict(speed=0.0)),
    (3, dict(lane_from_right=1, gap_ahead=10.0)),
    (4, dict(lane_from_right=1, gap_right_ahead=12.0, accel=1.0)),
    (5, dict(lane_from_right=1, gap_right_ahead=60.0)),
    (6, dict(lane_from_right=3, gap_ahead=10.0, gap_right_ahead=12.0, accel=-1.0)),
    (7, dict(lane_from_right=3, gap_ahead=10.0, gap_right_ahead=20.0, accel=1.0)),  # only at d5 = d_proximity
    (8, dict(speed=25.0)),
    (9, dict(accel=1.0, speed=15.0)),
    (10, dict(speed=22.22)),
    (11, dict(speed=15.0)),
])
def test_each_row_of_seed_004s_reward_table_fires(row, kwargs):
    state = dict(collided=False, speed=15.0, accel=0.0, lane_from_right=0, lanes=4, gap_ahead=100.0,
                 gap_right_ahead=100.0)
    state.update(kwargs)
    value, fired = multilane_reward(MultilaneRewardConfig(), **state)
    assert fired == row
    expected = {1: -101, 2: -50, 3: -5, 4: 50 - 12.0, 5: -1.5 * 60.0, 6: 0.5, 7: -0.5, 8: -1, 9: 1, 10: 2, 11: 0}
    assert value == pytest.approx(expected[row])


# --- traffic --------------------------------------------------------------------------------------------


def test_more_vehicles_means_more_cars_around_the_ego():
    task = HighwayTask(HighwayTaskConfig(vehicles=(20, 80)))
    near = {20: [], 80: []}
    for seed in range(6):
        for n in (20, 80):
            task.config = replace(task.config, vehicles=(n,))
            task.reset(seed)
            near[n].append(int(np.sum(np.abs(task.others.s - task.ego.s[0]) < 300.0)))
    task.close()
    assert np.mean(near[80]) > 3.0 * np.mean(near[20])


def test_the_ego_can_crash_into_traffic_and_the_episode_ends():
    task = empty_highway(start_lane=1)
    task.reset(0)
    place(task, [(1, 25.0, 5.0)])                          # a slow car ahead; keep 27 m/s
    for _ in range(5):
        result = task.step(FASTER)
        if result.terminated:
            break
    assert result.terminated and result.info["reason"] == COLLISION
    task.close()


def test_multilane_observes_six_neighbours_and_the_lane_from_the_right():
    task = MultilaneTask(MultilaneConfig(initial_vehicles=0, start_lane=3))
    observation = task.reset(0)[task.observation_key]
    names = task.observation_specs[task.observation_key].names
    values = dict(zip(names, observation))
    assert values["lane"] == 0.0                                         # the rightmost of four
    assert values["right_ahead.gap"] == 100.0 and values["right_ahead.speed"] == 0.0  # no lane there
    assert values["speed"] == pytest.approx(22.22, abs=0.1)
    result = task.step(SLOWER)
    assert dict(zip(names, result.observations[task.observation_key]))["accel"] < -1.0
    task.close()


# --- seed 004's collision-avoidance layer and seed 004's exploration --------------------------------------------------


def test_avoidance_layer_slows_only_when_the_leader_is_too_close():
    import torch
    from tensordict import TensorDict

    from agents.rules.avoidance import AvoidanceConfig, AvoidanceLayer

    class Always:
        in_keys, out_keys = [OBSERVATION_KEY], ["action"]

        def __call__(self, td):
            td.set("action", torch.full((td.batch_size[0],), FASTER))
            return td

    layer = AvoidanceLayer(Always(), AvoidanceConfig(enabled=True, min_gap=5.0, time_headway=1.0, ttc=4.0))
    leader = torch.tensor([[100.0, 27.0, 20.0],    # TTC 14 s, gap beyond 5 + 27 m: drive on
                           [20.0, 27.0, 20.0],     # gap under 32 m: slow
                           [60.0, 27.0, 10.0],     # TTC 3.5 s: slow
                           [200.0, 27.0, 27.0]])   # nobody ahead
    td = layer(TensorDict({LEADER_KEY: leader, OBSERVATION_KEY: torch.zeros(4, 25)}, [4]))
    assert td.get("action").tolist() == [FASTER, SLOWER, SLOWER, FASTER]
    assert td.get("avoidance_intervened").tolist() == [False, True, True, False]
    assert (layer.interventions, layer.decisions) == (2, 4)


def test_avoidance_layer_keeps_a_full_throttle_policy_off_a_slow_car():
    import torch
    from tensordict import TensorDict

    from agents.rules.avoidance import AvoidanceConfig, AvoidanceLayer

    task = empty_highway(start_lane=1)
    task.reset(0)
    place(task, [(1, 60.0, 12.0)])
    layer = AvoidanceLayer(lambda td: td.set("action", torch.tensor([FASTER])), AvoidanceConfig(enabled=True))
    observations = task.observe()
    for _ in range(12):
        td = TensorDict({k: torch.from_numpy(v)[None] for k, v in observations.items()}, [1])
        result = task.step(int(layer(td).get("action")[0]))
        observations = result.observations
        assert not result.terminated
    assert layer.interventions > 0 and task.leader()[0] > 2.0
    task.close()


def test_seed_004_exploration_decays_by_its_rate_each_frame():
    from torchrl.data import Categorical

    from agents.learner.dqn import make_exploration
    from agents.registry import train_config

    dqn = train_config("multilane").dqn
    exploration = make_exploration(Categorical(5), dqn)
    exploration.step(1000)
    assert float(exploration.eps) == pytest.approx(0.9 * 0.9992 ** 1000, rel=1e-4)
