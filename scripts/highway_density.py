"""Seed 002's density sweep for DQN and Double DQN over several training seeds.

For each algorithm and seed this trains a highway policy with the project's own
command (``mjdrive train highway --algo A --seed S``, Table 3's defaults;
skipped when the run directory already holds a finished run), then evaluates
it greedily at 20, 40, 60 and 80 vehicles (``mjdrive eval highway``'s sweep:
the same episodes for every policy) and prints, per density, the first 20
episodes (seed 002's protocol) and all of them, as mean ± spread over seeds
beside the paper's Tables 4-7, and the training time of each run. Rerun with:

    python scripts/highway_density.py [--seeds 0 1 2] [--episodes 100] [--jobs 2]

Training and evaluation run in ``--jobs`` processes at once (one core each).
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from agents.evaluation.episodes import EVAL_SEED, summarise
from agents.evaluation.highway import PAPER, density_sweep
from agents.evaluation.report import plot_collision_rate, plot_density
from agents.evaluation.workers import process_pool
from agents.learner.checkpoints import load_state
from agents.learner.experiments import train_run
from agents.learner.policies import Policy
from agents.registry import record
from mjdrive.files import write_text_atomically

RUNS = Path("runs")
DENSITIES = (20, 40, 60, 80)


def run_dir(algo: str, seed: int) -> Path:
    return RUNS / f"highway_{algo}_seed{seed}"


def train(algo: str, seed: int) -> None:
    train_run("highway", algo, seed, run_dir(algo, seed))


def evaluate(algo: str, seed: int, episodes: int) -> dict:
    """Per density: success, mean reward and duration of the first 20 episodes and of all;
    cached in the run directory."""
    cache = run_dir(algo, seed) / f"density_{episodes}.json"
    if cache.exists():
        return {int(k): v for k, v in json.loads(cache.read_text()).items()}
    policy = Policy.load("highway", run_dir(algo, seed) / "policy.pt")
    results = density_sweep(policy, DENSITIES, episodes, EVAL_SEED, progress=False)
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
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--plots", default="docs/images/results", help="folder for the PNG plots")
    args = parser.parse_args()
    RUNS.mkdir(exist_ok=True)
    jobs = [(a, s) for s in args.seeds for a in ("ddqn", "dqn")]
    with ThreadPoolExecutor(args.jobs) as pool:  # each job is a training process
        list(pool.map(lambda job: train(*job), jobs))
    # Evaluations run in worker processes: in threads they would share one interpreter lock.
    with process_pool(args.jobs) as pool:
        results = pool.map(evaluate, *zip(*jobs), [args.episodes] * len(jobs))
        scores = dict(zip(jobs, results))
    print("| algorithm | vehicles | episodes | success | mean reward | mean duration (s) | paper |")
    print("|---|---|---|---|---|---|---|")
    for algo in ("dqn", "ddqn"):
        for n in DENSITIES:
            for label in ("20", "all"):
                cells = []
                for key, scale, unit in (("success", 100, " %"), ("reward", 1, ""), ("duration", 1, "")):
                    values = np.array([scores[(algo, s)][n][label][key] for s in args.seeds]) * scale
                    cells.append(f"{values.mean():.1f} ± {values.std():.1f}{unit}")
                paper = PAPER[n]
                runs = 20 if label == "20" else args.episodes
                print(f"| {algo} | {n} | {runs} x {len(args.seeds)} seeds | " + " | ".join(cells)
                      + f" | {100 * paper[2]:.1f} % / {paper[0]:.2f} / {paper[1]:.2f} s |", flush=True)
    plots = Path(args.plots)
    mean_success = {f"{algo} (mean of {len(args.seeds)} seeds)": {
        n: float(np.mean([scores[(algo, s)][n]["all"]["success"] for s in args.seeds])) for n in DENSITIES}
        for algo in ("dqn", "ddqn")}
    plot_density(plots / "highway_density.png", mean_success, {n: PAPER[n][2] for n in DENSITIES},
                 f"seed 002's sweep: {args.episodes} episodes per density and seed")
    plot_collision_rate(plots / "highway_training.png", {f"{a} seed {s}": run_dir(a, s) / "train.csv" for a, s in jobs},
                        "highway: collision rate over training")
    print(f"\nplots        {plots / 'highway_density.png'}, {plots / 'highway_training.png'}")
    print()
    print("| run | command | frames | training time (s) |")
    print("|---|---|---|---|")
    for algo, seed in jobs:
        command = json.loads((run_dir(algo, seed) / "config.json").read_text())["command"]
        counters = load_state(run_dir(algo, seed) / "state.pt")["counters"]
        print(f"| {algo} seed {seed} | `{command}` | {counters['frames']} | {counters['seconds']:.0f} |")


if __name__ == "__main__":
    main()
