"""The torchrl adapter: specs, batching, partial resets, seeding."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

import mjdrive  # noqa: F401
from mjdrive.envs import TaskEnv, TaskFactory, make_env
from mjdrive.tasks import BrakingConfig, DrivingConfig


@pytest.mark.render
def test_braking_env_specs_hold_with_the_camera():
    env = make_env("braking", BrakingConfig(), num_worlds=2, seed=0)
    check_env_specs(env)
    assert env.action_spec.n == 2
    env.close()


def test_driving_env_specs_hold_with_traffic():
    env = make_env("driving", DrivingConfig(traffic=5), num_worlds=2, seed=0)
    check_env_specs(env)
    assert env.action_spec.n == 5
    env.close()


def test_same_seed_same_episodes_and_worlds_reset_alone():
    worlds = 4

    def rollout():
        env = make_env("braking", BrakingConfig(ground_truth=True), num_worlds=worlds, seed=11)
        def always_drive(td):
            return td.set("action", torch.ones(worlds, dtype=torch.int64))

        data = env.rollout(200, always_drive, break_when_any_done=False)
        env.close()
        return data

    first, second = rollout(), rollout()
    assert torch.equal(first["next", "braking_observation"], second["next", "braking_observation"])
    done = first["next", "done"].squeeze(-1)  # (worlds, steps)
    ends = [int(torch.nonzero(row)[0]) for row in done]  # driving on always ends in a collision
    # The world that ended first was reset alone: another, still driving, went on from where it was.
    world = min(range(worlds), key=lambda w: ends[w])
    others = [w for w in range(worlds) if ends[w] > ends[world] + 1]
    assert others
    step, gap = ends[world], first["next", "info", "gap_true"]
    for other in others:
        assert abs(float(gap[other, step + 1] - gap[other, step])) < 2.0
    assert float(gap[world, step + 1]) > float(gap[world, step]) + 1.0  # the reset world starts afresh


def test_factory_is_picklable_and_batch_size_is_checked():
    import pickle

    factory = pickle.loads(pickle.dumps(TaskFactory("braking", BrakingConfig(ground_truth=True))))
    assert factory.name == "braking"
    with pytest.raises(ValueError, match=r"num_worlds must be an integer in \[1, 64\]"):
        TaskEnv(factory, num_worlds=0)
    with pytest.raises(ValueError, match="task must be one of"):
        make_env("parking")
