"""The torchrl adapter: specs, batching (and none), partial resets, seeding, the chase view."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

import mjdrive  # noqa: F401
from mjdrive.envs import TaskEnv, TaskFactory, make_env
from mjdrive.tasks import BrakingConfig, DrivingConfig, HighwayTaskConfig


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
    with pytest.raises(ValueError, match=r"num_worlds must be None \(one unbatched world\) or an integer in \[1, 64\]"):
        TaskEnv(factory, num_worlds=0)
    with pytest.raises(ValueError, match="task must be one of"):
        make_env("parking")


def test_an_unbatched_env_replays_the_one_world_batched_envs_episodes():
    """num_worlds=None: batch_size [], the same observations, rewards and info as one batched world on
    the same seed, under the same actions, through an episode's end and the reset after it."""
    config = HighwayTaskConfig(vehicles=(10,), seconds=3.0)
    unbatched, batched = make_env("highway", config, None, 5), make_env("highway", config, 1, 5)
    assert unbatched.batch_size == torch.Size([]) and batched.batch_size == torch.Size([1])
    one, many = unbatched.reset(), batched.reset()
    ends = 0
    for action in [0, 2, 1, 3, 4, 1] * 20:
        one, many = one.set("action", torch.tensor(action)), many.set("action", torch.tensor([action]))
        (step_one, one), (step_many, many) = unbatched.step_and_maybe_reset(one), batched.step_and_maybe_reset(many)
        assert step_one["next", "reward"].shape == (1,)
        for key in ("highway_observation", "reward", "done", ("info", "speed"), ("info", "reason")):
            torch.testing.assert_close(step_one["next", key], step_many["next", key][0], rtol=0, atol=0)
        ends += int(step_one["next", "done"].item())
    assert ends >= 2  # episodes of 3 s: the comparison crossed resets
    check_env_specs(unbatched)
    unbatched.close()
    batched.close()


@pytest.mark.render
def test_the_chase_view_follows_the_car_and_torchrls_video_recorder_films_it(tmp_path):
    from torchrl.envs import TransformedEnv
    from torchrl.record import CSVLogger, VideoRecorder

    env = make_env("highway", HighwayTaskConfig(vehicles=(10,)), 2, 0, chase_view=(96, 64))
    td = env.reset()
    assert td["chase_view"].shape == (2, 64, 96, 3) and td["chase_view"].dtype == torch.uint8
    assert td["chase_view"].float().std() > 10  # road, cars and sky, not one colour
    first = td["chase_view"].clone()
    for _ in range(3):
        td = env.step(td.set("action", torch.tensor([1, 1])))["next"]  # idle: the cars drive on
    assert (td["chase_view"].float() - first.float()).abs().mean() > 1
    assert not torch.equal(td["chase_view"][0], td["chase_view"][1])  # each world's own camera
    env.close()

    recorder = VideoRecorder(CSVLogger("run", log_dir=str(tmp_path)), tag="chase", in_keys=["chase_view"], skip=1)
    filmed = TransformedEnv(make_env("highway", HighwayTaskConfig(vehicles=(10,)), None, 0, chase_view=(96, 64)),
                            recorder)
    filmed.rollout(5, lambda td: td.set("action", torch.tensor(1)))
    assert len(recorder.obs) == 6 and recorder.obs[0].shape == (3, 64, 96)  # reset + 5 steps, CHW frames
    filmed.close()
    with pytest.raises(ValueError, match=r"chase_view must be None or \(width, height\)"):
        make_env("highway", chase_view=(96,))
