"""Seed 004 measured: collisions per episode with and without the collision-avoidance layer.

Trains the multilane policy twice with the project's own command, with the
layer on (seed 004's setting, the default) and off (``avoidance.enabled=false``;
the training config's ``safety`` part is now named ``avoidance``, so this override
was ``safety.enabled=false`` before), skipping runs already finished; then
evaluates each trained policy and the uniform-random policy without and with the
layer on the same episodes (``mjdrive eval multilane``'s comparison, seed 2024, the layer's
interventions counted in all and by kind: "slower" for a car too close ahead, "kept lane" for an
unsafe lane change refused or abandoned), and plots the collision rate over training of both runs.
Rerun with:

    python scripts/multilane_safety.py [--seed 0] [--episodes 50] [--out docs/images/results]
"""

from __future__ import annotations

import argparse
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from agents.evaluation.episodes import EVAL_SEED
from agents.evaluation.highway import AVOIDANCE_COLUMNS, avoidance_rows
from agents.evaluation.report import plot_collision_rate, table
from agents.evaluation.workers import process_pool
from agents.learner.experiments import train_run
from agents.learner.policies import Policy
from agents.registry import record

RUNS = Path("runs")


def run_dir(layer: bool, seed: int) -> Path:
    return RUNS / f"multilane_ddqn_seed{seed}" if layer else RUNS / f"multilane_ddqn_nolayer_seed{seed}"


def train(layer: bool, seed: int) -> None:
    train_run("multilane", "ddqn", seed, run_dir(layer, seed), [] if layer else ["avoidance.enabled=false"])


def evaluate(path: Path | None, label: str, episodes: int) -> list[tuple[str, object]]:
    """Seed 004's comparison for the policy file at ``path`` (None: uniform-random actions), its
    rows labelled ``label, without the layer`` and ``label, with the layer``."""
    policy = Policy.uniform_random("multilane") if path is None else Policy.load("multilane", path)
    policy.label = label
    return avoidance_rows(record("multilane"), policy, episodes, EVAL_SEED, progress=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--out", default="docs/images/results", help="folder for the learning-curve PNG")
    args = parser.parse_args()
    RUNS.mkdir(exist_ok=True)
    with ThreadPoolExecutor(2) as pool:  # each job is a training process
        list(pool.map(lambda layer: train(layer, args.seed), (True, False)))
    paths = [None, run_dir(True, args.seed) / "policy.pt", run_dir(False, args.seed) / "policy.pt"]
    labels = ["random", "DDQN trained with the layer", "DDQN trained without it"]
    # Evaluations run in worker processes: in threads they would share one interpreter lock.
    with process_pool(2) as pool:
        tables = list(pool.map(evaluate, paths, labels, [args.episodes] * len(paths)))
    for rows in tables:
        print(table(rows, AVOIDANCE_COLUMNS))
        print()
    path = Path(args.out) / "multilane_collision_rate.png"
    plot_collision_rate(path, {label: run_dir(layer, args.seed) / "train.csv"
                               for label, layer in zip(labels[1:], (True, False))},
                        f"seed 004 task: collision rate over training (DDQN, seed {args.seed})")
    print(f"plot         {path}")


if __name__ == "__main__":
    main()
