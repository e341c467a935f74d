"""Q-networks: an MLP over one observation vector, and a CNN over a camera image and the speed.

``build_q_network(kind, ...)`` names each one: ``mlp`` (the vector tasks),
``cnn`` (the pixel task's default) and ``cnn_seed003`` (seed 003's network as
described). Both CNNs have seed 003's three convolution stages of 32, 64 and
64 filters, each followed by batch normalisation, and its fully connected
256 -> 32 -> actions (``hidden`` gives the widths). The paper gives no kernel
sizes; these are the Atari DQN's (8/4, 4/2, 3/1). ``cnn`` strides its third
stage by 2, which leaves a 6 x 6 map instead of 12 x 12: 0.67M parameters
instead of 2.44M, and 1.6-1.7x the gradient steps per second on one core
(batch 32; scripts/bench_pixel_networks.py, docs/benchmarks.md). ``cnn_seed003_branched`` is
seed 003's network with one fully connected head per junction command, the one
the command picks giving the Q-values: the branched architecture of conditional
imitation learning (Codevilla et al., "End-to-end driving via conditional
imitation learning", ICRA 2018), for the pixel task with ``task.command=true``.
"""

from __future__ import annotations

from contextlib import nullcontext

import torch
from torch import nn
from torchrl.modules import MLP

from mjdrive.tasks.base import ObservationSpec
from mjdrive.tasks.pixels import COMMANDS

# Each CNN: the stride of its third convolution stage, and whether it branches on the command.
_CNNS = {"cnn": (2, False), "cnn_seed003": (1, False), "cnn_seed003_branched": (1, True)}
NETWORKS = ("mlp", *_CNNS)
PRECISIONS = ("float32", "bfloat16")  # of the CNNs' convolutions during gradient steps
# Pixels a side the three stages need (8/4 -> 8, 4/2 -> 3, 3 -> 1): 4 * (2 * (3 - 1) + 4 - 1) + 8.
MIN_IMAGE_SIZE = 36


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


class RandomShift(nn.Module):
    """DrQ's image augmentation (Kostrikov et al., 2021): in train mode, each image of the batch
    is padded by ``pad`` pixels (edges repeated) and cropped back at a random offset, i.e.
    shifted by up to ``pad`` pixels each way; in eval mode, and with ``pad=0``, the identity.
    (N, C, H, W) float -> the same shape."""

    def __init__(self, pad: int):
        super().__init__()
        self.pad = pad

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        if not self.training or self.pad == 0:
            return images
        n, _, h, w = images.shape
        padded = nn.functional.pad(images, (self.pad,) * 4, mode="replicate")
        dx, dy = torch.randint(0, 2 * self.pad + 1, (2, n), device=images.device).tolist()
        return torch.stack([padded[i, :, dy[i]:dy[i] + h, dx[i]:dx[i] + w] for i in range(n)])


def joined_vector_spec(specs: list) -> ObservationSpec:
    """The vector specs among ``specs`` (not the images) as one: names, lows and highs in order."""
    vectors = [spec for spec in specs if hasattr(spec, "low")]
    return ObservationSpec(tuple(n for v in vectors for n in v.names), tuple(x for v in vectors for x in v.low),
                           tuple(x for v in vectors for x in v.high))


