"""Q-networks: an MLP over one observation vector, and a CNN over a camera image and the speed.

``build_q_network(kind, ...)`` names each one: ``mlp`` (the vector tasks),
``cnn`` (the pixel task's default) and ``cnn_seed003`` (seed 003's network as
described). Both CNNs have seed 003's three convolution stages of 32, 64 and
64 filters, each followed by batch normalisation, and its fully connected
256 -> 32 -> actions (``hidden`` gives the widths). The paper gives no kernel
sizes; these are the Atari DQN's (8/4, 4/2, 3/1). ``cnn`` strides its third
stage by 2, which leaves a 6 x 6 map instead of 12 x 12: 0.67M parameters
instead of 2.44M, and 19.4 instead of 11.8 gradient steps per second on one
core of this machine (batch 32; docs/benchmarks.md).
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP

NETWORKS = ("mlp", "cnn", "cnn_seed003")
_THIRD_STRIDE = {"cnn": 2, "cnn_seed003": 1}


class Scale(nn.Module):
    """(x - centre) / half_range per entry: fixed, and saved with the network's weights."""

    def __init__(self, centre: torch.Tensor, half_range: torch.Tensor):
        super().__init__()
        self.register_buffer("centre", centre)
        self.register_buffer("half_range", torch.clamp(half_range, min=1e-6))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.centre) / self.half_range


def _scale(low, high) -> Scale:
    low = torch.as_tensor(low, dtype=torch.float32)
    high = torch.as_tensor(high, dtype=torch.float32)
    return Scale((high + low) / 2, (high - low) / 2)


def q_network(low, high, num_actions: int, hidden: tuple[int, ...]) -> nn.Module:
    """Q(s, .) for observations bounded by ``low``/``high`` ((n,) each): (..., n) -> (..., num_actions).

    Inputs are centred on the middle of their bounds and divided by half their range.
    """
    mlp = MLP(in_features=len(low), out_features=num_actions, num_cells=list(hidden), activation_class=nn.ReLU)
    return nn.Sequential(_scale(low, high), mlp)


class PixelQNetwork(nn.Module):
    """Q(image, speed, .): uint8 images (..., C, H, W) and speeds (..., 1) -> (..., num_actions).

    Pixels are divided by 255; the speed, scaled to [-1, 1] by its bounds, joins
    the flattened convolution features at the first fully connected layer
    (seed 003 VI.A: "these two signals are concatenated").
    """

    def __init__(self, image_shape: tuple[int, int, int], speed_low, speed_high, num_actions: int,
                 hidden: tuple[int, ...] = (256, 32), third_stride: int = 2):
        super().__init__()
        channels = image_shape[0]
        self.features = nn.Sequential(
            nn.Conv2d(channels, 32, 8, stride=4), nn.BatchNorm2d(32), nn.ReLU(),
            nn.Conv2d(32, 64, 4, stride=2), nn.BatchNorm2d(64), nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=third_stride), nn.BatchNorm2d(64), nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.features.eval()(torch.zeros(1, *image_shape)).shape[1]
        self.features.train()  # a new module is in train mode, as torch's are
        self.speed_scale = _scale(speed_low, speed_high)
        self.head = MLP(in_features=flat + len(speed_low), out_features=num_actions, num_cells=list(hidden),
                        activation_class=nn.ReLU)

    def forward(self, image: torch.Tensor, speed: torch.Tensor) -> torch.Tensor:
        batch = image.shape[:-3]
        pixels = image.reshape(-1, *image.shape[-3:]).float() / 255.0
        features = torch.cat([self.features(pixels), self.speed_scale(speed.reshape(pixels.shape[0], -1))], dim=-1)
        return self.head(features).reshape(*batch, -1)


def build_q_network(kind: str, specs: list, num_actions: int, hidden: tuple[int, ...]) -> nn.Module:
    """The Q-network ``kind`` (one of ``NETWORKS``) over the observation ``specs`` the policy
    reads: one vector spec for ``mlp``; an image spec and a speed spec for the CNNs."""
    if kind == "mlp":
        if len(specs) != 1 or not hasattr(specs[0], "low"):
            raise ValueError(f"the mlp network reads one observation vector, got {len(specs)} inputs")
        return q_network(specs[0].low, specs[0].high, num_actions, hidden)
    if kind in _THIRD_STRIDE:
        if len(specs) != 2 or not hasattr(specs[1], "low"):
            raise ValueError(f"the {kind} network reads an image and a speed vector, got {len(specs)} inputs")
        image, speed = specs
        return PixelQNetwork(tuple(image.shape), speed.low, speed.high, num_actions, hidden, _THIRD_STRIDE[kind])
    raise ValueError(f"dqn.network must be one of {NETWORKS}, got {kind!r}")
