"""Trained policies as greedy torchrl actors, rebuilt from policy files."""

from __future__ import annotations

from pathlib import Path

from torchrl.modules import QValueActor

from agents.checkpoints import CheckpointError, PolicyFile, load_policy_file
from agents.networks import q_network

# The observation each task's policy reads, in the order its network expects; None: the names
# follow the task config the policy was trained with (the highway tasks' tables).
OBSERVATIONS = {
    "braking": ("braking_observation", ["d_obs", "v", "coll"]),
    "driving": ("driving_observation", ["coll", "d", "phi"]),
    "highway": ("highway_observation", None),
    "multilane": ("multilane_observation", None),
}
NUM_ACTIONS = {"braking": 2, "driving": 5, "highway": 5, "multilane": 5}


def actor_from_policy(policy: PolicyFile) -> QValueActor:
    """A greedy ``QValueActor`` with the file's weights; it writes ``action``, ``action_value``
    and ``chosen_action_value``."""
    network = q_network(policy.low, policy.high, policy.num_actions, tuple(policy.hidden))
    try:
        network.load_state_dict(policy.state_dict)
    except RuntimeError as error:
        raise CheckpointError(f"weights do not fit the network they describe: {error}") from None
    actor = QValueActor(network, in_keys=[policy.observation_key], action_space="categorical")
    return actor.eval()


def load_actor(path: str | Path, task: str,
               observation_names: list[str] | None = None) -> tuple[QValueActor, PolicyFile]:
    """Load the ``task`` policy at ``path``, checked against that task's observation and
    action count (``observation_names`` overrides the default names, e.g. with v)."""
    if task not in OBSERVATIONS:
        raise ValueError(f"task must be one of {sorted(OBSERVATIONS)}, got {task!r}")
    key, names = OBSERVATIONS[task]
    policy = load_policy_file(path, task=task, observation_key=key,
                              observation_names=observation_names, num_actions=NUM_ACTIONS[task])
    if names is None:
        from mjdrive.tasks import TASKS

        names = list(TASKS[task][0].policy_spec(task_config_of(policy)).names)
        if policy.observation_names != names:
            raise CheckpointError(f"{path}: observation_names {policy.observation_names} do not match its "
                                  f"task config's {names}")
    elif observation_names is None and policy.observation_names[:len(names)] != names:
        raise CheckpointError(f"{path}: observation_names {policy.observation_names} do not start with {names}")
    return actor_from_policy(policy), policy


def task_config_of(policy: PolicyFile):
    """The task config the policy was trained with (from its file), so that it is evaluated with the
    same observation and action settings (heading preview, speed limit, turn steer, ...)."""
    from mjdrive.configs import from_flat
    from mjdrive.tasks import task_config

    flat = {k[len("task."):]: v for k, v in policy.config.items() if k.startswith("task.")}
    return from_flat(task_config(policy.task), flat)
