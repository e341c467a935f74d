"""Replay that dwells on the learner's departures from its guide (dqn.guide_replay_share)."""

import pytest
import torch
from tensordict import TensorDict

from agents.learner.dqn import GUIDE_ACTION_KEY
from agents.learner.replay import GuideFocusedReplay
from agents.learner.train import train


def transitions(actions, guides):
    """Flat transitions whose "id" says which one each is."""
    count = len(actions)
    return TensorDict({"action": torch.tensor(actions), GUIDE_ACTION_KEY: torch.tensor(guides, dtype=torch.float32),
                       "id": torch.arange(count)}, batch_size=[count])


def test_the_departures_from_the_guide_fill_their_share_of_every_batch():
    torch.manual_seed(0)
    replay = GuideFocusedReplay(size=1000, batch_size=8, share=0.5, guide_key=GUIDE_ACTION_KEY)
    # 100 transitions, the guide's action left at every tenth (indices 0, 10, ..., 90)
    actions = [1 if i % 10 == 0 else 0 for i in range(100)]
    replay.extend(transitions(actions, [0] * 100))
    assert len(replay) == 100
    assert sorted(replay.departures.sample(100)["id"].unique().tolist()) == list(range(0, 100, 10))
    for _ in range(20):
        batch = replay.sample()
        assert batch.batch_size == torch.Size([8])
        departed = (batch["action"] != batch[GUIDE_ACTION_KEY].long()).sum()
        assert departed >= 4  # the share of 8, at least; uniform replay would give 0.8 a batch


def test_until_the_departures_fill_a_share_batches_are_drawn_from_all_transitions():
    torch.manual_seed(0)
    replay = GuideFocusedReplay(size=1000, batch_size=8, share=0.5, guide_key=GUIDE_ACTION_KEY)
    replay.extend(transitions([1, 0, 0, 0, 0, 0, 0, 0, 0, 0], [0] * 10))  # one departure, a share is four
    indices = torch.cat([replay.sample()["id"] for _ in range(50)])
    assert set(indices.tolist()) == set(range(10))
    assert (indices == 0).float().mean() < 0.25  # about 1 in 10, as uniform replay draws it


def test_the_focused_replay_state_restores_both_buffers():
    replay = GuideFocusedReplay(size=100, batch_size=4, share=0.25, guide_key=GUIDE_ACTION_KEY)
    replay.extend(transitions([2, 0, 0, 2, 1], [0, 0, 0, 0, 1]))
    restored = GuideFocusedReplay(size=100, batch_size=4, share=0.25, guide_key=GUIDE_ACTION_KEY)
    restored.extend(transitions([0], [0]))  # to be replaced by the saved state
    restored.load_state_dict(replay.state_dict())
    assert len(restored) == 5
    assert sorted(restored.departures.sample(50)["id"].unique().tolist()) == [0, 3]


def test_a_share_outside_its_range_and_a_task_without_guide_actions_are_refused_naming_the_field(tmp_path):
    with pytest.raises(ValueError, match="dqn.guide_replay_share"):
        train("rays", "dqn", 0, tmp_path / "share", {"dqn.guide_replay_share": "1.0", "run.frames": "8"})
    with pytest.raises(ValueError, match="dqn.guide_replay_share must be 0 for braking"):
        train("braking", "dqn", 0, tmp_path / "braking", {"dqn.guide_replay_share": "0.25", "run.frames": "8"})
