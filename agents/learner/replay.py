"""Replay that dwells on the learner's departures from its guide.

DQfD (Hester et al., AAAI 2018) learns towards a demonstrator with a large-margin loss *and*
prioritised replay, which replays most the transitions its losses find wrong. torchrl's prioritised
sampler needs its compiled sum tree, which does not load against torch 2.13 here, so
:class:`GuideFocusedReplay` is a binary stand-in for that priority: a transition whose action
(the exploring policy's) differs from the task's guide action at its first state is one of the
learner's own mistakes, as DAgger (Ross et al., AISTATS 2011) collects them, and is stored a second
time in a buffer of such departures, from which a fixed share of every replayed batch is drawn.

Drawing states more often than they were visited changes how the network's errors are spread over
states, not the TD target of any one transition, so no importance weights are applied.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

ACTION_KEY = "action"


class GuideFocusedReplay:
    """Uniform replay of every transition, with ``round(share * batch_size)`` of each batch drawn
    from the transitions where ``action`` differs from ``guide_key`` (both action indices, shape
    (N,) or (N, 1)). Until that buffer holds a batch's share, batches are drawn from all transitions.
    Both buffers hold up to ``size`` transitions, so the replay may take up to twice uniform replay's memory.
    ``extend``, ``sample``, ``len``, ``state_dict`` and ``load_state_dict`` as a torchrl buffer."""

    def __init__(self, size: int, batch_size: int, share: float, guide_key: str, device: torch.device | str = "cpu"):
        if not 0.0 < share < 1.0:
            raise ValueError(f"GuideFocusedReplay share must lie in (0, 1), got {share}")
        self.all = TensorDictReplayBuffer(storage=LazyTensorStorage(size, device=device))
        self.departures = TensorDictReplayBuffer(storage=LazyTensorStorage(size, device=device))
        self.batch_size, self.guide_key = batch_size, guide_key
        self.focused = max(1, round(share * batch_size))

    def extend(self, transitions: TensorDictBase) -> None:
        """Store ``transitions`` (flat, (N,)); those that left the guide's action also as departures."""
        self.all.extend(transitions)
        action = transitions.get(ACTION_KEY).reshape(len(transitions), -1)[:, 0].long()
        guide = transitions.get(self.guide_key).reshape(len(transitions), -1)[:, 0].long()
        departed = action != guide
        if departed.any():
            self.departures.extend(transitions[departed])

    def sample(self) -> TensorDictBase:
        if len(self.departures) < self.focused:
            return self.all.sample(self.batch_size)
        return torch.cat([self.all.sample(self.batch_size - self.focused), self.departures.sample(self.focused)])

    def __len__(self) -> int:
        return len(self.all)

    def state_dict(self) -> dict:
        return {"all": self.all.state_dict(), "departures": self.departures.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.all.load_state_dict(state["all"])
        self.departures.load_state_dict(state["departures"])
