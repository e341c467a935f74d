"""Evaluating the policies that read raw sensors: seed 003's pixels and seed 001's rays.

Episodes run one world at a time, so episode k has the same seed (the same
start, traffic and obstacles) for every policy evaluated with the same
``seed``. The row of a set of episodes holds seed 003's measures (collision
rate, mean lane deviation, episode length and return) and seed 001's
(reaching the destination).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs.utils import RandomPolicy

from agents.checkpoints import CheckpointError
from agents.config import evaluation_task_config
from agents.evaluate import Episode, run_episodes
from agents.policies import load_actor, task_config_of
from mjdrive.envs import make_env
from mjdrive.tasks.base import COLLISION, COMPLETED, LEFT_MAP, OFF_ROAD

POLICY_DIR = Path(__file__).resolve().parents[1] / "policies"
SHIPPED = {"pixels": POLICY_DIR / "pixels_ddqn_seed0.pt", "rays": POLICY_DIR / "rays_dqn_seed0.pt"}
EVAL_SEED = 2024  # evaluation episodes' seeds never meet training's (those start at the run's seed)


@dataclass
class SensorPolicy:
    """What drives: a greedy actor (or None for uniform random actions) and its task config."""

    task: str
    actor: object | None
    config: object
    label: str

    @classmethod
    def load(cls, task: str, path: str | Path | None = None) -> SensorPolicy:
        """The policy file at ``path`` (default: the shipped one), in the task config it was trained
        with (the ray task starting from its corner)."""
        if task not in SHIPPED:
            raise ValueError(f"task must be one of {sorted(SHIPPED)}, got {task!r}")
        path = Path(path or SHIPPED[task])
        if not path.exists():
            raise CheckpointError(f"no {task} policy at {path}: train one with `mjdrive train {task}` "
                                  "and pass --checkpoint")
        actor, policy = load_actor(path, task)
        config = evaluation_task_config(task, task_config_of(policy))
        return cls(task, actor, config, f"{policy.algo} seed {policy.seed} ({path.name})")

    def actor_for(self, env):
        if self.actor is not None:
            return self.actor
        torch.manual_seed(0)  # the random policy's draws, for repeatable baselines
        return RandomPolicy(env.action_spec)


def run_policy(policy: SensorPolicy, episodes: int, seed: int = EVAL_SEED, progress: bool = True,
               **config_changes) -> list[Episode]:
    """``episodes`` greedy episodes of ``policy`` in one world (its task config, with ``config_changes``)."""
    config = replace(policy.config, **config_changes)
    env = make_env(policy.task, config, num_worlds=1, seed=seed)
    try:
        return run_episodes(env, policy.actor_for(env), episodes, progress=progress, desc=policy.label)
    finally:
        env.close()


@dataclass(frozen=True)
class SensorRow:
    """One policy over a set of episodes. Rates are fractions of episodes; lengths in steps."""

    label: str
    episodes: int
    success: float        # pixels: drove to the route's end; rays: reached the destination
    collisions: float
    departures: float     # pixels: left the lane or the road; rays: mounted a curb or left the map
    mean_abs_d: float     # m from the lane centre, over every step (pixels; NaN for rays)
    mean_length: float
    std_length: float
    mean_return: float
    std_return: float

    @classmethod
    def of(cls, task: str, label: str, episodes: list[Episode]) -> SensorRow:
        reasons = np.array([e.reason for e in episodes])
        lengths = np.array([e.length for e in episodes], dtype=float)
        returns = np.array([e.ret for e in episodes])
        d = [np.abs(e.trace["d"]) for e in episodes if "d" in e.trace]
        return cls(label, len(episodes), float(np.mean(reasons == COMPLETED)), float(np.mean(reasons == COLLISION)),
                   float(np.mean(np.isin(reasons, (OFF_ROAD,) if task == "pixels" else (OFF_ROAD, LEFT_MAP)))),
                   float(np.mean(np.concatenate(d))) if d else float("nan"),
                   float(lengths.mean()), float(lengths.std()), float(returns.mean()), float(returns.std()))


def table(task: str, rows: list[SensorRow]) -> str:
    """A markdown table of ``rows``."""
    departure = "lane departures" if task == "pixels" else "left the road"
    success = "reached the route's end" if task == "pixels" else "reached the destination"
    lines = [f"| policy | episodes | {success} | collisions | {departure} | mean abs d (m) | length (steps) "
             "| return |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d = "-" if np.isnan(r.mean_abs_d) else f"{r.mean_abs_d:.2f}"
        lines.append(f"| {r.label} | {r.episodes} | {100 * r.success:.0f} % | {100 * r.collisions:.0f} % | "
                     f"{100 * r.departures:.0f} % | {d} | {r.mean_length:.0f} ± {r.std_length:.0f} | "
                     f"{r.mean_return:.1f} ± {r.std_return:.1f} |")
    return "\n".join(lines)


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


def pixel_latency(policy: SensorPolicy, frames: int = 200, seed: int = EVAL_SEED) -> Latency:
    """Median time per frame of rendering the camera and of the greedy network, one thread."""
    if policy.task != "pixels" or policy.actor is None:
        raise ValueError("latency is measured for a trained pixel policy")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    env = make_env("pixels", policy.config, num_worlds=1, seed=seed)
    try:
        task = env.tasks[0]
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
        env.close()
        torch.set_num_threads(threads)
    return Latency(frames, 1000 * float(np.median(render)), 1000 * float(np.median(network)))
