"""Experiment runs for the reproduction scripts: one ``mjdrive train`` run per (task, algo, seed).

A script that compares algorithms or seeds calls :func:`train_run` for each run; a run
directory that already holds a finished run is left alone, and an interrupted one resumes,
so rerunning a script picks up where it stopped.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from agents.evaluation.episodes import EVAL_SEED
from agents.evaluation.workers import process_pool
from agents.learner.checkpoints import load_policy_file, load_state
from agents.registry import train_config
from mjdrive.configs import parse_overrides

POLICY_FILES = {"last": "policy.pt", "best": "best.pt"}  # a run's policy files, by --policy


def finished(out: Path, task: str, overrides: list[str] = ()) -> bool:
    """Whether ``out`` holds a run that reached its config's budget (frames, or else episodes)."""
    if not (out / "policy.pt").exists():
        return False
    run = train_config(task, parse_overrides(list(overrides))).run
    policy = load_policy_file(out / "policy.pt")
    return policy.frames >= run.frames if run.frames else policy.episodes >= run.episodes


def train_run(task: str, algo: str, seed: int, out: Path, overrides: list[str] = ()) -> None:
    """Train ``task`` with ``algo`` and ``seed`` into ``out`` in a subprocess (``mjdrive train``,
    one core), logging to ``out``.log beside it; skipped when already finished."""
    if finished(out, task, overrides):
        return
    command = [sys.executable, "-m", "agents.cli", "train", task, "--algo", algo, "--seed", str(seed),
               "--out", str(out), *overrides]
    if (out / "state.pt").exists():
        command.append("--resume")
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.parent / f"{out.name}.log", "a") as log:  # a resumed run adds to its log
        subprocess.run(command, check=True, stdout=log, stderr=subprocess.STDOUT)


def sweep_arguments(parser: argparse.ArgumentParser, configs, default_configs: list[str], episodes: int) -> None:
    """The arguments every seed sweep script shares: which named configurations, algorithms and
    training seeds, how many evaluation episodes from which seed, how many processes at once,
    which policy of each run (last or best), and where the PNG plots go."""
    parser.add_argument("--configs", nargs="+", choices=sorted(configs), default=default_configs)
    parser.add_argument("--algos", nargs="+", choices=("dqn", "ddqn"), default=["dqn", "ddqn"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=episodes)
    parser.add_argument("--eval-seed", type=int, default=EVAL_SEED,
                        help="the seed the evaluation episodes are drawn from (default %(default)s)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--policy", choices=sorted(POLICY_FILES), default="last",
                        help="each run's final policy, or the one of its best evaluation in training")
    parser.add_argument("--plots", default="docs/images/results", help="folder for the PNG plots")


def run_table(runs, run_dir) -> list[str]:
    """Markdown rows of each run (a tuple naming it): its training command, frames and training
    time (s), read from ``run_dir(*run)``'s config.json and state.pt."""
    lines = ["| run | command | frames | training time (s) |", "|---|---|---|---|"]
    for run in runs:
        command = json.loads((run_dir(*run) / "config.json").read_text())["command"]
        counters = load_state(run_dir(*run) / "state.pt")["counters"]
        lines.append(f"| {' '.join(map(str, run))} | `{command}` | {counters['frames']} | {counters['seconds']:.0f} |")
    return lines


def train_all(train, runs, jobs: int) -> None:
    """Call ``train(*run)`` for each run, ``jobs`` at a time (each starts a training process)."""
    with ThreadPoolExecutor(jobs) as pool:
        list(pool.map(lambda run: train(*run), runs))


def evaluate_all(evaluate, cases, jobs: int, *shared) -> dict:
    """``evaluate(*case, *shared)`` for each case in ``jobs`` worker processes (in threads they would
    share one interpreter lock); the results by case."""
    with process_pool(jobs) as pool:
        results = pool.map(evaluate, *zip(*cases), *([value] * len(cases) for value in shared))
        return dict(zip(cases, results))
