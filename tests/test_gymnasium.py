"""mjdrive's tasks as gymnasium environments (mjdrive/gym_envs.py) and the snippets of docs/gymnasium.md.

Each id passes gymnasium's own checker; seeded resets replay the native torchrl TaskEnv's episodes, also
through torchrl's GymWrapper; config overrides reach the task; render gives the chase view. The doc's
snippets run here exactly as written, and the test checks what they produced.
"""

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="gymnasium is optional: pip install -e '.[gym]'")

import torch  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from mjdrive import gym_envs  # noqa: E402
from mjdrive.envs import make_env  # noqa: E402
from mjdrive.tasks import TASKS, HighwayTaskConfig  # noqa: E402

DOC = Path(__file__).resolve().parent.parent / "docs" / "gymnasium.md"
# Less traffic where a task has much, to keep the file fast; the defaults are covered by the doc snippets.
SMALL = {
    "driving": {"traffic": 2},
    "supervisor": {"traffic": 2, "pedestrians": 2},
    "highway": {"vehicles": "[10]"},
    "multilane": {"initial_vehicles": 4},
    "pixels": {"traffic": 2},
}
# Observation keys of the native TaskEnv that the gymnasium env's observation holds.
NATIVE_KEYS = {"supervisor": ("driving_observation", "braking_observation"),
               "pixels": ("pixels", "pixels_speed")}


def make(task: str, **kwargs):
    return gymnasium.make(gym_envs.IDS[task], config=SMALL.get(task), **kwargs)


def actions_for(task: str, steps: int) -> list[int]:
    """A fixed, varied action sequence: the same in every env that is compared."""
    n = TASKS[task][0].action_count(TASKS[task][1]())
    return [int(a) for a in np.random.default_rng(5).integers(n, size=steps)]


def snippet(name: str) -> str:
    """The python block marked ``<!-- snippet: name -->`` in docs/gymnasium.md."""
    match = re.search(rf"<!-- snippet: {name} -->\n```python\n(.*?)```", DOC.read_text(), re.S)
    assert match, f"docs/gymnasium.md has no snippet {name!r}"
    return match.group(1)


def test_every_task_has_an_id_and_registering_again_changes_nothing():
    assert sorted(gym_envs.IDS.values()) == sorted(
        f"mjdrive/{name}-v0" for name in ("Braking", "Driving", "Supervisor", "Highway", "Multilane", "Pixels", "Rays"))
    specs = {env_id: gymnasium.spec(env_id) for env_id in gym_envs.IDS.values()}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium warns when an id is registered over
        gym_envs.register_envs()
    assert all(gymnasium.spec(env_id) is spec for env_id, spec in specs.items())
    assert all(spec.max_episode_steps is None for spec in specs.values())  # the tasks truncate themselves


def test_the_module_path_in_the_id_registers_the_envs_too():
    env = gymnasium.make("mjdrive.gym_envs:mjdrive/Braking-v0")
    assert env.unwrapped.task.name == "braking"
    env.close()


@pytest.mark.parametrize("task", sorted(TASKS))
def test_each_id_passes_gymnasiums_env_checker(task):
    env = make(task, render_mode="rgb_array", render_width=64, render_height=48)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # spaces, seeded resets and steps, returned data not reused, render, close
    assert [str(w.message) for w in caught] == []
    unwrapped = env.unwrapped
    decision = unwrapped.task.controls_per_decision * unwrapped.task.world.control_period
    assert unwrapped.metadata["render_fps"] == pytest.approx(1.0 / decision)
    keys = unwrapped.task.policy_keys
    if len(keys) == 1:
        assert isinstance(env.observation_space, gymnasium.spaces.Box)
    else:
        assert set(env.observation_space.spaces) == set(keys)
    assert env.action_space == gymnasium.spaces.Discrete(unwrapped.task.num_actions)
    env.close()


