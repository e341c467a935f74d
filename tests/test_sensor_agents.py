"""The learning side of seeds 003 and 001: the pixel CNN, its checkpoints, uint8 replay, softmax sampling."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

import mjdrive  # noqa: F401
from agents.learner.checkpoints import CheckpointError, PolicyFile
from agents.learner.config import PIXEL_CONFIGS, RAY_CONFIGS
from agents.learner.dqn import SoftmaxSampling, make_actor, make_buffer
from agents.learner.networks import RandomShift, build_q_network, joined_vector_spec
from agents.learner.policies import POLICY_DIR, actor_from_policy, load_actor, task_config_of
from agents.registry import train_config
from mjdrive.configs import flatten, parse_overrides
from mjdrive.envs import make_env
from mjdrive.roads import wrap_angle
from mjdrive.tasks import PixelConfig, PixelTask, make_task
from mjdrive.tasks.pixels import (COMMAND_KEY, COMMANDS, GO_STRAIGHT, SPEED_KEY, TURN_LEFT, TURN_RIGHT,
                                  junction_commands)
from mjdrive.tasks.pixels import OBSERVATION_KEY as PIXELS


def pixel_policy_file(network: str = "cnn", seed: int = 0, overrides: dict | None = None) -> PolicyFile:
    torch.manual_seed(seed)
    config = train_config("pixels", overrides)
    keys = list(PixelTask.input_keys(config.task))
    specs = PixelTask.policy_specs(config.task)
    image, vector = specs[PIXELS], joined_vector_spec([specs[k] for k in keys[1:]])
    q = build_q_network(network, [image, vector], 13, (256, 32)).eval()
    return PolicyFile(task="pixels", algo="ddqn", observation_key=PIXELS, observation_names=list(vector.names),
                      low=list(vector.low), high=list(vector.high), num_actions=13, hidden=[256, 32],
                      state_dict=q.state_dict(), config=flatten(config), command="test", seed=seed, frames=0,
                      episodes=0, network=network, input_keys=keys, image_shape=list(image.shape))


def frames(n: int = 8, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    images = torch.randint(0, 256, (n, 1, 128, 128), dtype=torch.uint8, generator=g)
    return TensorDict({PIXELS: images, SPEED_KEY: 10 * torch.rand(n, 1, generator=g)}, [n])


@pytest.mark.parametrize("network, parameters", [("cnn", 671_149), ("cnn_seed003", 2_440_621)])
def test_the_pixel_networks_have_seed_003s_layers(network, parameters):
    specs = PixelTask.policy_specs(PixelConfig())
    q = build_q_network(network, [specs[PIXELS], specs[SPEED_KEY]], 13, (256, 32))
    convolutions = [m for m in q.modules() if isinstance(m, torch.nn.Conv2d)]
    norms = [m for m in q.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    linears = [m for m in q.modules() if isinstance(m, torch.nn.Linear)]
    assert [c.out_channels for c in convolutions] == [32, 64, 64] and len(norms) == 3
    assert [m.out_features for m in linears] == [256, 32, 13]
    assert sum(p.numel() for p in q.parameters()) == parameters
    assert q.eval()(frames()[PIXELS], frames()[SPEED_KEY]).shape == (8, 13)


@pytest.mark.parametrize("network", ["cnn", "cnn_seed003"])
def test_channels_last_convolutions_compute_the_same_q_values_and_gradients(network):
    specs = PixelTask.policy_specs(PixelConfig(image="masks", image_size=64, frame_stack=2))
    inputs = [specs[PIXELS], specs[SPEED_KEY]]
    torch.manual_seed(0)
    nhwc = build_q_network(network, inputs, 13, (256, 32), channels_last=True)
    nchw = build_q_network(network, inputs, 13, (256, 32))  # PyTorch's default layout, the default here
    nchw.load_state_dict(nhwc.state_dict())
    def first_weight(q):
        return next(m for m in q.modules() if isinstance(m, torch.nn.Conv2d)).weight

    assert first_weight(nhwc).is_contiguous(memory_format=torch.channels_last)
    assert not first_weight(nchw).is_contiguous(memory_format=torch.channels_last)  # 6 channels: the layouts differ
    images = torch.randint(0, 256, (8, *specs[PIXELS].shape), dtype=torch.uint8)
    speeds = torch.linspace(0.0, 10.0, 8).reshape(8, 1)
    values = [q.train()(images, speeds) for q in (nhwc, nchw)]
    assert torch.allclose(values[0], values[1], atol=1e-5) and values[0].abs().max() > 1e-3
    for q, v in zip((nhwc, nchw), values):
        v.max(dim=-1).values.sum().backward()
    first = [first_weight(q).grad for q in (nhwc, nchw)]
    assert torch.allclose(first[0], first[1], atol=1e-4) and first[0].abs().max() > 1e-4


def test_bfloat16_learning_keeps_float32_weights_and_q_values_and_acts_in_float32():
    specs = PixelTask.policy_specs(PixelConfig(image="masks", image_size=64, frame_stack=2))
    inputs = [specs[PIXELS], specs[SPEED_KEY]]
    torch.manual_seed(0)
    mixed = build_q_network("cnn_seed003", inputs, 13, (256, 32), precision="bfloat16")
    plain = build_q_network("cnn_seed003", inputs, 13, (256, 32))
    plain.load_state_dict(mixed.state_dict())
    images = torch.randint(0, 256, (16, *specs[PIXELS].shape), dtype=torch.uint8)
    speeds = torch.linspace(0.0, 10.0, 16).reshape(16, 1)
    learning = mixed.train()(images, speeds)
    reference = plain.train()(images, speeds)
    assert learning.dtype == torch.float32 and all(p.dtype == torch.float32 for p in mixed.parameters())
    error = (learning - reference).abs().max() / reference.abs().max()
    assert 0.0 < error < 0.05  # bfloat16's 8-bit mantissa in the convolutions, not float32's
    learning.sum().backward()
    assert all(p.grad is not None and p.grad.dtype == torch.float32 for p in mixed.parameters())
    plain.load_state_dict(mixed.state_dict())  # the batch norms' running statistics too
    mixed.eval(), plain.eval()
    assert torch.equal(mixed(images, speeds), plain(images, speeds))  # acting is float32 throughout
    with pytest.raises(ValueError, match="dqn.precision"):
        build_q_network("cnn", inputs, 13, (256, 32), precision="float16")


def test_random_shift_moves_each_replayed_image_by_whole_pixels_and_acting_sees_it_unshifted():
    images = torch.arange(2 * 16 * 16, dtype=torch.float32).reshape(2, 1, 16, 16)
    shift = RandomShift(2)
    assert torch.equal(shift.eval()(images), images)
    torch.manual_seed(3)
    shifted = shift.train()(images)
    padded = torch.nn.functional.pad(images, (2, 2, 2, 2), mode="replicate")
    for i in range(2):  # each image is one of the 25 crops of its padded self, not all the identity
        crops = [(dy, dx) for dy in range(5) for dx in range(5)
                 if torch.equal(shifted[i], padded[i, :, dy:dy + 16, dx:dx + 16])]
        assert len(crops) == 1
    assert not torch.equal(shifted, images)


def test_pixel_checkpoint_round_trip_gives_identical_actions(tmp_path):
    original = pixel_policy_file(seed=4)
    original.save(tmp_path / "pixels.pt")
    loaded, info = load_actor(tmp_path / "pixels.pt", "pixels")
    expected = actor_from_policy(original)(frames())["action_value"]
    assert torch.equal(loaded(frames())["action_value"], expected)
    assert (info.network, info.image_shape) == ("cnn", [1, 128, 128])


def test_a_pixel_checkpoint_that_does_not_fit_is_refused(tmp_path):
    wrong = pixel_policy_file()
    wrong.network = "cnn_seed003"  # the weights are the lighter network's
    wrong.save(tmp_path / "wrong.pt")
    with pytest.raises(CheckpointError, match="weights do not fit"):
        load_actor(tmp_path / "wrong.pt", "pixels")
    small = pixel_policy_file()
    small.config = {**small.config, "task.image_size": 64}
    small.save(tmp_path / "small.pt")
    with pytest.raises(CheckpointError, match=r"image \[1, 128, 128\] does not match"):
        load_actor(tmp_path / "small.pt", "pixels")


def test_a_pixel_policy_with_the_command_input_loads_and_its_q_values_read_the_command(tmp_path):
    pixel_policy_file("cnn_seed003", overrides={"task.command": "true", "task.image_size": "64"}).save(
        tmp_path / "command.pt")
    actor, policy = load_actor(tmp_path / "command.pt", "pixels")
    assert policy.input_keys == [PIXELS, SPEED_KEY, COMMAND_KEY]
    n = 4
    images = torch.randint(0, 256, (n, 1, 64, 64), dtype=torch.uint8, generator=torch.Generator().manual_seed(0))
    values = []
    for command in range(len(COMMANDS)):
        one_hot = torch.eye(len(COMMANDS))[command].expand(n, -1)
        td = actor(TensorDict({PIXELS: images, SPEED_KEY: torch.full((n, 1), 5.0), COMMAND_KEY: one_hot}, [n]))
        values.append(td["action_value"])
    assert all(not torch.allclose(values[0], other) for other in values[1:])  # the command reaches the network


def test_the_branched_network_gives_the_q_values_of_the_commands_head_and_needs_the_command():
    config = train_config("pixels", {"task.command": "true", "task.image_size": "64"})
    specs = PixelTask.policy_specs(config.task)
    inputs = [specs[k] for k in PixelTask.input_keys(config.task)]
    q = build_q_network("cnn_seed003_branched", inputs, 13, (256, 32)).eval()
    last = [m for m in q.modules() if isinstance(m, torch.nn.Linear)][-1]
    assert last.out_features == 13 * len(COMMANDS)
    with torch.no_grad():  # head k answers k + the action's index / 100 whatever it sees
        last.weight.zero_()
        last.bias.copy_(torch.arange(len(COMMANDS)).repeat_interleave(13) + torch.arange(13).repeat(4) / 100)
    images = torch.randint(0, 256, (3, *specs[PIXELS].shape), dtype=torch.uint8)
    for command in range(len(COMMANDS)):
        one_hot = torch.eye(len(COMMANDS))[command].expand(3, -1)
        values = q(images, torch.full((3, 1), 5.0), one_hot)
        assert values.shape == (3, 13)
        assert torch.allclose(values, command + torch.arange(13) / 100)
    with pytest.raises(ValueError, match="task.command=true"):
        build_q_network("cnn_seed003_branched", [specs[PIXELS], specs[SPEED_KEY]], 13, (256, 32))


def test_an_image_too_small_for_the_pixel_networks_is_refused_naming_the_field():
    config = train_config("pixels", {"task.image_size": "32", "task.image": "masks"})
    specs = PixelTask.policy_specs(config.task)
    for network in ("cnn", "cnn_seed003"):
        with pytest.raises(ValueError, match=r"task.image_size >= 36\), got \(32, 32\)"):
            build_q_network(network, [specs[PIXELS], specs[SPEED_KEY]], 13, (256, 32))


def test_replay_stores_camera_frames_as_uint8():
    config = train_config("pixels", {"task.traffic": "0"})
    env = make_env("pixels", config.task, num_worlds=2, seed=0)
    try:
        buffer = make_buffer(replace(config.dqn, batch_size=4))
        buffer.extend(env.rollout(3, break_when_any_done=False).reshape(-1).exclude("info", ("next", "info")))
        sample = buffer.sample()
        assert sample[PIXELS].dtype == torch.uint8 and sample["next", PIXELS].dtype == torch.uint8
        assert sample[PIXELS].shape == (4, 1, 128, 128)
        assert config.dqn.buffer_size == 10_000 and config.dqn.gamma == 0.9 and config.dqn.lr == 1e-3
    finally:
        env.close()


def test_softmax_sampling_follows_the_q_values_and_is_greedy_in_evaluation():
    values = torch.tensor([[0.0, 0.02, 0.01]]).expand(4000, 3)
    td = TensorDict({"action_value": values, "action": torch.zeros(4000, dtype=torch.int64)}, [4000])
    torch.manual_seed(0)
    with set_exploration_type(ExplorationType.RANDOM):
        drawn = SoftmaxSampling(100.0)(td.clone())["action"]
    share = torch.bincount(drawn, minlength=3).float() / 4000
    expected = torch.softmax(100.0 * values[0], dim=0)  # seed 001: softmax(100 Q)
    assert torch.allclose(share, expected, atol=0.03)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        assert (SoftmaxSampling(100.0)(td.clone())["action"] == 0).all()  # left as the actor chose


def test_the_ray_actor_has_seed_001s_30_unit_layer():
    config = train_config("rays")
    env = make_env("rays", config.task, num_worlds=1, seed=0)
    try:
        task = env.tasks[0]
        actor = make_actor([task.observation_specs[task.observation_key]], (task.observation_key,),
                           env.action_spec, config.dqn)
        linears = [m for m in actor.modules() if isinstance(m, torch.nn.Linear)]
        assert [(m.in_features, m.out_features) for m in linears] == [(5, 30), (30, 3)]
        assert config.dqn.exploration == "softmax" and config.dqn.softmax_temperature == 100.0
    finally:
        env.close()


@pytest.mark.parametrize("task, algo, seed, name, overrides", [
    ("pixels", "ddqn", 0, "pixels_masks64_guide_60k_ddqn_seed0.pt", PIXEL_CONFIGS["masks64_guide_60k"]),  # issue 15 target 1
    ("rays", "dqn", 1, "rays_scan61_mem6_plan_margin_dqn_seed1.pt", RAY_CONFIGS["scan61_mem6_plan_margin"]),  # its last policy
])
def test_shipped_sensor_policies_load_and_say_what_made_them(task, algo, seed, name, overrides):
    from agents.learner.policies import task_config_of
    from agents.registry import record

    path = record(task).shipped
    assert path.name == name
    actor, policy = load_actor(path, task)
    assert (policy.task, policy.algo, policy.seed) == (task, algo, seed)  # as the file is named
    assert policy.command.startswith(f"mjdrive train {task} --algo {algo} --seed {seed}")
    config = train_config(task, parse_overrides(list(overrides)))
    assert flatten(task_config_of(policy)) == flatten(config.task)  # today's task with the named overrides made it
    assert policy.config["dqn.network"] == config.dqn.network and policy.hidden == list(config.dqn.hidden)
    assert path.stat().st_size < 3_000_000
    if task == "pixels":
        shape = PixelTask.policy_specs(config.task)[PIXELS].shape
        images = torch.randint(0, 256, (4, *shape), dtype=torch.uint8)
        td = actor(TensorDict({PIXELS: images, SPEED_KEY: 10 * torch.rand(4, 1)}, [4]))
    else:
        inputs = len(policy.observation_names)
        td = actor(TensorDict({policy.observation_key: torch.rand(4, inputs) * 20}, [4]))
    assert td["action"].max() < policy.num_actions


def test_the_command_input_changes_the_turn_the_camera_policy_takes_at_a_junction(walk_to):
    """At the town's centre junction, where no training route turns (route 1 goes straight on), the
    junction policy from one start turns left, goes straight or turns right as the command says."""
    actor, policy = load_actor(POLICY_DIR / "pixels_junctions64_empty_guide_dqn_seed0.pt", "pixels")
    # At 4 m/s, the speed the planner slows to for a corner: off its route the car has no corner plan.
    config = replace(task_config_of(policy), random_start=False, curve_speed=False, target_speed=4.0)
    assert config.command and config.traffic == 0
    task = make_task("pixels", config)
    heading_change = {}
    try:
        for command in (TURN_LEFT, GO_STRAIGHT, TURN_RIGHT):
            task.reset(0, route=1)
            world = task.world
            junction_in, _, manoeuvre = junction_commands(world.route)[0]
            assert manoeuvre == GO_STRAIGHT
            walk_to(task, junction_in - 15.0, config.target_speed)  # 15 m before it
            start_yaw = world.car.pose(world.data)[2]
            observation = task.observe()
            for _ in range(80):  # 8 s at 10 Hz, about 32 m
                observation[COMMAND_KEY] = np.eye(len(COMMANDS), dtype=np.float32)[command]
                inputs = TensorDict({k: torch.as_tensor(observation[k])[None] for k in policy.input_keys}, [1])
                observation = task.step(int(actor(inputs)["action"][0])).observations
            heading_change[command] = float(wrap_angle(world.car.pose(world.data)[2] - start_yaw))
    finally:
        task.close()
    assert abs(heading_change[TURN_LEFT] - np.pi / 2) < 0.35, heading_change  # rad, + = left
    assert abs(heading_change[GO_STRAIGHT]) < 0.2, heading_change
    assert abs(heading_change[TURN_RIGHT] + np.pi / 2) < 0.35, heading_change


def test_the_pixel_film_shows_the_network_input_beside_the_chase_view(tmp_path):
    from agents.film import film
    from agents.learner.policies import Policy
    from agents.registry import record
    from mjdrive.rollout import RolloutConfig
    from mjdrive.video import read_video

    pixel_policy_file().save(tmp_path / "pixels.pt")
    config = RolloutConfig(route=3, seconds=1.0, out=str(tmp_path / "film.mp4"), width=320, height=180, traffic=0)
    result = film(record("pixels"), config, Policy.load("pixels", tmp_path / "pixels.pt"), progress=False)
    video = read_video(result["video"])
    assert video.shape == (20, 180, 320 + 180, 3) and result["decisions"] == 20
    panel = video[10, 40:, 320:].astype(int)  # below the title: the grayscale frame the network read
    assert np.abs(panel[..., 0] - panel[..., 1]).mean() < 6 and panel.std() > 20
