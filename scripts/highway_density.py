"""Seed 002's density sweep for DQN and Double DQN over several training seeds.

For each algorithm and seed this trains a highway policy with the project's own
command (``mjdrive train highway --algo A --seed S`` with a named configuration's
overrides, ``HIGHWAY_CONFIGS``: ``table3`` is Table 3's defaults; skipped when the
run directory already holds a finished run), then evaluates it greedily at 20, 40,
60 and 80 vehicles (``mjdrive eval highway``'s sweep: the same episodes for every
policy) and prints, per density, the first 20 episodes (seed 002's protocol) and
all of them, as mean ± sample standard deviation over seeds beside the paper's
Tables 4-7, and the training time of each run. Rerun with:

    python scripts/highway_density.py [--configs table3 table3_nstep3] [--algos ddqn] [--seeds 0 1 2]
                                      [--episodes 100] [--eval-seed 2024] [--jobs 2] [--policy last|best]

``--policy best`` evaluates each run's best.pt (the best of its in-training evaluations, whose
episodes are drawn from the run's seed + 1000003, not from ``--eval-seed``) in place of its last
policy, policy.pt.

Training and evaluation run in ``--jobs`` processes at once (one core each).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from agents.evaluation.episodes import eval_seed_suffix, summarise
from agents.evaluation.highway import PAPER, density_sweep
from agents.evaluation.report import mean_and_spread, plot_collision_rate, plot_density, runs_name
from agents.learner.config import HIGHWAY_CONFIGS
from agents.learner.experiments import POLICY_FILES, evaluate_all, run_table, sweep_arguments, train_all, train_run
from agents.learner.policies import Policy
from agents.registry import record
from mjdrive.files import write_text_atomically

RUNS = Path("runs")
DENSITIES = (20, 40, 60, 80)


def run_dir(config: str, algo: str, seed: int) -> Path:
    """``runs/highway_ALGO_seedS`` for Table 3's defaults (as before the named configurations),
    ``runs/highway_CONFIG_ALGO_seedS`` for the others."""
    return RUNS / (f"highway_{algo}_seed{seed}" if config == "table3" else f"highway_{config}_{algo}_seed{seed}")


def train(config: str, algo: str, seed: int) -> None:
    train_run("highway", algo, seed, run_dir(config, algo, seed), list(HIGHWAY_CONFIGS[config]))




def evaluate(config: str, algo: str, seed: int, episodes: int, eval_seed: int, which: str = "last") -> dict:
    """Per density: success, mean reward and duration of the first 20 episodes and of all, for the
    run's last policy or its best (``which``); cached in the run directory."""
    mark = "" if which == "last" else "_best"  # the last policy's caches keep their names
    cache = run_dir(config, algo, seed) / f"density_{episodes}{eval_seed_suffix(eval_seed)}{mark}.json"
    if cache.exists():
        return {int(k): v for k, v in json.loads(cache.read_text()).items()}
    policy = Policy.load("highway", run_dir(config, algo, seed) / POLICY_FILES[which])
    results = density_sweep(policy, DENSITIES, episodes, eval_seed, progress=False)
    success = record("highway").success
    scores = {}
    for n, eps in results.items():
        scores[n] = {}
        for label, subset in (("20", eps[:20]), ("all", eps)):
            s = summarise(subset, success)
            scores[n][label] = {"success": s.success, "reward": s.mean_return, "duration": s.mean_duration}
    write_text_atomically(cache, json.dumps(scores))
    return scores


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sweep_arguments(parser, HIGHWAY_CONFIGS, ["table3"], episodes=100)
    args = parser.parse_args()
    RUNS.mkdir(exist_ok=True)
    jobs = [(c, a, s) for c in args.configs for s in args.seeds for a in args.algos]
    train_all(train, jobs, args.jobs)
    scores = evaluate_all(evaluate, jobs, args.jobs, args.episodes, args.eval_seed, args.policy)
    print(f"{args.policy} policies ({POLICY_FILES[args.policy]}); "
          f"{args.episodes} episodes per density from seed {args.eval_seed}, the same for every policy; "
          f"mean ± sample standard deviation over {len(args.seeds)} seeds")
    print("| configuration | algorithm | vehicles | episodes | success | mean reward | mean duration (s) | paper |")
    print("|---|---|---|---|---|---|---|---|")
    for config in args.configs:
        for algo in args.algos:
            for n in DENSITIES:
                for label in ("20", "all"):
                    cells = [mean_and_spread(np.array([scores[(config, algo, s)][n][label][key]
                                                       for s in args.seeds]) * scale, unit)
                             for key, scale, unit in (("success", 100, " %"), ("reward", 1, ""), ("duration", 1, ""))]
                    paper = PAPER[n]
                    runs = 20 if label == "20" else args.episodes
                    print(f"| {config} | {algo} | {n} | {runs} x {len(args.seeds)} seeds | " + " | ".join(cells)
                          + f" | {100 * paper[2]:.1f} % / {paper[0]:.2f} / {paper[1]:.2f} s |", flush=True)
    print("\nper run: success over all episodes at 20 / 40 / 60 / 80 vehicles")
    for job in jobs:
        print(f"| {' '.join(map(str, job))} | " + " / ".join(
            f"{100 * scores[job][n]['all']['success']:.0f} %" for n in DENSITIES) + " |")
    plots = Path(args.plots)
    asked = runs_name(args.configs, args.algos)  # the first sweep's figures keep their names
    suffix = (("" if asked == "table3" else f"_{asked}") + eval_seed_suffix(args.eval_seed)
              + ("" if args.policy == "last" else "_best"))
    mean_success = {f"{config} {algo} (mean of {len(args.seeds)} seeds)": {
        n: float(np.mean([scores[(config, algo, s)][n]["all"]["success"] for s in args.seeds])) for n in DENSITIES}
        for config in args.configs for algo in args.algos}
    plot_density(plots / f"highway_density{suffix}.png", mean_success, {n: PAPER[n][2] for n in DENSITIES},
                 f"seed 002's sweep: {args.episodes} episodes per density and seed (seed {args.eval_seed})")
    training = plots / f"highway_training{'' if asked == 'table3' else '_' + asked}.png"
    plot_collision_rate(training, {" ".join(map(str, job)): run_dir(*job) / "train.csv" for job in jobs},
                        "highway: collision rate over training")
    print(f"\nplots        {plots / f'highway_density{suffix}.png'}, {training}")
    print()
    print("\n".join(run_table(jobs, run_dir)))

if __name__ == "__main__":
    main()
