"""DQN and Double DQN from torchrl's parts, one builder each.

The builders keep torchrl's names: ``QValueActor`` over a Q-network,
``EGreedyModule`` for exploration (or seed 001's softmax sampling), ``DQNLoss`` (delayed target; Double DQN
picks the next action with the online network) with its value estimator's
gamma set explicitly, a ``HardUpdate`` of the target network (or Polyak averaging, ``SoftUpdate``), and a uniform
``TensorDictReplayBuffer`` over ``LazyTensorStorage``, fed n-step transitions by
:class:`NStepReturns` (torchrl's ``MultiStepTransform``) when ``n_steps`` > 1, and, for a
task with a guide, DQfD's large-margin loss towards the guide's actions (:func:`guide_margin_loss`).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.transforms import MultiStepTransform
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate

from agents.learner.config import ALGORITHMS, DQNConfig
from agents.learner.networks import build_q_network


def make_actor(specs: list, keys: tuple[str, ...], action_spec, config: DQNConfig,
               prefix: str = "") -> QValueActor:
    """Greedy ``QValueActor`` of network ``config.network`` reading ``keys`` (whose task specs
    are ``specs``); its outputs are ``{prefix}action``, ``{prefix}action_value`` and
    ``{prefix}chosen_action_value``."""
    network = build_q_network(config.network, specs, int(action_spec.n), config.hidden, config.random_shift,
                              channels_last=config.channels_last, precision=config.precision)
    per_sample = Categorical(int(action_spec.n))  # the actor's spec excludes the batch shape
    return QValueActor(network, in_keys=list(keys), spec=per_sample,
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


class SoftmaxSampling(TensorDictModuleBase):
    """Seed 001's exploration: the action drawn with probabilities softmax(temperature * Q).

    Its Kivy agent draws from ``softmax(Q * 100)``: the higher the temperature, the
    greedier. Under deterministic exploration (evaluation) the greedy action stays.
    It has no epsilon (``eps`` is NaN, for the logs).
    """

    def __init__(self, temperature: float, action_key: str = "action", action_value_key: str = "action_value"):
        super().__init__()
        self.in_keys, self.out_keys = [action_value_key], [action_key]
        self.action_key, self.action_value_key = action_key, action_value_key
        self.temperature = temperature
        self.register_buffer("eps", torch.tensor(float("nan")))

    def step(self, frames: int = 1) -> None:
        """Nothing decays."""

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if exploration_type() not in (ExplorationType.RANDOM, None):
            return tensordict
        values = tensordict.get(self.action_value_key)
        probabilities = torch.softmax(self.temperature * values, dim=-1)
        action = torch.multinomial(probabilities.reshape(-1, values.shape[-1]), 1).reshape(values.shape[:-1])
        tensordict.set(self.action_key, action.to(tensordict.get(self.action_key).dtype))
        return tensordict


def make_exploration(action_spec, config: DQNConfig) -> EGreedyModule | SoftmaxSampling:
    """Epsilon-greedy from ``eps_init`` to ``eps_end``: linear over ``eps_decay_frames``, or
    exponential at ``eps_decay_rate`` per frame when that is set; or, with
    ``exploration='softmax'``, :class:`SoftmaxSampling` at ``softmax_temperature``."""
    if config.exploration == "softmax":
        return SoftmaxSampling(config.softmax_temperature)
    if config.eps_decay_rate > 0:
        return ExponentialEGreedy(action_spec, config.eps_init, config.eps_end, config.eps_decay_rate)
    return EGreedyModule(action_spec, eps_init=config.eps_init, eps_end=config.eps_end,
                         annealing_num_steps=config.eps_decay_frames)


def make_policy(actor: QValueActor, exploration: EGreedyModule | SoftmaxSampling) -> TensorDictSequential:
    return TensorDictSequential(actor, exploration)


def make_loss(actor: QValueActor, action_spec, config: DQNConfig, algo: str) -> DQNLoss:
    """``DQNLoss`` with a delayed target; ``algo='ddqn'`` is Double DQN (van Hasselt et al., 2016)."""
    if algo not in ALGORITHMS:
        raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
    loss = DQNLoss(actor, loss_function=config.loss, delay_value=True, double_dqn=algo == "ddqn",
                   action_space=action_spec)
    loss.make_value_estimator(gamma=config.gamma)  # without this call gamma would be torchrl's default
    return loss


GUIDE_ACTION_KEY = "guide_action"  # a replayed transition's guide action at its first state (an index, as float)


def guide_margin_loss(actor: QValueActor, batch: TensorDictBase, margin: float) -> torch.Tensor:
    """DQfD's large-margin loss (Hester et al., AAAI 2018, J_E) towards the guide's actions, mean
    over ``batch``: max_a [Q(s, a) + margin x (a != a_guide)] - Q(s, a_guide), zero only where the
    guide's action leads every other by ``margin``. ``batch[GUIDE_ACTION_KEY]`` holds a_guide."""
    values = actor(batch.select(*actor.in_keys).clone(False)).get(actor.action_value_key)  # (B, actions)
    guide = batch.get(GUIDE_ACTION_KEY).long().reshape(-1, 1)
    margins = torch.full_like(values, margin).scatter(-1, guide, 0.0)
    return ((values + margins).max(dim=-1).values - values.gather(-1, guide).squeeze(-1)).mean()


