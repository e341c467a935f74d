"""Seed 003's inference cycle: how long a greedy pixel policy takes per frame on one CPU thread."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict

from agents.evaluation.episodes import EVAL_SEED
from agents.learner.policies import Policy
from mjdrive.tasks import make_task


@dataclass(frozen=True)
class Latency:
    """Greedy inference per frame on one CPU thread (ms): rendering and grayscale conversion,
    the network, and both (seed 003's inference cycle, budget 50 ms)."""

    frames: int
    render_ms: float
    network_ms: float

    @property
    def total_ms(self) -> float:
        return self.render_ms + self.network_ms


def pixel_latency(policy: Policy, frames: int = 200, seed: int = EVAL_SEED) -> Latency:
    """Median time per frame of rendering the camera and of the greedy network, one thread: the
    task is driven directly (not through an environment) so that the render can be timed alone."""
    if policy.task != "pixels" or policy.actor is None:
        raise ValueError("latency is measured for a trained pixel policy")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    task = make_task("pixels", policy.config)
    try:
        task.reset(seed)
        render, network = [], []
        with torch.no_grad():
            for _ in range(frames):
                start = time.perf_counter()
                observations = task.observe()  # the frame the network reads
                middle = time.perf_counter()
                td = TensorDict({k: torch.from_numpy(v)[None] for k, v in observations.items()}, [1])
                action = int(policy.actor(td)["action"][0])
                network.append(time.perf_counter() - middle)
                render.append(middle - start)
                result = task.step(action)
                if result.terminated or result.truncated:
                    task.reset(seed + len(render))
    finally:
        task.close()
        torch.set_num_threads(threads)
    return Latency(frames, 1000 * float(np.median(render)), 1000 * float(np.median(network)))
