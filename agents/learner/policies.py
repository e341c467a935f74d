"""Trained policies as greedy torchrl actors, rebuilt from policy files and checked against
their task class (its policy keys, observation names and action count), without building a world."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from torchrl.modules import QValueActor

from agents.learner.checkpoints import CheckpointError, PolicyFile, load_policy_file
from agents.learner.networks import build_q_network, joined_vector_spec
from mjdrive.configs import from_flat
from mjdrive.tasks import TASKS, task_config
from mjdrive.tasks.base import ImageSpec, ObservationSpec

POLICY_DIR = Path(__file__).resolve().parents[2] / "policies"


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


def load_actor(path: str | Path, task: str) -> tuple[QValueActor, PolicyFile]:
    """Load the ``task`` policy at ``path``, checked against the task class: its policy keys, the
    names of its vector input and its action count, for the task config the file was trained in."""
    if task not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}, got {task!r}")
    task_class = TASKS[task][0]
    policy = load_policy_file(path, task=task, observation_key=task_class.policy_keys[0])
    config = task_config_of(policy)
    expected_keys = list(task_class.input_keys(config))
    if policy.input_keys != expected_keys:
        raise CheckpointError(f"{path}: input_keys {policy.input_keys}, expected {expected_keys}")
    specs = [task_class.policy_specs(config)[k] for k in expected_keys]
    names = list(joined_vector_spec(specs).names)  # the vector input: the whole observation, or what is beside an image
    if policy.observation_names != names:
        raise CheckpointError(f"{path}: observation_names {policy.observation_names} do not match its task "
                              f"config's {names}")
    actions = task_class.action_count(config)
    if policy.num_actions != actions:
        raise CheckpointError(f"{path}: {policy.num_actions} actions, its task config has {actions}")
    if len(specs) > 1 and policy.image_shape != list(specs[0].shape):
        raise CheckpointError(f"{path}: image {policy.image_shape} does not match its task config's {list(specs[0].shape)}")
    return actor_from_policy(policy), policy


def start_from_policy(actor: QValueActor, path: str | Path, task: str, network: str,
                      input_keys: tuple[str, ...]) -> PolicyFile:
    """Load the weights of the ``task`` policy file at ``path`` into ``actor``'s Q-network (of kind
    ``network``, reading ``input_keys``): training that starts from another run's policy. The file
    must be of the same task, network and inputs, its weights of the same shapes."""
    try:
        policy = load_policy_file(path, task=task)
    except CheckpointError as error:
        raise CheckpointError(f"run.init_policy: {error}") from None
    for name, have, want in (("network", policy.network, network), ("input_keys", policy.input_keys, list(input_keys))):
        if have != want:
            raise CheckpointError(f"run.init_policy {path}: {name} is {have!r}, this run's is {want!r}")
    try:
        actor.module[0].module.load_state_dict(policy.state_dict)
    except RuntimeError as error:
        raise CheckpointError(f"run.init_policy {path}: its weights do not fit this run's network: {error}") from None
    return policy


def task_config_of(policy: PolicyFile):
    """The task config the policy was trained with (from its file), so that it is evaluated with the
    same observation and action settings (heading preview, speed limit, steering bins, ...)."""
    flat = {k[len("task."):]: v for k, v in policy.config.items() if k.startswith("task.")}
    return from_flat(task_config(policy.task), flat)


@dataclass
class Policy:
    """What drives in an evaluation or a film: a greedy actor (None: uniform-random actions), the
    task config it acts in, and a label for tables and overlays."""

    task: str
    actor: object | None
    config: object
    label: str

    @classmethod
    def load(cls, task: str, path: str | Path) -> Policy:
        """The ``task`` policy file at ``path``, in the task config it was trained with."""
        path = Path(path)
        if not path.exists():
            raise CheckpointError(f"no {task} policy at {path}: train one with `mjdrive train {task}` "
                                  "and pass --checkpoint")
        actor, policy = load_actor(path, task)
        return cls(task, actor, task_config_of(policy), f"{policy.algo} seed {policy.seed} ({path.name})")

    @classmethod
    def uniform_random(cls, task: str, config=None) -> Policy:
        return cls(task, None, config if config is not None else task_config(task), "uniform random")

    def actor_for(self, env):
        """The actor to run in ``env``: the trained one, or uniform-random actions drawn per
        episode from its seed (:class:`EpisodeRandomPolicy`)."""
        if self.actor is not None:
            return self.actor
        return EpisodeRandomPolicy(int(env.action_spec.n), env.batch_size[0])


class EpisodeRandomPolicy(torch.nn.Module):
    """Uniform-random actions in ``[0, num_actions)`` for ``num_worlds`` worlds, each world's
    drawn from a generator seeded with its episode's seed (``begin_episode``, which
    :func:`~agents.evaluation.episodes.run_episodes` calls), so that an episode gets the same
    actions whichever world or worker process runs it."""

    def __init__(self, num_actions: int, num_worlds: int):
        super().__init__()
        self.num_actions = num_actions
        self.generators = [torch.Generator().manual_seed(world) for world in range(num_worlds)]

    def begin_episode(self, world: int, seed: int) -> None:
        self.generators[world].manual_seed(seed % 2**63)

    def forward(self, tensordict):
        actions = [torch.randint(self.num_actions, (), generator=g) for g in self.generators]
        tensordict.set("action", torch.stack(actions).reshape(tensordict.batch_size))
        return tensordict


class GuidePolicy:
    """pi_sub itself, the discretised pure-pursuit guide of the driving task, as a policy (a
    baseline): it acts on each world's task state through ``env.call("guide_action")``."""

    def __init__(self, env):
        self.env = env

    def __call__(self, td):
        td.set("action", torch.tensor(self.env.call("guide_action")))
        return td
