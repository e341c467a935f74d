"""Seed 003's Q-network against mjdrive's lighter default: gradient steps per second and greedy
latency per frame, on one CPU thread, measured in the same run.

A gradient step is what the trainer does per update: the online network on a batch of 32
frames, the target network on the next frames, backward, Adam. Latency is one greedy forward
pass on one frame. Rerun with:

    python scripts/bench_pixel_networks.py [--steps 30] [--frames 200]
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


def gradient_steps_per_second(network: torch.nn.Module, steps: int, batch: int = 32) -> float:
    optimiser = torch.optim.Adam(network.parameters(), lr=1e-3)
    images = torch.randint(0, 256, (batch, 1, 128, 128), dtype=torch.uint8)
    speeds = 10 * torch.rand(batch, 1)
    network.train()
    times = []
    for _ in range(steps + 3):  # the first few warm the allocator up
        start = time.perf_counter()
        with torch.no_grad():
            target = network(images, speeds).max(dim=-1).values
        loss = torch.nn.functional.smooth_l1_loss(network(images, speeds).max(dim=-1).values, target + 1.0)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        times.append(time.perf_counter() - start)
    return 1.0 / float(np.median(times[3:]))


def latency_ms(network: torch.nn.Module, frames: int) -> float:
    network.eval()
    image = torch.randint(0, 256, (1, 1, 128, 128), dtype=torch.uint8)
    speed = torch.full((1, 1), 8.0)
    times = []
    with torch.no_grad():
        for _ in range(frames + 5):
            start = time.perf_counter()
            network(image, speed).argmax(dim=-1)
            times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times[5:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--frames", type=int, default=200)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    specs = PixelTask.policy_specs(PixelConfig())
    inputs = [specs[OBSERVATION_KEY], specs[SPEED_KEY]]
    rows = {}
    for name in ("cnn_seed003", "cnn"):
        network = build_q_network(name, inputs, 13, (256, 32))
        rows[name] = (sum(p.numel() for p in network.parameters()), gradient_steps_per_second(network, args.steps),
                      latency_ms(network, args.frames))
    base = rows["cnn_seed003"]
    print("| network | parameters | gradient steps / s (batch 32) | ratio | greedy latency per frame (ms) |")
    print("|---|---|---|---|---|")
    for name, (parameters, rate, latency) in rows.items():
        print(f"| `{name}` | {parameters / 1e6:.2f}M | {rate:.1f} | {rate / base[1]:.2f} | {latency:.2f} |")


if __name__ == "__main__":
    main()