def make_target_updater(loss: DQNLoss, config: DQNConfig) -> HardUpdate | SoftUpdate:
    """What ``step()`` after each gradient step does to ``loss``'s target network: copy the online
    network every ``config.target_update_interval`` steps, or with ``config.target_tau`` > 0 move it
    that fraction of the way to the online network every step (Polyak averaging, as in DDPG)."""
    if config.target_tau > 0:
        return SoftUpdate(loss, tau=config.target_tau)
    return HardUpdate(loss, value_network_update_interval=config.target_update_interval)


def target_updater_state(updater: HardUpdate | SoftUpdate) -> dict:
    """What a resumed run needs to sync its target on the same steps: the hard updater's steps since its
    last copy (Polyak averaging keeps no count)."""
    return {"steps_since_copy": updater.counter if isinstance(updater, HardUpdate) else 0}


def load_target_updater_state(updater: HardUpdate | SoftUpdate, state: dict) -> None:
    """Restore what :func:`target_updater_state` saved."""
    if isinstance(updater, HardUpdate):
        updater.counter = int(state["steps_since_copy"])


def make_buffer(config: DQNConfig, device: torch.device | str = "cpu") -> TensorDictReplayBuffer:
    """Uniform replay with its storage on ``device`` (torchrl's compiled prioritised sampler does
    not load against torch 2.13)."""
    return TensorDictReplayBuffer(storage=LazyTensorStorage(config.buffer_size, device=device),
                                  batch_size=config.batch_size)


def make_optimizer(loss: DQNLoss, config: DQNConfig) -> torch.optim.Optimizer:
    return torch.optim.Adam(loss.parameters(), lr=config.lr)


class NStepReturns:
    """Collected batches (worlds x time) as n-step transitions: torchrl's ``MultiStepTransform``,
    with the episode's end carried to the transition that looks ahead to it.

    Each transition's ("next", "reward") becomes the discounted sum of its next ``n_steps``
    rewards (fewer where the episode ends first), ("next", obs) the observation after them, and
    "steps_to_next_obs" their count k, by which DQNLoss's value estimator discounts: gamma**k.
    MultiStepTransform leaves the done flags at step t, so a transition whose window ends in a
    crash would bootstrap from the crash's final observation; here ("next", "terminated") and
    ("next", "done") are those of the window's last step. It keeps the last ``n_steps`` steps of
    each batch until the next one arrives, so batches must come from the same worlds, in order.
    """

    _END_KEYS = ("done", "terminated", "truncated")

    def __init__(self, n_steps: int, gamma: float):
        self.transform = MultiStepTransform(n_steps=n_steps, gamma=gamma)

    def __call__(self, batch: TensorDictBase) -> TensorDictBase | None:
        """The n-step transitions ready from ``batch`` (worlds x time), flat; None until one is."""
        batch = batch.clone(False)
        for key in self._END_KEYS:  # copies that the transform moves to the window's end with the observation
            batch.set(("next", f"window_{key}"), batch.get(("next", key)).clone())
        out = self.transform.inv(batch)
        if out is None:
            return None
        for key in self._END_KEYS:
            out.set(("next", key), out.get(("next", f"window_{key}")))
            del out["next", f"window_{key}"]
        return out.reshape(-1)
