"""Checkpoints are data, not code: they hold only tensors and plain values and load with torch's safe loader."""

import pathlib
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Categorical

from agents.learner.checkpoints import (
    POLICY_FORMAT,
    STATE_FORMAT,
    CheckpointError,
    PolicyFile,
    load_policy_file,
    load_state,
    save_state,
)
from agents.learner.config import DQNConfig
from agents.learner.dqn import make_actor, make_buffer, make_exploration, make_loss, make_optimizer, make_target_updater
from agents.learner.networks import q_network
from mjdrive.semantics import SemanticClass

POLICY_DIR = pathlib.Path(__file__).resolve().parent.parent / "policies"


class Touch:
    """Unpickling this creates ``marker``: what a crafted checkpoint could do with any call."""

    def __init__(self, marker: pathlib.Path):
        self.marker = marker

    def __reduce__(self):
        return pathlib.Path.touch, (self.marker,)


@pytest.mark.parametrize("file_format, load", [(POLICY_FORMAT, load_policy_file), (STATE_FORMAT, load_state)])
def test_a_file_that_would_run_code_is_refused_and_nothing_runs(tmp_path, file_format, load):
    marker = tmp_path / "pwned"
    torch.save({"format": file_format, "task": "driving", "payload": Touch(marker)}, tmp_path / "crafted.pt")
    with pytest.raises(CheckpointError, match="refused.*other than tensors and plain values.*nothing in it was run"
                                              r" \(.*GLOBAL"):  # torch's reason, briefly
        load(tmp_path / "crafted.pt")
    assert not marker.exists()
    torch.load(tmp_path / "crafted.pt", weights_only=False)  # the unsafe loader would have run it
    assert marker.exists()


def test_numpy_values_are_saved_as_plain_python_values_and_weights_stay_identical(tmp_path):
    torch.manual_seed(0)
    low, high = np.array([0.0, -10.0, -3.14], np.float32), np.array([1.0, 10.0, 3.14], np.float32)
    network = q_network(low, high, 5, (8, 8))
    config = {"task.wrong_way_angle": np.radians(80.0), "task.turn": np.float32(0.25), "task.lanes": np.int64(3),
              "task.ground_truth": np.bool_(True), "task.offsets": np.array([0.5, 1.5]),
              "task.perception.obstacle_classes": [SemanticClass.VEHICLE, SemanticClass.PEDESTRIAN],
              "dqn.hidden": [8, 8], "run.note": None}
    original = PolicyFile(task="driving", algo="ddqn", observation_key="driving_observation",
                          observation_names=["coll", "d", "phi"], low=list(low), high=list(high), num_actions=5,
                          hidden=[8, 8], state_dict=network.state_dict(), config=config, command="test",
                          seed=np.int64(2), frames=0, episodes=0)
    original.save(tmp_path / "p.pt")
    loaded = load_policy_file(tmp_path / "p.pt", task="driving", num_actions=5)
    assert loaded.config == {"task.wrong_way_angle": float(np.radians(80.0)), "task.turn": 0.25, "task.lanes": 3,
                             "task.ground_truth": True, "task.offsets": [0.5, 1.5],
                             "task.perception.obstacle_classes": [7, 8], "dqn.hidden": [8, 8], "run.note": None}
    assert type(loaded.config["task.wrong_way_angle"]) is float and type(loaded.config["task.lanes"]) is int
    assert type(loaded.config["task.ground_truth"]) is bool
    assert all(type(v) is int for v in loaded.config["task.perception.obstacle_classes"])
    assert all(type(v) is float for v in loaded.low + loaded.high) and loaded.low == [float(v) for v in low]
    assert type(loaded.seed) is int and loaded.seed == 2
    assert list(loaded.state_dict) == list(network.state_dict())
    assert all(torch.equal(loaded.state_dict[k], v) for k, v in network.state_dict().items())


def test_a_value_that_is_not_plain_is_a_clear_error_and_no_file_is_written(tmp_path):
    policy = PolicyFile(task="braking", algo="dqn", observation_key="o", observation_names=["a"], low=[0.0],
                        high=[1.0], num_actions=2, hidden=[], state_dict={}, config={"task.bad": [1, {2, 3}]},
                        command="", seed=0, frames=0, episodes=0)
    with pytest.raises(TypeError, match=r"\['config'\]\['task.bad'\]\[1\] is a builtins.set"):
        policy.save(tmp_path / "p.pt")
    assert not list(tmp_path.iterdir())


