"""Evaluating highway policies: seed 002's density sweep and seed 004's safety-layer comparison.

Seed 002 (section 4.3) evaluates 20 deterministic episodes at each of 20, 40,
60 and 80 vehicles and reports mean reward, mean duration and success (40 s
without a crash), Tables 4-7. Twenty episodes pin a success rate to about
+-9 points, so the sweep runs more and reports the first 20 beside all of them.
Episodes run one world at a time, so episode k has the same seed (the same
traffic) for every policy evaluated with the same ``seed``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from torchrl.envs.utils import RandomPolicy

from agents.evaluate import Episode, run_episodes, summarise
from agents.policies import load_actor, task_config_of
from agents.safety import SafetyLayer, SafetyLayerConfig
from mjdrive.envs import make_env
from mjdrive.tasks import task_config

POLICY_DIR = Path(__file__).resolve().parents[1] / "policies"
SHIPPED = {"highway": POLICY_DIR / "highway_ddqn_seed0.pt", "multilane": POLICY_DIR / "multilane_ddqn_seed0.pt"}

# Seed 002, Tables 4-7: vehicles -> (mean reward, mean duration s, success rate).
PAPER = {20: (35.61, 36.3, 0.901), 40: (34.46, 37.95, 0.949), 60: (26.53, 33.85, 0.846), 80: (19.30, 24.4, 0.61)}
EVAL_SEED = 2024  # evaluation episodes' seeds never meet training's (those start at the run's seed)


@dataclass
class HighwayPolicy:
    """What drives: a greedy actor (or None for uniform random actions) and its task config."""

    task: str
    actor: object | None
    config: object
    label: str

    @classmethod
    def load(cls, task: str, path: str | Path | None = None, random: bool = False) -> HighwayPolicy:
        if random:
            return cls(task, None, task_config(task), "random")
        path = Path(path or SHIPPED[task])
        actor, policy = load_actor(path, task)
        return cls(task, actor, task_config_of(policy), f"{policy.algo} seed {policy.seed} ({path.name})")

    def actor_for(self, env, safety: SafetyLayerConfig | None = None):
        torch.manual_seed(0)  # the random policy's draws, for repeatable baselines
        actor = self.actor if self.actor is not None else RandomPolicy(env.action_spec)
        if safety is not None and safety.enabled:
            return SafetyLayer(actor, safety)
        return actor


def run_highway(policy: HighwayPolicy, episodes: int, seed: int = EVAL_SEED, vehicles: int | None = None,
                safety: SafetyLayerConfig | None = None, progress: bool = True) -> tuple[list[Episode], int]:
    """(episodes, safety-layer interventions) of ``policy`` in its task, one world at a time;
    ``vehicles`` fixes the traffic count (highway)."""
    config = policy.config if vehicles is None else replace(policy.config, vehicles=(vehicles,))
    env = make_env(policy.task, config, num_worlds=1, seed=seed)
    actor = policy.actor_for(env, safety)
    desc = f"{policy.task} {policy.label}" + (f" {vehicles} vehicles" if vehicles is not None else "")
    done = run_episodes(env, actor, episodes, progress=progress, desc=desc)
    env.close()
    return done, getattr(actor, "interventions", 0)


def density_sweep(policy: HighwayPolicy, densities=(20, 40, 60, 80), episodes: int = 100,
                  seed: int = EVAL_SEED, progress: bool = True) -> dict[int, list[Episode]]:
    """Episodes of ``policy`` at each traffic count of ``densities``."""
    return {n: run_highway(policy, episodes, seed + n, n, progress=progress)[0] for n in densities}


def density_table(results: dict[int, list[Episode]], first: int = 20) -> str:
    """Markdown: per density, the first ``first`` episodes and all of them beside seed 002's Tables 4-7."""
    lines = ["| vehicles | episodes | mean reward | mean duration (s) | success | collisions | "
             "paper: reward / duration / success |", "|---|---|---|---|---|---|---|"]
    for n, episodes in results.items():
        paper = PAPER.get(n)
        paper_cell = f"{paper[0]:.2f} / {paper[1]:.2f} / {100 * paper[2]:.1f} %" if paper else "-"
        for subset in ([episodes[:first], episodes] if len(episodes) > first else [episodes]):
            s = summarise("highway", subset)
            lines.append(f"| {n} | {s.runs} | {s.mean_return:.2f} | {s.mean_duration:.1f} | "
                         f"{100 * s.success:.0f} % | {100 * s.collisions:.0f} % | {paper_cell} |")
    return "\n".join(lines)


def safety_rows(policy: HighwayPolicy, episodes: int, seed: int = EVAL_SEED, safety: SafetyLayerConfig | None = None,
                vehicles: int | None = None, progress: bool = True) -> list[tuple[str, dict]]:
    """Seed 004's comparison: the policy without and with the collision-avoidance layer, on the same
    episodes (``vehicles`` fixes the highway's traffic count): collisions per episode, mean return
    and duration, interventions per episode."""
    rows = []
    for label, layer in (("without the layer", None), ("with the layer", safety or SafetyLayerConfig(enabled=True))):
        done, interventions = run_highway(policy, episodes, seed, vehicles, safety=layer, progress=progress)
        s = summarise(policy.task, done)
        rows.append((label, {"episodes": s.runs, "collisions_per_episode": s.collisions,
                             "mean_return": s.mean_return, "mean_duration": s.mean_duration,
                             "interventions_per_episode": interventions / s.runs}))
    return rows


def safety_table(rows: list[tuple[str, dict]], label: str) -> str:
    lines = ["| policy | layer | episodes | collisions per episode | mean return | mean duration (s) | "
             "interventions per episode |", "|---|---|---|---|---|---|---|"]
    for layer, r in rows:
        lines.append(f"| {label} | {layer} | {r['episodes']} | {r['collisions_per_episode']:.2f} | "
                     f"{r['mean_return']:.0f} | {r['mean_duration']:.1f} | {r['interventions_per_episode']:.1f} |")
    return "\n".join(lines)


def spread(values) -> str:
    """'mean ± std' of a list of numbers."""
    values = np.asarray(values, dtype=float)
    return f"{values.mean():.1f} ± {values.std():.1f}"
