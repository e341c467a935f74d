"""DQfD's large-margin loss towards a task's guide actions (dqn.guide_margin_weight)."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Categorical

from agents.learner.config import DQNConfig
from agents.learner.dqn import GUIDE_ACTION_KEY, guide_margin_loss, make_actor, make_loss
from agents.learner.train import train
from mjdrive.tasks.base import ObservationSpec

SPEC = ObservationSpec(("x",), (-1.0,), (1.0,))


class FixedValues(torch.nn.Module):
    """Q-values that are the input itself (the observation is the action values)."""

    def forward(self, x):
        return x


def test_the_margin_loss_is_how_far_the_guides_action_falls_short_of_leading_by_the_margin():
    actor = make_actor([SPEC], ("obs",), Categorical(3), DQNConfig(hidden=(4,)))
    actor.module[0].module = FixedValues()  # the Q-network reads its input as the Q-values
    values = torch.tensor([[1.0, 0.0, 0.0],    # the guide's 0 leads by 1.0 >= 0.8: no loss
                           [1.0, 0.5, 0.0],    # leads by 0.5: 0.3 short
                           [0.0, 1.0, 0.2]])   # trails 1.0 by 1.0: 1.8 short
    batch = TensorDict({"obs": values, GUIDE_ACTION_KEY: torch.tensor([0.0, 0.0, 0.0])}, [3])
    loss = guide_margin_loss(actor, batch, margin=0.8)
    assert loss.item() == pytest.approx((0.0 + 0.3 + 1.8) / 3)
    assert GUIDE_ACTION_KEY in batch.keys() and "action_value" not in batch.keys()  # the batch is not written


def test_descending_the_margin_loss_makes_the_guides_action_the_greedy_one():
    torch.manual_seed(0)
    config = DQNConfig(hidden=(16,), lr=1e-2)
    actor = make_actor([SPEC], ("obs",), Categorical(3), config)
    loss_module = make_loss(actor, Categorical(3), config, "dqn")  # the Learner's setting: the loss owns the weights
    optimizer = torch.optim.Adam(loss_module.parameters(), lr=1e-2)
    x = torch.linspace(-1.0, 1.0, 64)[:, None]
    guide = (x[:, 0] > 0.3).float() * 2 + ((x[:, 0] > -0.3) & (x[:, 0] <= 0.3)).float()  # 0, 1, 2 by x's third
    batch = TensorDict({"obs": x, GUIDE_ACTION_KEY: guide}, [64])
    greedy_before = actor(batch.select("obs").clone())["action_value"].argmax(-1)
    for _ in range(300):
        optimizer.zero_grad()
        guide_margin_loss(actor, batch, margin=0.8).backward()
        optimizer.step()
    greedy = actor(batch.select("obs").clone())["action_value"].argmax(-1)
    assert (greedy_before == guide.long()).float().mean() < 0.7
    assert (greedy == guide.long()).float().mean() > 0.95


def test_a_margin_loss_for_a_task_without_guide_actions_is_refused_naming_the_field(tmp_path):
    with pytest.raises(ValueError, match="dqn.guide_margin_weight"):
        train("braking", "dqn", 0, tmp_path / "run", {"dqn.guide_margin_weight": "1.0", "run.frames": "8"})
