"""DQN and Double DQN from torchrl's parts, one builder each.

The builders keep torchrl's names: ``QValueActor`` over a Q-network,
``EGreedyModule`` for exploration, ``DQNLoss`` (delayed target; Double DQN
picks the next action with the online network) with its value estimator's
gamma set explicitly, a ``HardUpdate`` of the target network, and a uniform
``TensorDictReplayBuffer`` over ``LazyTensorStorage``.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictSequential
from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate

from agents.config import ALGORITHMS, DQNConfig
from agents.networks import q_network


def make_actor(spec, observation_key: str, action_spec, hidden: tuple[int, ...], prefix: str = "") -> QValueActor:
    """Greedy ``QValueActor`` reading ``observation_key``; its outputs are ``{prefix}action``,
    ``{prefix}action_value`` and ``{prefix}chosen_action_value``."""
    network = q_network(spec.low, spec.high, int(action_spec.n), hidden)
    per_sample = Categorical(int(action_spec.n))  # the actor's spec excludes the batch shape
    return QValueActor(network, in_keys=[observation_key], spec=per_sample,
                       action_key=f"{prefix}action", action_value_key=f"{prefix}action_value",
                       chosen_action_value_key=f"{prefix}chosen_action_value")


class ExponentialEGreedy(EGreedyModule):
    """Epsilon-greedy whose epsilon is multiplied by ``rate`` each frame, down to ``eps_end``
    (seed 004: from 0.9 by 0.9992)."""

    def __init__(self, spec, eps_init: float, eps_end: float, rate: float):
        super().__init__(spec, eps_init=eps_init, eps_end=eps_end, annealing_num_steps=1)
        self.rate = rate

    def step(self, frames: int = 1) -> None:
        self.eps.data.copy_(torch.maximum(self.eps_end, self.eps * self.rate ** frames))


def make_exploration(action_spec, config: DQNConfig) -> EGreedyModule:
    """Epsilon-greedy from ``eps_init`` to ``eps_end``: linear over ``eps_decay_frames``, or
    exponential at ``eps_decay_rate`` per frame when that is set."""
    if config.eps_decay_rate > 0:
        return ExponentialEGreedy(action_spec, config.eps_init, config.eps_end, config.eps_decay_rate)
    return EGreedyModule(action_spec, eps_init=config.eps_init, eps_end=config.eps_end,
                         annealing_num_steps=config.eps_decay_frames)


def make_policy(actor: QValueActor, exploration: EGreedyModule) -> TensorDictSequential:
    return TensorDictSequential(actor, exploration)


def make_loss(actor: QValueActor, action_spec, config: DQNConfig, algo: str) -> DQNLoss:
    """``DQNLoss`` with a delayed target; ``algo='ddqn'`` is Double DQN (van Hasselt et al., 2016)."""
    if algo not in ALGORITHMS:
        raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
    loss = DQNLoss(actor, loss_function=config.loss, delay_value=True, double_dqn=algo == "ddqn",
                   action_space=action_spec)
    loss.make_value_estimator(gamma=config.gamma)  # without this call gamma would be torchrl's default
    return loss


def make_target_updater(loss: DQNLoss, config: DQNConfig) -> HardUpdate:
    return HardUpdate(loss, value_network_update_interval=config.target_update_interval)


def make_buffer(config: DQNConfig) -> TensorDictReplayBuffer:
    """Uniform replay (torchrl's compiled prioritised sampler does not load against torch 2.13)."""
    return TensorDictReplayBuffer(storage=LazyTensorStorage(config.buffer_size), batch_size=config.batch_size)


def make_optimizer(loss: DQNLoss, config: DQNConfig) -> torch.optim.Optimizer:
    return torch.optim.Adam(loss.parameters(), lr=config.lr)
