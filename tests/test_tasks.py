"""Tasks: Table I controls, the braking and driving rewards, terminations, config overrides."""

import numpy as np
import pytest

import mjdrive  # noqa: F401
from mjdrive.configs import override, parse_overrides
from mjdrive.tasks import (
    ActionConfig,
    BrakingConfig,
    BrakingTask,
    DrivingConfig,
    DrivingTask,
    task_config,
)
from mjdrive.tasks.actions import TABLE_I, table_controls
from mjdrive.tasks.base import COLLISION, COMPLETED, OFF_ROAD, STOPPED, TIME_LIMIT


@pytest.fixture(scope="module")
def braking():
    task = BrakingTask(BrakingConfig(ground_truth=True))
    yield task
    task.close()


@pytest.fixture(scope="module")
def driving():
    task = DrivingTask(DrivingConfig(traffic=0, random_start=False))
    yield task
    task.close()


def test_table_i_controls_follow_the_paper_and_the_limiter_cuts_throttle():
    config = ActionConfig()
    brake = table_controls(0, 3.0, config)
    assert (brake.throttle, brake.brake, brake.steer) == (0.0, 1.0, 0.0)
    assert table_controls(1, 0.0, config).throttle == TABLE_I[1][2] == 0.5
    assert table_controls(2, 0.0, config).steer == -config.turn_steer  # turn left is negative (CARLA)
    assert table_controls(5, 0.0, config).steer == 0.1
    assert table_controls(1, config.speed_limit + 0.1, config).throttle == 0.0
    with pytest.raises(ValueError, match=r"Table I index in \[0, 5\]"):
        table_controls(6, 0.0, config)


def brake_rule(observation):
    """A scripted driver: brake when the gap is within stopping reach plus 4 m."""
    d_obs, v, _ = observation
    return 0 if d_obs < v * v / 12.0 + 4.0 else 1


def run(task, seed, policy, steps=2000):
    observation = task.reset(seed)["braking_observation"]
    total, speeds = 0.0, []
    for _ in range(steps):
        result = task.step(policy(observation))
        observation = result.observations["braking_observation"]
        total += result.reward
        speeds.append(result.info["speed"])
        if result.terminated or result.truncated:
            return result, total, speeds
    raise AssertionError("episode did not end")


def test_braking_stop_near_the_car_earns_eq4_reward(braking):
    result, total, _ = run(braking, 3, brake_rule)
    assert result.info["reason"] == STOPPED and result.terminated and not result.truncated
    assert total == pytest.approx(200.0)  # standing within near_distance, never stalled far
    assert 0.0 < result.info["gap_true"] < braking.config.near_distance


def test_braking_drive_into_the_car_is_a_collision(braking):
    result, _, _ = run(braking, 4, lambda obs: 1)
    assert result.info["reason"] == COLLISION and result.terminated
    assert result.reward_terms["collision"] == -400.0


def test_braking_car_slows_under_brake_and_stalling_far_is_penalised(braking):
    result, _, speeds = run(braking, 5, lambda obs: 0)
    moving = np.flatnonzero(np.array(speeds) > 0.05)
    assert len(moving) >= 1 and np.all(np.diff(speeds[:moving[-1] + 2]) < 0)  # falls every step until it stands
    assert result.info["reason"] == TIME_LIMIT and result.truncated and not result.terminated
    assert result.reward_terms["stall"] == -20.0 * 4  # -20 per control period, the action held for four


@pytest.mark.render
def test_braking_d_obs_from_the_camera_agrees_with_the_poses():
    task = BrakingTask(BrakingConfig())  # d_obs from the rendered depth and segmentation
    errors = []
    for seed in range(3):
        task.reset(seed)
        for _ in range(5):
            result = task.step(1)
            if result.terminated or result.truncated:
                break
            if result.info["gap_true"] < task.config.perception.max_range:
                d_obs = result.observations["braking_observation"][0]
                errors.append(d_obs - result.info["gap_true"])
    task.close()
    assert len(errors) >= 10
    assert np.max(np.abs(errors)) < 1.0  # docs/perception.md: p95 error 0.56 m on the highway


def test_driving_guide_completes_every_route_in_its_lane(driving):
    for route in range(3):
        driving.reset(0, route=route)
        d = []
        for _ in range(3000):
            result = driving.step(driving.guide_action())
            d.append(abs(result.info["d"]))
            assert result.reward_terms["guide"] == 1.0  # pi_sub agrees with itself
            if result.terminated or result.truncated:
                break
        assert result.info["reason"] == COMPLETED
        assert np.mean(d) < 0.15 and np.max(d) < 1.0


def test_driving_steering_away_costs_reward_and_ends_the_episode(driving):
    driving.reset(0, route=0)
    lane_penalties = 0
    for _ in range(400):
        result = driving.step(1)  # "turn left" (action 1 of the five) for ever
        lane_penalties += result.reward_terms["lane"] < 0
        if result.terminated:
            break
    assert result.info["reason"] in (OFF_ROAD, COLLISION)  # onto the sidewalk, or into what stands there
    assert result.reward_terms["guide"] < 1.0
    assert lane_penalties >= 1


def test_bad_actions_and_configs_are_named():
    with pytest.raises(ValueError, match="BrakingConfig.start_gap"):
        BrakingConfig(start_gap=(10.0, 500.0)).validate()
    with pytest.raises(ValueError, match="routes"):
        DrivingConfig(routes=(4,)).validate()
    with pytest.raises(ValueError, match="unknown config key 'nearr_distance'.*near_distance"):
        override(BrakingConfig(), {"nearr_distance": "3"})
    with pytest.raises(ValueError, match="'actions.speed_limit' must be a float"):
        override(DrivingConfig(), {"actions.speed_limit": "fast"})
    config = override(DrivingConfig(), parse_overrides(["traffic=3", "actions.speed_limit=5.5", "routes=[0,2]"]))
    assert (config.traffic, config.actions.speed_limit, config.routes) == (3, 5.5, (0, 2))


def test_one_value_where_a_tuple_is_expected_is_a_tuple_of_one():
    highway = task_config("highway")
    for written, expected in [("10", (10,)), ("(10,)", (10,)), ("[10]", (10,)), ("10, 20", (10, 20)),
                              ("(20, 40)", (20, 40)), ("[20, 40,]", (20, 40)), (10, (10,)), ([10, 20], (10, 20))]:
        assert override(highway, {"vehicles": written}).vehicles == expected, written
    with pytest.raises(ValueError, match="'vehicles' must be a tuple, got 'ten'"):
        override(highway, {"vehicles": "ten"})


def test_a_field_the_task_would_overwrite_is_refused_naming_the_field_that_wins():
    pixels = task_config("pixels")
    with pytest.raises(ValueError, match=r"sensors.camera_width \(96\) is set by PixelConfig.image_size"):
        override(pixels, {"sensors.camera_width": "96"})
    both = override(pixels, {"image_size": "96", "sensors.camera_width": "96", "sensors.camera_height": "96"})
    assert both.image_size == both.sensors.camera_width == 96
    assert override(pixels, {"image_size": "64"}).image_size == 64  # the sensor size follows it


def test_driving_rejects_out_of_range_actions(driving):
    driving.reset(0, route=0)
    with pytest.raises(ValueError, match=r"driving action must be an integer in \[0, 4\]"):
        driving.step(5)
