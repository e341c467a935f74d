"""Seed 003's comparison: DQN against Double DQN steering from camera frames, over training seeds.

For each algorithm and seed this trains a pixel policy with the project's own
command (``mjdrive train pixels --algo A --seed S``: seed 003's values, 150
episodes; skipped when the run directory already holds a finished run), then
evaluates its final policy greedily on the same ``--episodes`` episodes (as
``mjdrive eval pixels`` does: one world, so every policy meets the same starts and
traffic) and prints collision rate, lane departures, mean lane deviation,
episode length and return as mean ± spread over seeds, the training time of
each run, and the greedy inference latency per frame on one thread. Rerun with:

    python scripts/pixels_dqn_ddqn.py [--seeds 0 1 2] [--episodes 20] [--jobs 2] [--policy last|best]

Training and evaluation run in ``--jobs`` processes at once (one core each).
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from agents.evaluation.episodes import EVAL_SEED, Summary, episode_seeds, run_episodes, summarise
from agents.evaluation.latency import pixel_latency
from agents.evaluation.report import plot_collision_rate, table
from agents.learner.checkpoints import load_policy_file
from agents.learner.experiments import train_run
from agents.learner.policies import Policy
from agents.registry import record, train_config
from mjdrive.envs import make_env
from mjdrive.files import write_text_atomically

RUNS = Path("runs")
MEASURES = (("collisions", 100, " %"), ("departures", 100, " %"), ("success", 100, " %"),
            ("mean_abs_d", 1, " m"), ("mean_length", 1, ""), ("mean_return", 1, ""))


def run_dir(algo: str, seed: int) -> Path:
    return RUNS / f"pixels_{algo}_seed{seed}"


def train(algo: str, seed: int) -> None:
    train_run("pixels", algo, seed, run_dir(algo, seed))


def load(path: Path) -> Policy:
    """The pixel policy at ``path``, in the task config greedy evaluations run in."""
    policy = Policy.load("pixels", path)
    policy.config = record("pixels").evaluation_task(policy.config)
    return policy


def episodes_of(policy: Policy, episodes: int) -> list:
    """``episodes`` greedy episodes of ``policy`` in one world from ``EVAL_SEED`` (as ``mjdrive eval
    pixels``: every policy meets the same starts and traffic)."""
    env = make_env("pixels", policy.config, 1, EVAL_SEED)
    try:
        return run_episodes(env, policy.actor_for(env), episode_seeds(EVAL_SEED, episodes), desc=policy.label)
    finally:
        env.close()


def evaluate(algo: str, seed: int, episodes: int, which: str = "last") -> dict:
    """The summary (a dict of :class:`Summary` fields) of the run's final policy (``which='last'``:
    policy.pt) or of its best evaluation during training (``'best'``: best.pt) over ``episodes``
    episodes; cached in the run directory."""
    name = {"last": "policy", "best": "best"}[which]
    cache = run_dir(algo, seed) / (f"summary_{episodes}.json" if which == "last" else f"summary_best_{episodes}.json")
    if cache.exists():
        return json.loads(cache.read_text())
    policy = load(run_dir(algo, seed) / f"{name}.pt")
    summary = asdict(summarise(episodes_of(policy, episodes), record("pixels").success))
    write_text_atomically(cache, json.dumps(summary))
    return summary


def random_row(episodes: int) -> tuple[str, Summary]:
    config = record("pixels").evaluation_task(train_config("pixels").task)
    policy = Policy.uniform_random("pixels", config)
    return policy.label, summarise(episodes_of(policy, episodes), record("pixels").success)


def training_seconds(algo: str, seed: int) -> float:
    with open(run_dir(algo, seed) / "train.csv") as f:
        return float(list(csv.DictReader(f))[-1]["seconds"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--policy", choices=("last", "best"), default="last",
                        help="each run's final policy, or the one of its best evaluation in training")
    parser.add_argument("--plots", default="docs/images/results", help="folder for the PNG plots")
    args = parser.parse_args()
    RUNS.mkdir(exist_ok=True)
    jobs = [(a, s) for s in args.seeds for a in ("ddqn", "dqn")]
    with ThreadPoolExecutor(args.jobs) as pool:  # each job is a training process
        list(pool.map(lambda job: train(*job), jobs))
    # Evaluations run in worker processes: in threads they would share one interpreter lock.
    with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        scores = dict(zip(jobs, pool.map(evaluate, *zip(*jobs), [args.episodes] * len(jobs),
                                         [args.policy] * len(jobs))))
        baseline = pool.submit(random_row, args.episodes).result()
    print(f"{args.policy} policies; {args.episodes} evaluation episodes per policy, the same for all; "
          f"mean ± spread over {len(args.seeds)} seeds")
    print("| algorithm | " + " | ".join(name.replace("_", " ") for name, _, _ in MEASURES) + " |")
    print("|---|" + "---|" * len(MEASURES))
    for algo in ("dqn", "ddqn"):
        cells = []
        for name, scale, unit in MEASURES:
            values = np.array([scores[(algo, s)][name] for s in args.seeds]) * scale
            cells.append(f"{values.mean():.2f} ± {values.std():.2f}{unit}" if unit == " m"
                         else f"{values.mean():.1f} ± {values.std():.1f}{unit}")
        print(f"| {algo} | " + " | ".join(cells) + " |")
    print("\nper run, and the uniform-random baseline on the same episodes")
    rows = [(f"{algo} seed {seed}", Summary(**scores[(algo, seed)])) for algo, seed in jobs] + [baseline]
    print(table(rows, record("pixels").columns))
    print("\n| run | command | frames | episodes | training time (s) |")
    print("|---|---|---|---|---|")
    for algo, seed in jobs:
        policy = load_policy_file(run_dir(algo, seed) / "policy.pt")
        print(f"| {algo} seed {seed} | `{policy.command}` | {policy.frames} | {policy.episodes} | "
              f"{training_seconds(algo, seed):.0f} |")
    latency = pixel_latency(load(run_dir("ddqn", args.seeds[0]) / "policy.pt"))
    print(f"\ngreedy inference per frame, one thread: {latency.total_ms:.2f} ms (render and grayscale "
          f"{latency.render_ms:.2f} ms, network {latency.network_ms:.2f} ms; seed 003's budget 50 ms)")
    plots = Path(args.plots)
    plot_collision_rate(plots / "pixels_training.png",
                        {f"{a} seed {s}": run_dir(a, s) / "train.csv" for a, s in jobs},
                        "pixels: collision rate over training (last 20 episodes)")
    print(f"plot         {plots / 'pixels_training.png'}")


if __name__ == "__main__":
    main()
