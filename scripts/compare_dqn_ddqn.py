"""DQN against Double DQN over several training seeds (seed 003's claim, measured here).

For each task, algorithm and seed this trains a policy with the project's own
training command (``mjdrive train``, defaults of its config; skipped when the
run directory already holds a finished run) and evaluates it greedily:
the braking policy on random placements, the driving policy on the town's
three routes from their starts (traffic on, the training's brake rule on).
It prints mean and spread over seeds of success, collisions and return.
Rerun with:

    python scripts/compare_dqn_ddqn.py [--tasks braking driving] [--seeds 0 1 2] [--jobs 2] [--runs 20]

Training runs in ``--jobs`` processes at once (one core each); on this
2-core machine the braking runs take about 5 minutes each.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from agents.evaluation.episodes import episode_seeds, run_episodes, summarise
from agents.evaluation.town import drive_routes
from agents.learner.checkpoints import load_policy_file
from agents.learner.policies import Policy
from agents.registry import record, train_config
from mjdrive.envs import make_env

RUNS = Path("runs")


def run_dir(task: str, algo: str, seed: int) -> Path:
    return RUNS / f"{task}_{algo}_seed{seed}"


def train(task: str, algo: str, seed: int) -> None:
    """Train (or finish, or extend to the config's frame budget) one run with ``mjdrive train``."""
    out = run_dir(task, algo, seed)
    budget = train_config(task).run.frames
    if (out / "policy.pt").exists() and (out / "training.png").exists():
        if not budget or load_policy_file(out / "policy.pt").frames >= budget:
            return  # finished before
    command = [sys.executable, "-m", "agents.cli", "train", task, "--algo", algo, "--seed", str(seed),
               "--out", str(out)]
    if (out / "state.pt").exists():
        command.append("--resume")
    with open(RUNS / f"{out.name}.log", "w") as log:
        subprocess.run(command, check=True, stdout=log, stderr=subprocess.STDOUT)


def evaluate(task: str, algo: str, seed: int, runs: int) -> dict[str, float]:
    policy = Policy.load(task, run_dir(task, algo, seed) / "policy.pt")
    if task == "braking":  # random placements, four worlds at a time
        env = make_env("braking", policy.config, max(1, min(4, runs)), 100)
        try:
            episodes = run_episodes(env, policy.actor_for(env), episode_seeds(100, runs))
        finally:
            env.close()
    else:
        results = drive_routes(policy, routes=3, runs=runs, seed=100, traffic=10, pedestrians=0, progress=False)
        episodes = [e for _, route_episodes in results for e in route_episodes]
    summary = summarise(episodes, record(task).success)
    return {"success": summary.success, "collisions": summary.collisions, "return": summary.mean_return}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["braking", "driving"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--runs", type=int, default=20, help="evaluation runs per policy (per route for driving)")
    args = parser.parse_args()
    RUNS.mkdir(exist_ok=True)
    jobs = [(t, a, s) for s in args.seeds for a in ("ddqn", "dqn") for t in args.tasks]  # shipped ones first
    with ThreadPoolExecutor(args.jobs) as pool:
        list(pool.map(lambda job: train(*job), jobs))
    print("| task | algorithm | seeds | success | collisions | return |")
    print("|---|---|---|---|---|---|")
    for task in args.tasks:
        for algo in ("dqn", "ddqn"):
            scores = [evaluate(task, algo, s, args.runs) for s in args.seeds]
            cells = []
            for key, scale, unit in (("success", 100, " %"), ("collisions", 100, " %"), ("return", 1, "")):
                values = np.array([score[key] for score in scores]) * scale
                cells.append(f"{values.mean():.0f} ± {values.std():.0f}{unit}")
            print(f"| {task} | {algo} | {len(args.seeds)} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