def _learner(seed: int):
    """A learner as train.py builds it, for 3 observations and 3 actions, with a small buffer."""
    torch.manual_seed(seed)
    dqn = replace(DQNConfig(), batch_size=4, buffer_size=16, hidden=(8,), eps_decay_frames=100)
    action_spec = Categorical(3, shape=(), dtype=torch.int64)
    spec = SimpleNamespace(low=np.array([-1.0, -1.0, -1.0]), high=np.array([1.0, 1.0, 1.0]))
    actor = make_actor([spec], ("observation",), action_spec, dqn)
    loss = make_loss(actor, action_spec, dqn, "ddqn")
    make_target_updater(loss, dqn)
    return loss, make_optimizer(loss, dqn), make_exploration(action_spec, dqn), make_buffer(dqn)


def _transitions(n: int) -> TensorDict:
    g = torch.Generator().manual_seed(1)
    return TensorDict({"observation": torch.rand(n, 3, generator=g) * 2 - 1,
                       "action": torch.randint(0, 3, (n,), generator=g),
                       "next": {"observation": torch.rand(n, 3, generator=g) * 2 - 1,
                                "reward": torch.randn(n, 1, generator=g),
                                "done": torch.rand(n, 1, generator=g) < 0.2,
                                "terminated": torch.zeros(n, 1, dtype=torch.bool)}}, [n])


def _step(loss, optimizer, batch) -> None:
    optimizer.zero_grad()
    loss(batch.clone())["loss"].backward()
    optimizer.step()


def test_a_training_state_round_trips_through_the_safe_loader(tmp_path):
    loss, optimizer, exploration, buffer = _learner(seed=0)
    buffer.extend(_transitions(10))
    _step(loss, optimizer, buffer.sample())
    exploration.step(40)
    rng = torch.get_rng_state()
    save_state({"task": "braking", "algo": "ddqn", "seed": 0, "overrides": {"run.frames": "100"},
                "loss": loss.state_dict(), "optimizer": optimizer.state_dict(),
                "exploration": exploration.state_dict(), "buffer": buffer.state_dict(), "torch_rng": rng,
                "counters": {"frames": 10, "episodes": 1, "updates": 1, "seconds": 0.5},
                "train_rows": [{"frames": 10, "epsilon": float(exploration.eps), "loss": np.float64(0.25)}],
                "eval_rows": []}, tmp_path / "state.pt")
    expected_draw = torch.rand(4)

    state = load_state(tmp_path / "state.pt")  # weights_only=True
    assert state["counters"] == {"frames": 10, "episodes": 1, "updates": 1, "seconds": 0.5}
    assert state["train_rows"] == [{"frames": 10, "epsilon": float(exploration.eps), "loss": 0.25}]
    assert type(state["train_rows"][0]["loss"]) is float
    # restore a fresh learner as train.py does
    loss2, optimizer2, exploration2, buffer2 = _learner(seed=1)
    loss2.load_state_dict(state["loss"])
    optimizer2.load_state_dict(state["optimizer"])
    exploration2.load_state_dict(state["exploration"])
    buffer2.load_state_dict(state["buffer"])
    torch.set_rng_state(state["torch_rng"])
    assert torch.equal(torch.rand(4), expected_draw)
    assert all(torch.equal(a, b) for a, b in zip(loss.parameters(), loss2.parameters(), strict=True))
    assert torch.equal(exploration2.eps, exploration.eps) and float(exploration2.eps) < 0.7
    # the same stored transitions, sampled alike
    assert len(buffer2) == len(buffer) == 10
    assert (buffer2[:] == buffer[:]).all()
    torch.manual_seed(7)
    batch = buffer.sample()
    torch.manual_seed(7)
    assert (buffer2.sample() == batch).all()
    # and learning goes on identically (Adam's moments and step count came back)
    _step(loss, optimizer, batch)
    _step(loss2, optimizer2, batch)
    assert all(torch.equal(a, b) for a, b in zip(loss.parameters(), loss2.parameters(), strict=True))


@pytest.mark.parametrize("path", sorted(POLICY_DIR.glob("*.pt")), ids=lambda p: p.stem)
def test_shipped_policies_load_with_the_safe_loader(path):
    task = path.stem.split("_")[0]
    policy = load_policy_file(path, task=task)
    assert policy.state_dict and all(isinstance(v, torch.Tensor) for v in policy.state_dict.values())
    # today's config names: the supervisor's switches are gone, seed 004's layer is "avoidance"
    assert not {"task.obstacle_sensing", "task.all_actions"} & set(policy.config)
    assert not [k for k in policy.config if k.startswith("safety.")]
