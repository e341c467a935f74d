"""The continuous action mode of the driving and pixel tasks: CARLA's (throttle, steer, brake) as the
action, in the task, in the torchrl env and refused where it does not apply."""

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

import mjdrive  # noqa: F401
from agents.registry import train_config
from mjdrive.envs import make_env
from mjdrive.tasks import DrivingConfig, PixelConfig, SupervisorConfig, make_task

QUIET = {"traffic": 0, "random_start": False}  # from rest at the route's start, alone


def drive(task, action, decisions: int) -> list:
    return [task.step(action) for _ in range(decisions)]


def test_continuous_controls_reach_the_car_as_given():
    """Full throttle runs past the discrete actions' speed limiter, full brake slows the car, and a
    negative steer turns it left (yaw rate > 0), as CARLA's sign has it."""
    continuous = make_task("driving", DrivingConfig(action_mode="continuous", **QUIET))
    discrete = make_task("driving", DrivingConfig(**QUIET))
    continuous.reset(0, route=0)
    discrete.reset(0, route=0)
    seconds = 4.0
    decisions = round(seconds / continuous.world.control_period)
    drive(continuous, (1.0, 0.0, 0.0), decisions)
    drive(discrete, 0, decisions)  # "fully forward": throttle 0.5 under the 6 m/s limiter
    fast = continuous.world.car.speed(continuous.world.data)
    assert discrete.world.car.speed(discrete.world.data) < discrete.config.actions.speed_limit + 0.1
    assert fast > discrete.config.actions.speed_limit + 2.0

    drive(continuous, np.array([0.0, 0.0, 1.0], np.float32), 10)
    assert continuous.world.car.speed(continuous.world.data) < fast - 2.0  # 0.5 s of full brake

    yaw_rates = {}
    for steer in (-0.5, 0.5):
        continuous.reset(0, route=0)
        drive(continuous, (0.3, 0.0, 0.0), 20)
        drive(continuous, (0.3, steer, 0.0), 10)
        yaw_rates[steer] = continuous.world.car.yaw_rate(continuous.world.data)
    assert yaw_rates[-0.5] > 0.05 and yaw_rates[0.5] < -0.05


def test_a_bad_continuous_action_names_the_control_and_its_range():
    task = make_task("driving", DrivingConfig(action_mode="continuous", **QUIET))
    task.reset(0, route=0)
    with pytest.raises(ValueError, match=r"driving action throttle must be in \[0, 1\], got 1.5"):
        task.step((1.5, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"driving action steer must be in \[-1, 1\]"):
        task.step((0.0, float("nan"), 0.0))
    for wrong in (2, np.zeros((1, 3)), ["1", "0", "0"]):  # a number, a batch of one, strings
        with pytest.raises(ValueError, match=r"\(throttle, steer, brake\), three numbers"):
            task.step(wrong)
    with pytest.raises(ValueError, match="action_mode must be one of"):
        DrivingConfig(action_mode="analog").validate()


def test_the_torchrl_env_takes_bounded_controls():
    env = make_env("driving", DrivingConfig(action_mode="continuous", **QUIET), num_worlds=2, seed=0)
    assert env.action_spec.shape == (2, 3) and env.action_spec.dtype == torch.float32
    assert env.action_spec.space.low[0].tolist() == [0.0, -1.0, 0.0]
    assert env.action_spec.space.high[0].tolist() == [1.0, 1.0, 1.0]
    check_env_specs(env)  # random controls within the bounds step the worlds
    env.close()


def test_the_supervisor_and_dqn_training_refuse_the_continuous_mode():
    with pytest.raises(ValueError, match="SupervisorConfig.action_mode must be 'discrete'"):
        SupervisorConfig(action_mode="continuous").validate()
    with pytest.raises(ValueError, match="task.action_mode must be 'discrete' to train here"):
        train_config("driving", {"task.action_mode": "continuous"}).validate()


@pytest.mark.render
def test_the_pixel_task_in_continuous_mode_leaves_the_speed_to_the_policy():
    """No PID underneath: held brake keeps the car standing, where the discrete mode's PID drives off."""
    config = {"random_start": False, "traffic": 0, "image_size": 32}
    held = make_task("pixels", PixelConfig(action_mode="continuous", **config))
    governed = make_task("pixels", PixelConfig(**config))
    held.reset(0, route=3)
    governed.reset(0, route=3)
    drive(held, (0.0, 0.0, 1.0), 20)
    drive(governed, governed.num_actions // 2, 20)  # straight ahead
    assert held.world.car.speed(held.world.data) < 0.1
    assert governed.world.car.speed(governed.world.data) > 2.0
    drive(held, (0.6, 0.0, 0.0), 20)
    assert held.world.car.speed(held.world.data) > 1.0