class PixelQNetwork(nn.Module):
    """Q(image, speed, [command], .): uint8 images (..., C, H, W) and the vectors beside them, the
    speed (..., 1) and, where the task gives it, the junction command (..., 4) -> (..., num_actions).

    Pixels are divided by 255; the vectors, joined and scaled to [-1, 1] by their bounds
    (``speed_low``/``speed_high`` cover all of them), join the flattened convolution
    features at the first fully connected layer (seed 003 VI.A: "these two signals
    are concatenated"). With ``branches`` > 1 the head gives ``branches`` sets of Q-values and
    the last ``branches`` vector entries, a one-hot command, pick one per sample.

    With ``channels_last=True`` the convolutions run on channels-last (NHWC) tensors, which oneDNN's
    CPU kernels take without reordering: the same function, measured 1.1-1.2x faster on one core
    (scripts/bench_pixel_networks.py), but summed in another order, so a seeded run does not train
    as it does in PyTorch's default NCHW layout (the fixed-seed learning test's run lands elsewhere);
    off by default for that reason (``dqn.channels_last``).
    With ``precision="bfloat16"`` the convolution stages of a network in training mode (the
    gradient steps) run under ``torch.autocast`` in bfloat16, the weights, the fully connected
    head and the Q-values staying float32: mixed precision, as GPU training uses it, here for
    CPUs with bfloat16 instructions. Acting (eval mode) and policy files stay float32.
    """

    def __init__(self, image_shape: tuple[int, int, int], speed_low, speed_high, num_actions: int,
                 hidden: tuple[int, ...] = (256, 32), third_stride: int = 2, random_shift: int = 0,
                 branches: int = 1, channels_last: bool = False, precision: str = "float32"):
        super().__init__()
        if precision not in PRECISIONS:
            raise ValueError(f"dqn.precision must be one of {PRECISIONS}, got {precision!r}")
        channels = image_shape[0]
        if min(image_shape[1:]) < MIN_IMAGE_SIZE:
            raise ValueError(f"the pixel Q-networks need images of at least {MIN_IMAGE_SIZE} x {MIN_IMAGE_SIZE} "
                             f"pixels (task.image_size >= {MIN_IMAGE_SIZE}), got {tuple(image_shape[1:])}")
        self.augment = RandomShift(random_shift)
        self.features = nn.Sequential(
            nn.Conv2d(channels, 32, 8, stride=4), nn.BatchNorm2d(32), nn.ReLU(),
            nn.Conv2d(32, 64, 4, stride=2), nn.BatchNorm2d(64), nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=third_stride), nn.BatchNorm2d(64), nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.features.eval()(torch.zeros(1, *image_shape)).shape[1]
        self.features.train()  # a new module is in train mode, as torch's are
        self.memory_format = torch.channels_last if channels_last else torch.contiguous_format
        self.features.to(memory_format=self.memory_format)
        self.learning_dtype = getattr(torch, precision)
        self.speed_scale = _scale(speed_low, speed_high)
        self.branches, self.num_actions = branches, num_actions
        self.head = MLP(in_features=flat + len(speed_low), out_features=num_actions * branches,
                        num_cells=list(hidden), activation_class=nn.ReLU)

    def forward(self, image: torch.Tensor, *vectors: torch.Tensor) -> torch.Tensor:
        batch = image.shape[:-3]
        pixels = image.reshape(-1, *image.shape[-3:]).float() / 255.0
        beside = torch.cat([v.reshape(pixels.shape[0], -1) for v in vectors], dim=-1)
        pixels = self.augment(pixels).contiguous(memory_format=self.memory_format)
        mixed = self.training and self.learning_dtype != torch.float32
        with torch.autocast(pixels.device.type, dtype=self.learning_dtype) if mixed else nullcontext():
            seen = self.features(pixels)
        features = torch.cat([seen.float(), self.speed_scale(beside)], dim=-1)
        values = self.head(features)
        if self.branches > 1:  # (N, branches, actions), weighted by the one-hot command: its branch
            command = beside[:, -self.branches:]
            values = (values.reshape(-1, self.branches, self.num_actions) * command.unsqueeze(-1)).sum(dim=1)
        return values.reshape(*batch, -1)


def build_q_network(kind: str, specs: list, num_actions: int, hidden: tuple[int, ...],
                    random_shift: int = 0, channels_last: bool = False, precision: str = "float32") -> nn.Module:
    """The Q-network ``kind`` (one of ``NETWORKS``) over the observation ``specs`` the policy
    reads: one vector spec for ``mlp``; an image spec and the vector specs beside it for the CNNs,
    whose images are shifted by up to ``random_shift`` pixels while learning (:class:`RandomShift`)
    and whose convolutions run channels-last where ``channels_last`` is set, in ``precision``
    while learning (:class:`PixelQNetwork`)."""
    if kind == "mlp":
        if len(specs) != 1 or not hasattr(specs[0], "low"):
            raise ValueError(f"the mlp network reads one observation vector, got {len(specs)} inputs")
        return q_network(specs[0].low, specs[0].high, num_actions, hidden)
    if kind in _CNNS:
        if len(specs) < 2 or hasattr(specs[0], "low") or not all(hasattr(s, "low") for s in specs[1:]):
            raise ValueError(f"the {kind} network reads an image and the vectors beside it, got {len(specs)} inputs")
        image, speed = specs[0], joined_vector_spec(specs[1:])
        third_stride, branched = _CNNS[kind]
        if branched and tuple(speed.names[-len(COMMANDS):]) != COMMANDS:
            raise ValueError(f"the {kind} network branches on the junction command, its last input "
                             f"(task.command=true); got inputs {list(speed.names)}")
        return PixelQNetwork(tuple(image.shape), speed.low, speed.high, num_actions, hidden, third_stride,
                             random_shift, len(COMMANDS) if branched else 1, channels_last, precision)
    raise ValueError(f"dqn.network must be one of {NETWORKS}, got {kind!r}")
