"""Seed 001's destination seeker over training seeds: each named ray configuration, DQN and
Double DQN, from both corners.

For each configuration (``RAY_CONFIGS``), algorithm and seed this trains a ray policy with the
project's own command (``mjdrive train rays --algo A --seed S`` with the configuration's
overrides; skipped when the run directory already holds a finished run), then evaluates it
greedily, as ``mjdrive eval rays`` does, on the same ``--episodes`` episodes drawn from
``--eval-seed`` from each start asked for: ``corner`` (by the south-west corner, to the far
corner, seed 001's trip) and ``far_corner`` (the trip the other way). It prints, per start,
the share of episodes that reach the destination, end in a collision or leave the road, and
their mean length, as mean ± sample standard deviation over seeds, each seed in brackets, then
the training time of each run, and plots the learning curves (mean and range over seeds).
Rerun with:

    python scripts/rays_seeds.py [--configs route_lead_guide] [--algos dqn ddqn] [--seeds 0 1 2]
        [--episodes 50] [--eval-seed 2024] [--starts corner far_corner] [--jobs 2] [--policy last|best]
        [--shield]

``--policy best`` evaluates each run's best.pt (the best of its in-training evaluations, whose
episodes are drawn from the run's seed + 1000003, not from ``--eval-seed``) in place of its last
policy, policy.pt. ``--shield`` evaluates each policy behind the ray shield (``mjdrive eval rays
--shield``: :mod:`agents.rules.ray_shield`) and adds its interventions per episode. Training and evaluation run in ``--jobs`` processes at once (one core each).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from agents.evaluation.episodes import episode_seeds, eval_seed_suffix, run_episodes, summarise
from agents.evaluation.report import mean_and_spread, plot_seed_spread
from agents.evaluation.workers import EpisodeJob
from agents.learner.config import RAY_CONFIGS
from agents.learner.experiments import POLICY_FILES, evaluate_all, run_table, sweep_arguments, train_all, train_run
from agents.learner.policies import Policy
from agents.registry import record
from agents.rules.ray_shield import SHIELDED_KEY, count_interventions
from mjdrive.files import write_text_atomically

RUNS = Path("runs")
STARTS = ("corner", "far_corner")
MEASURES = (("success", "reached the destination"), ("collisions", "collisions"),
            ("departures", "left the road"))


def run_dir(config: str, algo: str, seed: int) -> Path:
    return RUNS / f"rays_{config}_{algo}_seed{seed}"


def train(config: str, algo: str, seed: int) -> None:
    train_run("rays", algo, seed, run_dir(config, algo, seed), list(RAY_CONFIGS[config]))


def evaluate(config: str, algo: str, seed: int, start: str, episodes: int, eval_seed: int, which: str,
             shield: bool) -> dict:
    """Success, collision and departure rates and mean length (decisions) of the run's ``which``
    policy from ``start`` (behind the ray shield, with its interventions per episode, where
    ``shield``); cached in the run directory."""
    mark = ("" if which == "last" else "_best") + ("_shield" if shield else "")
    cache = run_dir(config, algo, seed) / f"rays_{start}_{episodes}{eval_seed_suffix(eval_seed)}{mark}.json"
    if cache.exists():
        return json.loads(cache.read_text())
    task = record("rays")
    policy = Policy.load("rays", run_dir(config, algo, seed) / POLICY_FILES[which])
    policy.config = replace(task.evaluation_task(policy.config), start=start)
    env, actor = EpisodeJob(policy, shield=shield).build(1)  # as mjdrive eval runs it
    try:
        done = run_episodes(env, actor, episode_seeds(eval_seed, episodes), keys=(SHIELDED_KEY,) if shield else ())
    finally:
        env.close()
    interventions = count_interventions(done) if shield else None
    summary = summarise(done, task.success, interventions)
    scores = {"success": summary.success, "collisions": summary.collisions, "departures": summary.departures,
              "length": summary.mean_length}
    if shield:
        scores["interventions"] = summary.interventions
    write_text_atomically(cache, json.dumps(scores))
    return scores


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sweep_arguments(parser, RAY_CONFIGS, ["route_lead_guide"], episodes=50)
    parser.add_argument("--starts", nargs="+", choices=STARTS, default=list(STARTS))
    parser.add_argument("--shield", action="store_true", help="evaluate each policy behind the ray shield")
    args = parser.parse_args()
    RUNS.mkdir(exist_ok=True)
    runs = [(c, a, s) for c in args.configs for a in args.algos for s in args.seeds]
    train_all(train, runs, args.jobs)
    jobs = [(*run, start) for run in runs for start in args.starts]
    scores = evaluate_all(evaluate, jobs, args.jobs, args.episodes, args.eval_seed, args.policy, args.shield)
    print(f"{args.policy} policies ({POLICY_FILES[args.policy]}){', behind the ray shield' if args.shield else ''}; "
          f"{args.episodes} episodes per start from seed {args.eval_seed}, the same for every policy; mean ± "
          f"sample standard deviation over {len(args.seeds)} seeds, each seed in brackets")
    measures = [*MEASURES, ("length", "length (decisions)")]
    if args.shield:
        measures.append(("interventions", "shield interventions per episode"))
    print("| configuration | algorithm | start | " + " | ".join(label for _, label in measures) + " |")
    print("|---|---|---|" + "---|" * len(measures))
    for config in args.configs:
        for algo in args.algos:
            for start in args.starts:
                cells = []
                for key, _ in measures:
                    values = np.array([scores[(config, algo, s, start)][key] for s in args.seeds])
                    scale, unit = (1.0, "") if key in ("length", "interventions") else (100.0, " %")
                    each = ", ".join(f"{v * scale:.0f}" for v in values)
                    cells.append(f"{mean_and_spread(values * scale, unit)} ({each})")
                print(f"| {config} | {algo} | {start} | " + " | ".join(cells) + " |", flush=True)
    plots = Path(args.plots)
    for config in args.configs:
        path = plots / f"rays_training_{config}.png"
        plot_seed_spread(path, {algo: [run_dir(config, algo, s) for s in args.seeds] for algo in args.algos},
                         f"rays, {config}: return and in-training success over {len(args.seeds)} seeds")
        print(f"plot         {path}")
    print()
    print("\n".join(run_table(runs, run_dir)))

if __name__ == "__main__":
    main()
