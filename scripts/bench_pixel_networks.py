"""Seed 003's Q-network against mjdrive's lighter default: gradient steps per second and greedy
latency per frame, on one CPU thread and on each other device asked for, measured in the same run.

A gradient step is what the trainer does per update: the online network on a batch of 32
frames, the target network on the next frames, backward, Adam. Latency is one greedy forward
pass on one frame. The ratio is against seed 003's network on the CPU in the same run. On a
GPU machine, ``--devices cpu cuda`` gives the learner's speed-up from ``--device cuda``. Rerun with:

    python scripts/bench_pixel_networks.py [--steps 30] [--frames 200] [--devices cpu cuda]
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


def gradient_steps_per_second(network: torch.nn.Module, steps: int, device: torch.device, batch: int = 32) -> float:
    optimiser = torch.optim.Adam(network.parameters(), lr=1e-3)
    images = torch.randint(0, 256, (batch, 1, 128, 128), dtype=torch.uint8, device=device)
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


def latency_ms(network: torch.nn.Module, frames: int, device: torch.device) -> float:
    network.eval()
    image = torch.randint(0, 256, (1, 1, 128, 128), dtype=torch.uint8, device=device)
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
    parser.add_argument("--devices", nargs="+", default=["cpu"], help="torch devices (default cpu)")
    args = parser.parse_args()
    if "cpu" not in args.devices:
        parser.error("--devices must include cpu: the ratios are against it")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    specs = PixelTask.policy_specs(PixelConfig())
    inputs = [specs[OBSERVATION_KEY], specs[SPEED_KEY]]
    rows = {}
    for device_name in args.devices:
        device = torch.device(device_name)
        for name in ("cnn_seed003", "cnn"):
            network = build_q_network(name, inputs, 13, (256, 32)).to(device)
            rows[(name, device_name)] = (sum(p.numel() for p in network.parameters()),
                                         gradient_steps_per_second(network, args.steps, device),
                                         latency_ms(network, args.frames, device))
    base = rows[("cnn_seed003", "cpu")]
    print("| network | device | parameters | gradient steps / s (batch 32) | ratio | greedy latency per frame (ms) |")
    print("|---|---|---|---|---|---|")
    for (name, device_name), (parameters, rate, latency) in rows.items():
        print(f"| `{name}` | {device_name} | {parameters / 1e6:.2f}M | {rate:.1f} | {rate / base[1]:.2f} | {latency:.2f} |")
    print(f"Rerun: python scripts/bench_pixel_networks.py --steps {args.steps} --frames {args.frames} "
          f"--devices {' '.join(args.devices)}")


if __name__ == "__main__":
    main()
