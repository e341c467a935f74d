"""Trained policies as greedy torchrl actors, rebuilt from policy files."""

from __future__ import annotations

from pathlib import Path

from torchrl.modules import QValueActor

from agents.checkpoints import CheckpointError, PolicyFile, load_policy_file
from agents.networks import build_q_network
from mjdrive.tasks import TASKS
from mjdrive.tasks.base import ImageSpec, ObservationSpec, policy_keys

# The observation each task's policy reads, in the order its network expects; None: the names
# follow the task config the policy was trained with (the highway tasks' tables).
OBSERVATIONS = {
    "braking": ("braking_observation", ["d_obs", "v", "coll"]),
    "driving": ("driving_observation", ["coll", "d", "phi"]),
    "highway": ("highway_observation", None),
    "multilane": ("multilane_observation", None),
    "pixels": ("pixels", ["v"]),
    "rays": ("rays_observation", ["ray_centre", "ray_left", "ray_right", "bearing", "distance"]),
}
NUM_ACTIONS = {"braking": 2, "driving": 5, "highway": 5, "multilane": 5, "rays": 3}  # pixels: its config's bins


def actor_from_policy(policy: PolicyFile) -> QValueActor:
    """A greedy ``QValueActor`` with the file's weights; it writes ``action``, ``action_value``
    and ``chosen_action_value``."""
    vector = ObservationSpec(tuple(policy.observation_names), tuple(policy.low), tuple(policy.high))
    specs = [vector] if policy.network == "mlp" else [ImageSpec(tuple(policy.image_shape)), vector]
    try:
        network = build_q_network(policy.network, specs, policy.num_actions, tuple(policy.hidden))
        network.load_state_dict(policy.state_dict)
    except (RuntimeError, ValueError) as error:
        raise CheckpointError(f"weights do not fit the network they describe: {error}") from None
    actor = QValueActor(network, in_keys=list(policy.input_keys), action_space="categorical")
    return actor.eval()


def load_actor(path: str | Path, task: str,
               observation_names: list[str] | None = None) -> tuple[QValueActor, PolicyFile]:
    """Load the ``task`` policy at ``path``, checked against that task's observation and
    action count (``observation_names`` overrides the default names, e.g. with v)."""
    if task not in OBSERVATIONS:
        raise ValueError(f"task must be one of {sorted(OBSERVATIONS)}, got {task!r}")
    key, names = OBSERVATIONS[task]
    policy = load_policy_file(path, task=task, observation_key=key,
                              observation_names=observation_names, num_actions=NUM_ACTIONS.get(task))
    if task == "pixels":
        _check_pixels(policy, path)
    expected_keys = list(policy_keys(TASKS[task][0]))
    if policy.input_keys != expected_keys:
        raise CheckpointError(f"{path}: input_keys {policy.input_keys}, expected {expected_keys}")
    if names is None:
        names = list(TASKS[task][0].policy_spec(task_config_of(policy)).names)
        if policy.observation_names != names:
            raise CheckpointError(f"{path}: observation_names {policy.observation_names} do not match its "
                                  f"task config's {names}")
    elif observation_names is None and policy.observation_names[:len(names)] != names:
        raise CheckpointError(f"{path}: observation_names {policy.observation_names} do not start with {names}")
    return actor_from_policy(policy), policy


def _check_pixels(policy: PolicyFile, path) -> None:
    """A pixel policy must act in its config's steering bins and read its config's image size."""
    config = task_config_of(policy)
    size = config.image_size
    if policy.num_actions != config.steering_bins or policy.image_shape != [1, size, size]:
        raise CheckpointError(f"{path}: {policy.num_actions} actions and image {policy.image_shape} do not match "
                              f"its task config's {config.steering_bins} bins and [1, {size}, {size}]")


def task_config_of(policy: PolicyFile):
    """The task config the policy was trained with (from its file), so that it is evaluated with the
    same observation and action settings (heading preview, speed limit, turn steer, ...)."""
    from mjdrive.configs import from_flat
    from mjdrive.tasks import task_config

    flat = {k[len("task."):]: v for k, v in policy.config.items() if k.startswith("task.")}
    return from_flat(task_config(policy.task), flat)
