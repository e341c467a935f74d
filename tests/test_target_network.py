"""The target network's updates (dqn.target_update_interval, dqn.target_tau): what one updater step after a
gradient step does to the target's weights."""

from dataclasses import replace

import pytest
import torch
from torchrl.data import Categorical

from agents.learner.config import DQNConfig
from agents.learner.dqn import (load_target_updater_state, make_actor, make_loss, make_target_updater,
                                target_updater_state)
from agents.registry import train_config
from mjdrive.tasks.base import ObservationSpec


def loss_and_updater_with_moved_online_weights(config: DQNConfig):
    """A DQN loss and its target updater, the online weights then moved by +1 from the target's (the
    updater makes the target a copy of the online network when it is built)."""
    torch.manual_seed(0)
    spec = ObservationSpec(("x",), (0.0,), (1.0,))
    loss = make_loss(make_actor([spec], ("obs",), Categorical(3), config), Categorical(3), config, "ddqn")
    updater = make_target_updater(loss, config)
    with torch.no_grad():
        for key in learned_keys(loss):
            loss.value_network_params[key].add_(1.0)
    online, target = flat(loss, loss.value_network_params), flat(loss, loss.target_value_network_params)
    assert torch.allclose(online - target, torch.ones_like(online))
    return loss, updater, online, target


def learned_keys(loss) -> list:
    """The online network's weights and biases (not its buffers: the observation scaling, a constant)."""
    return [key for key, value in loss.value_network_params.items(True, True) if value.requires_grad]


def flat(loss, params) -> torch.Tensor:
    return torch.cat([params[key].detach().reshape(-1).clone() for key in learned_keys(loss)])


def test_polyak_averaging_moves_the_target_tau_of_the_way_each_step():
    config = replace(DQNConfig(hidden=(8,)), target_tau=0.1, target_update_interval=1000)
    loss, updater, online, target = loss_and_updater_with_moved_online_weights(config)
    updater.step()
    assert torch.allclose(flat(loss, loss.target_value_network_params), 0.9 * target + 0.1 * online, atol=1e-6)
    updater.step()  # every step, not every target_update_interval steps
    assert torch.allclose(flat(loss, loss.target_value_network_params), 0.81 * target + 0.19 * online, atol=1e-6)


def test_hard_updates_copy_the_online_network_every_interval_and_not_between():
    config = replace(DQNConfig(hidden=(8,)), target_update_interval=3)
    loss, updater, online, target = loss_and_updater_with_moved_online_weights(config)
    updater.step()
    updater.step()
    assert torch.equal(flat(loss, loss.target_value_network_params), target)
    updater.step()
    assert torch.equal(flat(loss, loss.target_value_network_params), online)


def test_a_resumed_hard_updater_copies_on_the_step_the_uninterrupted_one_would():
    config = replace(DQNConfig(hidden=(8,)), target_update_interval=3)
    _, first_updater, _, _ = loss_and_updater_with_moved_online_weights(config)
    first_updater.step()
    first_updater.step()
    state = target_updater_state(first_updater)  # saved two steps after the last copy, as in state.pt
    resumed, updater, online, target = loss_and_updater_with_moved_online_weights(config)
    load_target_updater_state(updater, state)
    updater.step()  # the third step since the copy: a copy, not the first of three more
    assert torch.equal(flat(resumed, resumed.target_value_network_params), online)
    assert not torch.equal(online, target)


def test_target_tau_is_checked():
    with pytest.raises(ValueError, match="dqn.target_tau"):
        train_config("highway", {"dqn.target_tau": "1.5"})
