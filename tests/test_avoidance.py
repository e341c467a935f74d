"""Seed 004's collision-avoidance layer at lane changes: the gap rule on hand-made observations,
and on the multilane task with a car placed beside the ego."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from agents.rules.avoidance import (
    AvoidanceConfig,
    AvoidanceLayer,
    follower_braking,
    split_lane_gaps,
    unsafe_lanes,
)
from mjdrive.tasks import MultilaneConfig, MultilaneTask
from mjdrive.tasks.highway import LEADER_KEY
from mjdrive.tasks.meta_actions import IDLE, LANE_LEFT, LANE_RIGHT, SLOWER
from mjdrive.tasks.multilane import LANE_GAPS_KEY, OBSERVATION_KEY
from mjdrive.traffic import PoissonConfig
from mjdrive.traffic.idm import IDMConfig, idm_acceleration_one

EMPTY = (1.0, 100.0, 20.0, 100.0, 20.0)  # a lane with nobody within the 100 m range (ego at 20 m/s)
NO_LANE = (0.0, 100.0, 20.0, 100.0, 20.0)


def lane_gaps(left=EMPTY, target=EMPTY, right=EMPTY, offset=0.0) -> list[float]:
    return [*left, *target, *right, offset]


class Always:
    """A policy that always asks for ``action``."""

    in_keys, out_keys = [OBSERVATION_KEY], ["action"]

    def __init__(self, action: int):
        self.action = action

    def __call__(self, td):
        td.set("action", torch.full((td.batch_size[0],), self.action))
        return td


def test_follower_braking_is_the_traffics_idm():
    gaps, follower, ego = torch.tensor([10.0, 15.0, 60.0]), torch.tensor([25.0, 22.0, 22.0]), torch.tensor([20.0, 22.0, 22.0])
    expected = [idm_acceleration_one(v, v, g, e, IDMConfig()) for g, v, e in zip(gaps.tolist(), follower.tolist(),
                                                                                ego.tolist())]
    assert follower_braking(gaps, follower, ego).tolist() == pytest.approx(expected, rel=1e-6)
    assert expected[0] == -9.0 and -4.0 < expected[1] < -3.0 and expected[2] > -1.0


def test_the_gap_rule_on_hand_made_lanes():
    config = AvoidanceConfig(enabled=True)  # b_safe 4 m/s^2; ahead 5 m + 1 s x v, TTC 4 s
    observations = torch.tensor([
        lane_gaps(left=(1.0, 0.0, 20.0, 100.0, 20.0)),          # a car level with the ego: gap 0 ahead
        lane_gaps(left=(1.0, 100.0, 20.0, 10.0, 25.0)),          # follower 10 m behind, 5 m/s faster: brakes 9
        lane_gaps(left=(1.0, 100.0, 20.0, 40.0, 20.0)),          # follower 40 m behind at our speed: brakes ~0.4
        lane_gaps(left=(1.0, 20.0, 20.0, 100.0, 20.0)),          # leader 20 m ahead: under 5 + 20 m
        lane_gaps(left=(1.0, 60.0, 5.0, 100.0, 20.0)),           # leader 60 m ahead at 5 m/s: TTC 4 s, not under
        lane_gaps(left=NO_LANE, right=(1.0, 0.0, 20.0, 0.0, 20.0)),  # no lane left (not unsafe); right blocked
    ])
    table, offset = split_lane_gaps(observations)
    assert table.shape == (6, 3, 5) and offset.shape == (6,)
    unsafe = unsafe_lanes(table, torch.full((6,), 20.0), config)
    assert unsafe[:, 0].tolist() == [True, True, False, True, False, False]
    assert unsafe[:, 2].tolist() == [False] * 5 + [True]
    assert not unsafe[:, 1].any()  # the target lanes are all empty
    closer, _ = split_lane_gaps(torch.tensor([lane_gaps(left=(1.0, 58.0, 5.0, 100.0, 20.0))]))  # TTC 3.9 s
    assert unsafe_lanes(closer, torch.tensor([20.0]), config)[0, 0]


def test_the_layer_keeps_the_lane_slows_or_steers_back_by_kind():
    layer = AvoidanceLayer(Always(LANE_LEFT), AvoidanceConfig(enabled=True))
    beside = (1.0, 0.0, 20.0, 100.0, 20.0)
    leader = torch.tensor([[100.0, 20.0, 20.0],   # free ahead
                           [100.0, 20.0, 20.0],
                           [10.0, 20.0, 20.0],    # too close ahead: slower, whatever else holds
                           [100.0, 20.0, 20.0],
                           [100.0, 20.0, 20.0]])
    lanes = torch.tensor([lane_gaps(),                                  # left lane free: let through
                          lane_gaps(left=beside),                       # a car beside: idle
                          lane_gaps(left=beside),
                          lane_gaps(left=NO_LANE),                      # no lane: the task ignores it
                          lane_gaps(target=beside, offset=-0.5)])       # changing left from the right lane,
    td = layer(TensorDict({LEADER_KEY: leader, LANE_GAPS_KEY: lanes,    # the target became unsafe: back right
                           OBSERVATION_KEY: torch.zeros(5, 15)}, [5]))
    assert td.get("action").tolist() == [LANE_LEFT, IDLE, SLOWER, LANE_LEFT, LANE_RIGHT]
    assert td.get("avoidance_intervened").tolist() == [False, True, True, False, True]
    assert (layer.slowed, layer.kept_lane, layer.interventions, layer.decisions) == (1, 2, 3, 5)
    # without the lane gaps (seed 002's task) only the rule ahead acts; disabled, nothing does
    plain = AvoidanceLayer(Always(LANE_LEFT), AvoidanceConfig(enabled=True))
    td = plain(TensorDict({LEADER_KEY: leader, OBSERVATION_KEY: torch.zeros(5, 15)}, [5]))
    assert td.get("action").tolist() == [LANE_LEFT, LANE_LEFT, SLOWER, LANE_LEFT, LANE_LEFT]
    off = AvoidanceLayer(Always(LANE_RIGHT), AvoidanceConfig(enabled=False))
    td = off(TensorDict({LEADER_KEY: leader, LANE_GAPS_KEY: lanes, OBSERVATION_KEY: torch.zeros(5, 15)}, [5]))
    assert td.get("action").tolist() == [LANE_RIGHT] * 5 and not td.get("avoidance_intervened").any()


# --- on the multilane task -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def empty_multilane():
    """Seed 004's task with no traffic (none at the start, none inserted), the ego in lane 1 of 4."""
    task = MultilaneTask(MultilaneConfig(initial_vehicles=0, start_lane=1,
                                         poisson=PoissonConfig(slow_rate=0.0, fast_rate=0.0)))
    yield task
    task.close()


