"""Q-networks: an MLP over one observation vector, scaled by its spec's bounds."""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP


class Scale(nn.Module):
    """(x - centre) / half_range per entry: fixed, and saved with the network's weights."""

    def __init__(self, centre: torch.Tensor, half_range: torch.Tensor):
        super().__init__()
        self.register_buffer("centre", centre)
        self.register_buffer("half_range", torch.clamp(half_range, min=1e-6))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.centre) / self.half_range


def q_network(low, high, num_actions: int, hidden: tuple[int, ...]) -> nn.Module:
    """Q(s, .) for observations bounded by ``low``/``high`` ((n,) each): (..., n) -> (..., num_actions).

    Inputs are centred on the middle of their bounds and divided by half their range.
    """
    low = torch.as_tensor(low, dtype=torch.float32)
    high = torch.as_tensor(high, dtype=torch.float32)
    half_range = (high - low) / 2
    mlp = MLP(in_features=low.numel(), out_features=num_actions, num_cells=list(hidden),
              activation_class=nn.ReLU)
    return nn.Sequential(Scale((high + low) / 2, half_range), mlp)