@pytest.mark.parametrize("task", ["driving", "pixels"])
def test_the_continuous_mode_is_a_box_of_carla_controls_that_passes_the_checker(task):
    env = gymnasium.make(gym_envs.IDS[task], config={**SMALL[task], "action_mode": "continuous"})
    assert env.action_space == gymnasium.spaces.Box(np.array([0, -1, 0], np.float32), np.ones(3, np.float32))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"brake must be in \[0, 1\]"):
        env.step(np.array([0.0, 0.0, -0.2], np.float32))
    env.close()


def test_the_same_seed_gives_the_same_episode_and_another_seed_another():
    def episode(seed: int):
        env = make("highway")
        obs, info = env.reset(seed=seed)
        assert info == {}
        observations, rewards = [obs], []
        for action in actions_for("highway", 8):
            obs, reward, terminated, truncated, info = env.step(action)
            observations.append(obs)
            rewards.append(reward)
            if terminated or truncated:
                break
        env.close()
        return np.stack(observations), rewards, info

    first, again, other = episode(3), episode(3), episode(4)
    np.testing.assert_array_equal(first[0], again[0])
    assert first[1] == again[1] and first[2] == again[2]
    assert all(isinstance(value, float) for value in first[2].values())
    assert first[2]["reason"] in range(7)
    assert not np.array_equal(first[0][0], other[0][0])


@pytest.mark.parametrize("task", sorted(TASKS))
def test_seed_s_replays_the_native_task_envs_episodes(task):
    """Reset with seed s, the gymnasium env's first two episodes are make_env(task, config, 1, s)'s under the
    same actions: observations, rewards, terminated, truncated and info, step for step."""
    seed, steps = 11, 12
    env = make(task)
    native = make_env(task, gym_envs.task_config_from(task, SMALL.get(task)), 1, seed)
    keys = NATIVE_KEYS.get(task, env.unwrapped.task.policy_keys)

    def same_observation(obs, td):
        if isinstance(obs, dict):
            for key in keys:
                np.testing.assert_array_equal(obs[key], td[key][0].numpy())
        else:
            np.testing.assert_array_equal(obs, td[keys[0]][0].numpy())

    for episode in range(2):
        obs, _ = env.reset(seed=seed) if episode == 0 else env.reset()
        td = native.reset()
        same_observation(obs, td)
        for action in actions_for(task, steps):
            obs, reward, terminated, truncated, info = env.step(action)
            td["action"] = torch.tensor([action])
            td = native.step(td)["next"]
            same_observation(obs, td)
            assert np.float32(reward) == td["reward"].item()
            assert (terminated, truncated) == (td["terminated"].item(), td["truncated"].item())
            assert info == pytest.approx({key: td["info", key].item() for key in info}, rel=1e-6, abs=1e-6)
            if terminated or truncated:
                break
    env.close()
    native.close()


@pytest.mark.parametrize("task", ["highway", "pixels"])
def test_torchrls_gym_wrapper_gives_the_native_envs_observations_and_rewards(task):
    """torchrl's GymWrapper over the gymnasium env (a Box for the highway, a Dict for the pixels) and the
    native TaskEnv, both on seed 2, under the same actions."""
    from torchrl.envs import GymWrapper

    wrapped = GymWrapper(make(task), categorical_action_encoding=True)
    native = make_env(task, gym_envs.task_config_from(task, SMALL.get(task)), 1, 2)
    keys = NATIVE_KEYS.get(task, ("observation",))
    native_keys = NATIVE_KEYS.get(task, native.tasks[0].policy_keys)
    td_wrapped, td_native = wrapped.reset(seed=2), native.reset()
    compared = 0
    for action in actions_for(task, 10):
        for key, native_key in zip(keys, native_keys):
            torch.testing.assert_close(td_wrapped[key], td_native[native_key][0], rtol=0, atol=0)
        td_wrapped["action"] = torch.tensor(action)
        td_native["action"] = torch.tensor([action])
        td_wrapped, td_native = wrapped.step(td_wrapped)["next"], native.step(td_native)["next"]
        assert td_wrapped["reward"].item() == td_native["reward"].item()
        compared += 1
        if td_native["done"].item():
            assert td_wrapped["done"].item()
            break
    assert compared >= 3
    wrapped.close()
    native.close()