def place(task, cars):
    """Put traffic cars at (lane, metres ahead of the ego, speed m/s) and re-read the state."""
    traffic, ego = task.world.traffic, task.ego
    traffic.active[:] = False
    if cars:
        lanes = np.array([lane for lane, _, _ in cars])
        s = np.array([ego.s[0] + ahead for _, ahead, _ in cars])
        traffic._insert(lanes, s, np.array([v for _, _, v in cars]))
        traffic.speed[: len(cars)] = [v for _, _, v in cars]
    task.measure()


def decide(task, layer):
    observations = task.observe()
    td = TensorDict({k: torch.from_numpy(v)[None] for k, v in observations.items()}, [1])
    return int(layer(td).get("action")[0])


def test_the_task_gives_the_lane_gaps_beside_its_policy_observation(empty_multilane):
    task = empty_multilane
    task.reset(0)
    place(task, [(0, 0.0, 22.22), (2, -30.0, 25.0)])
    observations = task.observe()
    assert set(observations) == {OBSERVATION_KEY, LEADER_KEY, LANE_GAPS_KEY}
    assert observations[OBSERVATION_KEY].shape == (15,)  # the policy's own input, unchanged
    names = task.observation_specs[LANE_GAPS_KEY].names
    gaps = dict(zip(names, observations[LANE_GAPS_KEY].tolist()))
    assert gaps["left.exists"] == gaps["right.exists"] == gaps["target.exists"] == 1.0
    assert gaps["left.ahead.gap"] == 0.0 and gaps["left.ahead.speed"] == pytest.approx(22.22, abs=0.01)
    assert gaps["right.behind.gap"] == pytest.approx(30.0 - task.car_length, abs=0.1)
    assert gaps["right.behind.speed"] == pytest.approx(25.0)
    assert gaps["target.ahead.gap"] == gaps["target.behind.gap"] == 100.0  # nobody: the sensing range
    assert abs(gaps["offset"]) < 0.05


def test_the_layer_refuses_a_change_into_a_car_beside_the_ego(empty_multilane):
    task = empty_multilane
    task.reset(0)
    place(task, [(0, 0.0, 22.22)])  # level with the ego, in the lane to its left
    layer = AvoidanceLayer(Always(LANE_LEFT), AvoidanceConfig(enabled=True))
    action = decide(task, layer)
    assert action != LANE_LEFT and action == IDLE
    assert (layer.kept_lane, layer.slowed) == (1, 0)
    result = task.step(action)
    assert not result.terminated and task.driver.target_lane == 1 and int(task.ego.lane[0]) == 1


def test_the_layer_lets_the_same_change_through_into_an_empty_lane(empty_multilane):
    task = empty_multilane
    task.reset(0)
    place(task, [])
    layer = AvoidanceLayer(Always(LANE_LEFT), AvoidanceConfig(enabled=True))
    action = decide(task, layer)
    assert action == LANE_LEFT and layer.interventions == 0
    task.step(action)
    assert task.driver.target_lane == 0
    assert float(task.lane_gaps()[-1]) < -0.1  # under way from the right of the target lane's centre
