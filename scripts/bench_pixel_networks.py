"""The pixel Q-networks per camera input: gradient steps per second and greedy latency per
frame, on one CPU thread and on each other device asked for, measured in the same run.

Each row is a network over one camera input: seed 003's (128 x 128 grayscale) and the
smaller ones the pixel task offers (``task.image_size``, ``task.image``, ``task.frame_stack``),
with its convolutions in PyTorch's default NCHW memory layout or channels-last (NHWC,
``dqn.channels_last``), and learning in float32 or in bfloat16 mixed precision
(``dqn.precision``; fast only on CPUs with bfloat16 instructions, which the output says).
A gradient step is what the trainer does per update: the online network on a batch of 32
frames, the target network on the next frames, backward, Adam. Latency is one greedy forward
pass on one frame (acting is float32 whatever the precision, so a bfloat16 row's latency is its
float32 row's pass again). The ratio is against seed 003's network at its own input, NCHW, on the
CPU in the same run. On a GPU machine, ``--devices cpu cuda`` gives the learner's speed-up from
``--device cuda``. Rerun with:

    python scripts/bench_pixel_networks.py [--steps 30] [--frames 200] [--repeats 3] [--devices cpu cuda]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

import mjdrive  # noqa: F401
from agents.learner.networks import build_q_network
from mjdrive.tasks import PixelConfig, PixelTask
from mjdrive.tasks.pixels import OBSERVATION_KEY, SPEED_KEY


def _synchronise(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


# (network, memory layout of its convolutions, their precision while learning, camera input as
# PixelConfig fields): seed 003's network at its input, NCHW, float32 first, the ratios' base (the
# trainer's default); dqn.channels_last=true trains channels-last (NHWC), dqn.precision=bfloat16
# in bfloat16 mixed precision.
ROWS = (
    ("cnn_seed003", "NCHW", "float32", {}),
    ("cnn_seed003", "NHWC", "float32", {}),
    ("cnn_seed003", "NHWC", "bfloat16", {}),
    ("cnn", "NCHW", "float32", {}),
    ("cnn", "NHWC", "float32", {}),
    ("cnn", "NHWC", "bfloat16", {}),
    ("cnn_seed003", "NHWC", "float32", {"image_size": 64}),
    ("cnn_seed003", "NHWC", "float32", {"image_size": 64, "image": "masks", "frame_stack": 2}),
    ("cnn_seed003", "NHWC", "bfloat16", {"image_size": 64, "image": "masks", "frame_stack": 2}),
    ("cnn_seed003", "NHWC", "float32", {"image_size": 64, "image": "masks_depth", "frame_stack": 2}),
)


def cpu_bfloat16() -> str:
    """Whether oneDNN finds bfloat16 instructions on this CPU (without them bfloat16 is emulated, slowly)."""
    try:
        return "yes" if torch.ops.mkldnn._is_mkldnn_bf16_supported() else "no"
    except (AttributeError, RuntimeError):  # a private check that a later PyTorch may drop
        return "unknown"


def gradient_steps_per_second(network: torch.nn.Module, image_shape: tuple[int, ...], steps: int,
                              device: torch.device, batch: int = 32) -> float:
    optimiser = torch.optim.Adam(network.parameters(), lr=1e-3)
    images = torch.randint(0, 256, (batch, *image_shape), dtype=torch.uint8, device=device)
    speeds = 10 * torch.rand(batch, 1, device=device)
    network.train()
    times = []
    for _ in range(steps + 3):  # the first few warm the allocator up
        _synchronise(device)
        start = time.perf_counter()
        with torch.no_grad():
            target = network(images, speeds).max(dim=-1).values
        loss = torch.nn.functional.smooth_l1_loss(network(images, speeds).max(dim=-1).values, target + 1.0)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        _synchronise(device)
        times.append(time.perf_counter() - start)
    return 1.0 / float(np.median(times[3:]))


def latency_ms(network: torch.nn.Module, image_shape: tuple[int, ...], frames: int, device: torch.device) -> float:
    network.eval()
    image = torch.randint(0, 256, (1, *image_shape), dtype=torch.uint8, device=device)
    speed = torch.full((1, 1), 8.0, device=device)
    times = []
    with torch.no_grad():
        for _ in range(frames + 5):
            _synchronise(device)
            start = time.perf_counter()
            network(image, speed).argmax(dim=-1).cpu()  # the action goes back to the CPU worlds
            times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times[5:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3, help="measurements of each case, in turn")
    parser.add_argument("--devices", nargs="+", default=["cpu"], help="torch devices (default cpu)")
    args = parser.parse_args()
    if "cpu" not in args.devices:
        parser.error("--devices must include cpu: the ratios are against it")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    cases = {}
    for device_name in args.devices:
        device = torch.device(device_name)
        for name, layout, precision, camera in ROWS:
            specs = PixelTask.policy_specs(PixelConfig(**camera))
            shape = tuple(specs[OBSERVATION_KEY].shape)
            network = build_q_network(name, [specs[OBSERVATION_KEY], specs[SPEED_KEY]], 13, (256, 32),
                                      channels_last=layout == "NHWC", precision=precision).to(device)
            label = ", ".join(f"{k}={v}" for k, v in camera.items()) or "seed 003: gray, 128"
            cases[(name, layout, precision, label, device_name)] = (network, shape, device)
    # Each case is measured --repeats times in turn, so that a machine whose speed drifts
    # slows every case alike; the row gives the median over the repeats.
    rates = {key: [] for key in cases}
    for _ in range(args.repeats):
        for key, (network, shape, device) in cases.items():
            rates[key].append(gradient_steps_per_second(network, shape, args.steps, device))
    base_rates = np.array(rates[next(iter(cases))])
    base = float(np.median(base_rates))
    print(f"CPU bfloat16 instructions: {cpu_bfloat16()}")
    print("| network | layout | precision | camera input | image (C, H, W) | device | parameters "
          "| gradient steps / s (batch 32) | ratio (lowest-highest round) | greedy latency per frame (ms) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for key, (network, shape, device) in cases.items():
        name, layout, precision, label, device_name = key
        rate, parameters = float(np.median(rates[key])), sum(p.numel() for p in network.parameters())
        paired = np.array(rates[key]) / base_rates  # each repeat against the base measured in the same round
        print(f"| `{name}` | {layout} | {precision} | {label} | {shape} | {device_name} | {parameters / 1e6:.2f}M "
              f"| {rate:.1f} | {rate / base:.2f} ({paired.min():.2f}-{paired.max():.2f}) "
              f"| {latency_ms(network, shape, args.frames, device):.2f} |")
    print(f"Rerun: python scripts/bench_pixel_networks.py --steps {args.steps} --frames {args.frames} "
          f"--repeats {args.repeats} --devices {' '.join(args.devices)}")


if __name__ == "__main__":
    main()