def test_torchrls_own_bridge_registers_the_unbatched_env_with_info_out_of_the_observation():
    """TaskEnv.register_gym on one unbatched world: gymnasium's observation holds the task's
    observations only, its info the task's info, and seeded steps give the native env's numbers."""
    from mjdrive.envs import INFO_KEY, TaskEnv, TaskFactory

    factory = TaskFactory("highway", HighwayTaskConfig(vehicles=(10,)))
    TaskEnv.register_gym("mjdrive-torchrl/Highway-v0", factory=factory, num_worlds=None, info_keys=[INFO_KEY],
                         backend="gymnasium", to_numpy=True)
    env = gymnasium.make("mjdrive-torchrl/Highway-v0")
    native = make_env("highway", factory.config, None, 4)
    assert set(env.observation_space.spaces) == {"highway_observation", "leader"}
    obs, info = env.reset(seed=4)
    td = native.reset()
    for action in actions_for("highway", 6):
        np.testing.assert_array_equal(obs["highway_observation"], td["highway_observation"].numpy())
        obs, reward, terminated, truncated, info = env.step(action)
        td = native.step(td.set("action", torch.tensor(action)))["next"]
        assert np.asarray(reward).item() == td["reward"].item()
        assert np.asarray(info[INFO_KEY]["speed"]).item() == td[INFO_KEY, "speed"].item()
        if terminated or truncated:
            break
    env.close()
    native.close()


def test_render_gives_the_chase_view_and_none_without_a_render_mode():
    env = make("highway", render_mode="rgb_array", render_width=96, render_height=64)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (64, 96, 3) and first.dtype == np.uint8
    assert first.std() > 10  # road, cars and sky, not one colour
    for _ in range(3):
        env.step(1)  # idle: the car drives on, so the view moves
    assert np.abs(env.render().astype(int) - first).mean() > 1
    env.close()

    plain = make("braking")
    plain.reset(seed=0)
    assert plain.render() is None
    plain.close()
    with pytest.raises(ValueError, match="render_mode"):
        gym_envs.MjdriveEnv("braking", render_mode="depth")


def test_rendering_leaves_the_pixel_tasks_own_camera_as_it_was():
    """The chase view has an OpenGL context of its own beside the task's camera: rendering between
    steps changes no observation."""
    def frames(render: bool):
        env = make("pixels", render_mode="rgb_array", render_width=64, render_height=48)
        obs, _ = env.reset(seed=0)
        out = [obs["pixels"]]
        for action in (6, 3, 9, 6):
            if render:
                env.render()
            out.append(env.step(action)[0]["pixels"])
        env.close()
        return np.stack(out)

    np.testing.assert_array_equal(frames(render=True), frames(render=False))


def test_config_overrides_reach_the_task():
    """The highway with no other vehicles sees empty rows; with 80 it sees cars. Nested keys, a leading
    ``task.``, plain values and a ready dataclass all reach the task's config."""
    def first_observation(config):
        env = gymnasium.make("mjdrive/Highway-v0", config=config)
        obs, _ = env.reset(seed=0)
        task_config = env.unwrapped.task.config
        env.close()
        return obs, task_config

    empty, config = first_observation({"vehicles": "[0]", "task.mobil.politeness": "0.5", "lanes": 3})
    assert config.vehicles == (0,) and config.mobil.politeness == 0.5
    assert empty[0] == 1.0 and np.all(empty[5:] == 0)  # only the ego's row is present
    busy, _ = first_observation({"vehicles": [80]})
    assert busy[5::5].sum() == 4  # the four nearest cars' presence flags
    _, ready = first_observation(HighwayTaskConfig(vehicles=(0,)))
    assert ready == HighwayTaskConfig(vehicles=(0,))

    with pytest.raises(ValueError, match="'vehicels'.*vehicles"):
        gymnasium.make("mjdrive/Highway-v0", config={"vehicels": "[0]"})
    with pytest.raises(ValueError, match="'vehicles' must be a tuple"):
        gymnasium.make("mjdrive/Highway-v0", config={"vehicles": "many"})
    with pytest.raises(TypeError, match="HighwayTaskConfig"):
        gymnasium.make("mjdrive/Highway-v0", config=TASKS["braking"][1]())


