"""The learning side: policy files, the supervisor and its TTC brake, configs (no training here: see
test_training)."""

import shlex

import pytest
import torch
from tensordict import TensorDict

import mjdrive  # noqa: F401
from agents.learner.checkpoints import CheckpointError, PolicyFile
from agents.learner.networks import q_network
from agents.learner.policies import POLICY_DIR, actor_from_policy, load_actor
from agents.registry import record, train_config
from agents.rules.supervisor import BRAKING, DRIVING, TTC_BRAKE, Supervisor, TTCBrakeConfig


def observations(n: int = 256, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    braking = torch.stack([60 * torch.rand(n, generator=g), 12 * torch.rand(n, generator=g), torch.zeros(n)], -1)
    driving = torch.stack([torch.zeros(n), 4 * torch.rand(n, generator=g) - 2,
                           torch.rand(n, generator=g) - 0.5], -1)
    return TensorDict({"braking_observation": braking, "driving_observation": driving}, [n])


def test_policy_file_round_trip_gives_identical_actions(tmp_path, policy_file):
    original = policy_file("driving", seed=3)
    original.save(tmp_path / "p.pt")
    loaded, info = load_actor(tmp_path / "p.pt", "driving")
    expected = actor_from_policy(original)(observations())["action_value"]
    assert torch.equal(loaded(observations())["action_value"], expected)
    assert (info.seed, info.command) == (3, "test")
    assert not list(tmp_path.glob(".*partial"))  # written through a temporary name


def test_wrong_task_shape_or_file_is_a_clear_error(tmp_path, policy_file):
    policy_file("braking").save(tmp_path / "braking.pt")
    with pytest.raises(CheckpointError, match="task is 'braking', expected 'driving'"):
        load_actor(tmp_path / "braking.pt", "driving")
    bad = policy_file("driving")
    bad.hidden = [16, 16]  # says one width, holds another
    bad.save(tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="layer shapes"):
        load_actor(tmp_path / "bad.pt", "driving")
    with pytest.raises(CheckpointError, match="does not exist"):
        load_actor(tmp_path / "missing.pt", "driving")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_actor(tmp_path / "junk.pt", "driving")


def test_supervisor_brakes_exactly_when_the_braking_policy_says_so(policy_file, brake_within):
    braking = actor_from_policy(brake_within(30.0))
    driving = actor_from_policy(policy_file("driving", seed=2))
    td = Supervisor(braking, driving)(observations())
    brakes = td["braking_action"] == 0
    assert torch.equal(brakes, td["braking_observation"][:, 0] < 30.0)
    assert torch.all(td["action"][brakes] == 0)  # Table I action 0: brake
    assert torch.equal(td["action"][~brakes], td["driving_action"][~brakes] + 1)  # Table I 1-5
    assert torch.all(td["acting"][brakes] == BRAKING) and torch.all(td["acting"][~brakes] == DRIVING)


def test_ttc_brake_brakes_only_under_the_time_to_collision_and_counts(policy_file, brake_within):
    braking = actor_from_policy(brake_within(5.0))
    driving = actor_from_policy(policy_file("driving", seed=2))
    supervisor = Supervisor(braking, driving, TTCBrakeConfig(enabled=True, ttc=1.5, min_gap=2.0))
    td = supervisor(observations())
    d_obs, v = td["braking_observation"][:, 0], td["braking_observation"][:, 1]
    rule = (d_obs < 2.0) | (d_obs < 1.5 * v)
    policy_brakes = td["braking_action"] == 0
    assert torch.all(td["action"][rule | policy_brakes] == 0)
    assert torch.equal(td["acting"] == TTC_BRAKE, rule & ~policy_brakes)
    assert supervisor.interventions == int((rule & ~policy_brakes).sum()) > 0


def test_train_config_defaults_are_table_ii_and_overrides_are_checked():
    config = train_config("braking")
    assert (config.dqn.batch_size, config.dqn.gamma, config.dqn.eps_init, config.dqn.buffer_size) == \
        (32, 0.99, 0.7, 500_000)
    assert train_config("driving", {"dqn.gamma": "0.95"}).dqn.gamma == 0.95
    with pytest.raises(ValueError, match="unknown config key 'dqn.gama'"):
        train_config("driving", {"dqn.gama": "0.9"})
    with pytest.raises(ValueError, match=r"dqn.gamma must be in \[0, 1\]"):
        train_config("driving", {"dqn.gamma": "1.5"})


@pytest.mark.parametrize("task", ["braking", "driving", "highway", "multilane"])
def test_shipped_policies_load_and_say_what_made_them(task):
    from agents.learner.policies import task_config_of
    from mjdrive.configs import flatten, parse_overrides

    path = record(task).shipped
    assert path.parent == POLICY_DIR and path.stem.endswith("_ddqn_seed0")
    actor, policy = load_actor(path, task)
    assert (policy.task, policy.algo, policy.seed) == (task, "ddqn", 0)  # as the file is named
    assert policy.command.startswith(f"mjdrive train {task} --algo ddqn --seed 0")
    # the config its own command gives today made it: its budget, and the task as it stands
    commanded = train_config(task, parse_overrides([word for word in shlex.split(policy.command) if "=" in word]))
    assert policy.config["run.frames"] == commanded.run.frames
    assert flatten(task_config_of(policy)) == flatten(commanded.task)
    assert path.stat().st_size < 400_000
    size = len(policy.observation_names)
    td = actor(TensorDict({policy.observation_key: torch.rand(16, size) * 20}, [16]))
    assert td["action"].max() < policy.num_actions


def test_highway_policy_round_trip_and_its_observation_names_are_checked(tmp_path):
    from mjdrive.configs import flatten
    from mjdrive.tasks import HighwayTask

    config = train_config("highway")
    spec = HighwayTask.policy_spec(config.task)
    torch.manual_seed(0)
    network = q_network(spec.low, spec.high, 5, (8, 8))
    original = PolicyFile(task="highway", algo="dqn", observation_key="highway_observation",
                          observation_names=list(spec.names), low=list(spec.low), high=list(spec.high),
                          num_actions=5, hidden=[8, 8], state_dict=network.state_dict(), config=flatten(config),
                          command="test", seed=1, frames=0, episodes=0)
    original.save(tmp_path / "highway.pt")
    actor, _ = load_actor(tmp_path / "highway.pt", "highway")
    tables = TensorDict({"highway_observation": 10 * torch.randn(64, spec.size)}, [64])
    assert torch.equal(actor(tables.clone())["action_value"], actor_from_policy(original)(tables)["action_value"])
    original.observation_names = original.observation_names[::-1]  # a table in another order
    original.save(tmp_path / "shuffled.pt")
    with pytest.raises(CheckpointError, match="do not match its task config"):
        load_actor(tmp_path / "shuffled.pt", "highway")