def test_reset_options_pick_the_route_and_refuse_anything_else():
    env = make("driving")
    env.reset(seed=0, options={"route": 2})
    world = env.unwrapped.task.world
    assert world.route.name == world.network.route(2).name
    with pytest.raises(ValueError, match="route"):
        env.reset(options={"rout": 2})
    with pytest.raises(ValueError, match="action"):
        env.step(5)
    env.close()


# --- docs/gymnasium.md's snippets, run as written ------------------------------------------------------

def test_doc_snippet_make_runs_an_episode_and_renders():
    namespace = {}
    exec(snippet("make"), namespace)
    assert namespace["done"] and namespace["info"]["reason"] != 0  # the episode ended, and says why
    assert 0.0 <= namespace["episode_return"] <= 40.0  # seed 002's rewards: at most 1 per decision, 40 decisions
    frame = namespace["frame"]
    assert frame.shape == (360, 640, 3) and frame.dtype == np.uint8 and frame.std() > 10


def test_doc_snippet_sb3_dqn_learns_on_highway():
    pytest.importorskip("stable_baselines3",
                        reason="the SB3 snippet needs stable-baselines3: pip install stable-baselines3")
    namespace = {}
    exec(snippet("sb3"), namespace)
    model, env = namespace["model"], namespace["env"]
    assert model.num_timesteps == 200
    assert model.replay_buffer.size() == 200
    assert model._n_updates >= 90  # one gradient step per decision after the first 100
    episodes = list(model.ep_info_buffer)  # SB3's Monitor: one entry per finished episode
    assert len(episodes) >= 5 and all(1 <= e["l"] <= 40 and 0 <= e["r"] <= 40 for e in episodes)
    stored = model.replay_buffer.observations[:200, 0]
    assert stored.min() >= -1.0 and stored.max() <= 1.0  # rescaled by the bounds
    assert env.action_space.contains(int(namespace["action"]))
    env.close()


def test_doc_snippet_cleanrl_loop_trains_on_highway():
    namespace = {}
    exec(snippet("cleanrl"), namespace)
    total, stored = namespace["total_timesteps"], namespace["stored"]
    returns, losses = namespace["episode_returns"], namespace["losses"]
    # Every finished episode costs one autoreset step, stored as no transition (but one that ends the loop).
    assert stored == total - len(returns) + int(namespace["autoreset"].any())
    assert len(returns) >= 5 and all(0.0 <= r <= 40.0 for r in returns)
    assert len(losses) == total - namespace["learning_starts"] and np.all(np.isfinite(losses))
    observations = namespace["buffer"]["obs"][:stored]
    space = namespace["space"]
    assert all(space.contains(o) for o in observations)
    assert namespace["buffer"]["terminated"][:stored].sum() <= len(returns)


def test_doc_snippet_torchrl_gym_wrapper_replays_the_native_env():
    namespace = {}
    exec(snippet("torchrl"), namespace)
    rollout, native = namespace["rollout"], namespace["native"]
    assert "speed" in rollout["next"].keys()  # the info reader put the task's info in
    td = native.reset()
    for t in range(rollout.shape[0]):
        np.testing.assert_array_equal(rollout["observation"][t].numpy(), td["highway_observation"][0].numpy())
        td["action"] = rollout["action"][t].reshape(1)
        td = native.step(td)["next"]
        assert rollout["next", "reward"][t].item() == td["reward"].item()
        assert rollout["next", "speed"][t].item() == pytest.approx(td["info", "speed"].item(), rel=1e-6)
    assert rollout.shape[0] == 40 or rollout["next", "done"][-1].item()
    namespace["env"].close()
    native.close()
