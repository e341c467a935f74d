"""Seed 003's comparison: DQN against Double DQN steering from camera frames, over training seeds,
for each named configuration (which camera input, which levers) asked for.

For each configuration, algorithm and seed this trains a pixel policy with the
project's own command (``mjdrive train pixels --algo A --seed S`` with the
configuration's overrides, :data:`CONFIGS`; skipped when the run directory
already holds a finished run), then evaluates its final policy greedily on the
same ``--episodes`` episodes drawn from ``--eval-seed`` (as ``mjdrive eval pixels``
does: one world, so every policy meets the same starts and traffic) and prints
success, collisions, lane departures, mean lane deviation, episode length and
return as mean ± spread over seeds, where along each route the episodes that did not
complete ended (with ``task.random_start=false``, from the routes' starts), the
training time of each run, and the greedy inference latency per
frame on one thread. A configuration of ``PIXEL_STAGES`` (a curriculum's later stage)
first trains the stage before it with the same algorithm and seed, and starts from that
run's best.pt. Rerun with:

    python scripts/pixels_dqn_ddqn.py [--configs seed003] [--algos dqn ddqn] [--seeds 0 1 2]
        [--episodes 20] [--eval-seed 2024] [--jobs 2] [--policy last|best] [task.key=value ...]

``task.key=value`` changes the task config every evaluation runs in, as for ``mjdrive eval``
(``task.random_start=false``: from each route's start, as the junction rows are measured).

Training and evaluation run in ``--jobs`` processes at once (one core each).
"""

from __future__ import annotations

import argparse
import csv
import json
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from agents.evaluation.episodes import (
    Summary,
    episode_seeds,
    eval_seed_suffix,
    run_episodes,
    summarise,
)
from agents.evaluation.latency import pixel_latency
from agents.evaluation.report import mean_and_spread, plot_collision_rate, plot_seed_spread, runs_name, table
from agents.evaluation.workers import process_pool
from agents.learner.checkpoints import load_policy_file
from agents.learner.config import PIXEL_CONFIGS, PIXEL_STAGES
from agents.learner.experiments import sweep_arguments, train_run
from agents.learner.policies import Policy
from agents.registry import record, train_config
from mjdrive.configs import override, parse_overrides
from mjdrive.envs import make_env
from mjdrive.files import write_text_atomically

RUNS = Path("runs")
CONFIGS = PIXEL_CONFIGS  # the named configurations: mjdrive train pixels overrides
STAGES = PIXEL_STAGES  # configurations that start from another's run of the same algorithm and seed
MEASURES = (("collisions", 100, " %"), ("departures", 100, " %"), ("success", 100, " %"),
            ("mean_abs_d", 1, " m"), ("mean_length", 1, ""), ("mean_return", 1, ""))


def run_dir(config: str, algo: str, seed: int) -> Path:
    return RUNS / (f"pixels_{algo}_seed{seed}" if config == "seed003" else f"pixels_{config}_{algo}_seed{seed}")


def train(config: str, algo: str, seed: int) -> None:
    """Train the run of ``config``, ``algo`` and ``seed``; a curriculum stage (:data:`STAGES`) first
    trains the stage before it and starts from that run's best policy."""
    overrides = list(CONFIGS[config])
    if config in STAGES:
        before = STAGES[config]
        train(before, algo, seed)
        overrides.append(f"run.init_policy={run_dir(before, algo, seed) / 'best.pt'}")
    train_run("pixels", algo, seed, run_dir(config, algo, seed), overrides)


def evaluation_task(config, task_overrides: tuple[str, ...] = ()):
    """``config`` as greedy evaluations run it, with the ``task.key=value`` overrides."""
    changes = {key.removeprefix("task."): value for key, value in parse_overrides(list(task_overrides)).items()}
    return override(record("pixels").evaluation_task(config), changes)


def load(path: Path, task_overrides: tuple[str, ...] = ()) -> Policy:
    """The pixel policy at ``path``, in the task config greedy evaluations run in."""
    policy = Policy.load("pixels", path)
    policy.config = evaluation_task(policy.config, task_overrides)
    return policy


def episodes_of(policy: Policy, episodes: int, eval_seed: int) -> list:
    """``episodes`` greedy episodes of ``policy`` in one world from ``eval_seed`` (as ``mjdrive eval
    pixels``: every policy meets the same starts and traffic)."""
    env = make_env("pixels", policy.config, 1, eval_seed)
    try:
        return run_episodes(env, policy.actor_for(env), episode_seeds(eval_seed, episodes), desc=policy.label)
    finally:
        env.close()


def evaluate(config: str, algo: str, seed: int, episodes: int, eval_seed: int, which: str = "last",
             task_overrides: tuple[str, ...] = ()) -> dict:
    """The summary (a dict of :class:`Summary` fields) of the run's final policy (``which='last'``:
    policy.pt) or of its best evaluation during training (``'best'``: best.pt) over ``episodes``
    episodes from ``eval_seed``, in the task config with ``task_overrides``; cached in the run directory."""
    cache = evaluation_file("summary", config, algo, seed, episodes, eval_seed, which, task_overrides)
    if cache.exists():
        return json.loads(cache.read_text())
    name = {"last": "policy", "best": "best"}[which]
    policy = load(run_dir(config, algo, seed) / f"{name}.pt", task_overrides)
    ran = episodes_of(policy, episodes, eval_seed)
    summary = asdict(summarise(ran, record("pixels").success))
    places = evaluation_file("endings", config, algo, seed, episodes, eval_seed, which, task_overrides)
    write_text_atomically(places, json.dumps(endings(ran)))
    write_text_atomically(cache, json.dumps(summary))
    return summary


def evaluation_file(kind: str, config: str, algo: str, seed: int, episodes: int, eval_seed: int, which: str,
                    task_overrides: tuple[str, ...]) -> Path:
    """The run directory's file of one evaluation's ``kind`` ("summary" or "endings")."""
    task_part = "".join(f"_{pair.removeprefix('task.')}" for pair in sorted(task_overrides))
    which_part = "" if which == "last" else "_best"
    return run_dir(config, algo, seed) / f"{kind}{which_part}_{episodes}{eval_seed_suffix(eval_seed)}{task_part}.json"


def endings(episodes: list) -> list[dict]:
    """Which route each episode drove, where it started and ended (m, world frame; s along its
    route), why it ended and its length (decisions): to find where on the routes the failures happen."""
    return [{"route": int(e.trace["route"][0]), "start_x": e.trace["x"][0], "start_y": e.trace["y"][0],
             "end_x": e.trace["x"][-1], "end_y": e.trace["y"][-1], "end_s": e.trace["s"][-1],
             "reason": e.reason_name, "length": e.length}
            for e in episodes]


def ending_rows(run: str, ended: list[dict], bin_m: float = 10.0) -> list[str]:
    """Table rows of ``ended`` (see :func:`endings`), one per route: how many completed, and how many
    of the others ended where along the route (s to the nearest ``bin_m``), and why. Endings kept
    before the route index was (2026-12-21) name the route by its start point (x, y) instead."""
    routes: dict[object, list[dict]] = {}
    for e in ended:
        routes.setdefault(e["route"] if "route" in e else (round(e["start_x"]), round(e["start_y"])), []).append(e)
    rows = []
    for start, episodes in sorted(routes.items()):
        failed = Counter((round(e["end_s"] / bin_m) * bin_m, e["reason"]) for e in episodes
                         if e["reason"] != "completed")
        where = ", ".join(f"{count} {reason} at {s:.0f}" for (s, reason), count in sorted(failed.items()))
        completed = len(episodes) - sum(failed.values())
        rows.append(f"| {run} | {start} | {len(episodes)} | {completed} | {where or '-'} |")
    return rows


def random_row(config: str, episodes: int, eval_seed: int, task_overrides: tuple[str, ...] = ()) -> tuple[str, Summary]:
    """Uniform-random steering in ``config``'s task (its decision rate) on the same episodes."""
    task = evaluation_task(train_config("pixels", parse_overrides(list(CONFIGS[config]))).task, task_overrides)
    policy = Policy.uniform_random("pixels", task)
    label = f"uniform random ({config}'s decisions)"
    return label, summarise(episodes_of(policy, episodes, eval_seed), record("pixels").success)


def training_seconds(config: str, algo: str, seed: int) -> float:
    with open(run_dir(config, algo, seed) / "train.csv") as f:
        return float(list(csv.DictReader(f))[-1]["seconds"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sweep_arguments(parser, CONFIGS, ["seed003"], episodes=20)
    parser.add_argument("task_overrides", nargs="*", metavar="task.key=value",
                        help="change the task config the evaluations run in (e.g. task.random_start=false)")
    args = parser.parse_args()
    overrides = tuple(args.task_overrides)
    RUNS.mkdir(exist_ok=True)
    jobs = [(c, a, s) for c in args.configs for s in args.seeds for a in args.algos]
    with ThreadPoolExecutor(args.jobs) as pool:  # each job is a training process
        list(pool.map(lambda job: train(*job), jobs))
    # Evaluations run in worker processes: in threads they would share one interpreter lock.
    with process_pool(args.jobs) as pool:
        count = len(jobs)
        scores = dict(zip(jobs, pool.map(evaluate, *zip(*jobs), [args.episodes] * count,
                                         [args.eval_seed] * count, [args.policy] * count, [overrides] * count)))
        baselines = list(pool.map(random_row, args.configs, [args.episodes] * len(args.configs),
                                  [args.eval_seed] * len(args.configs), [overrides] * len(args.configs)))
    print(f"{args.policy} policies; {args.episodes} evaluation episodes per policy from seed {args.eval_seed}, "
          f"the same for all; mean ± sample standard deviation over {len(args.seeds)} seeds")
    print("| configuration | algorithm | " + " | ".join(name.replace("_", " ") for name, _, _ in MEASURES) + " |")
    print("|---|---|" + "---|" * len(MEASURES))
    for config in args.configs:
        for algo in args.algos:
            cells = []
            for name, scale, unit in MEASURES:
                values = np.array([scores[(config, algo, s)][name] for s in args.seeds]) * scale
                cells.append(mean_and_spread(values, unit, digits=2 if unit == " m" else 1))
            print(f"| {config} | {algo} | " + " | ".join(cells) + " |")
    print("\nper run, and uniform-random steering on the same episodes")
    rows = [(f"{config} {algo} seed {seed}", Summary(**scores[(config, algo, seed)])) for config, algo, seed in jobs]
    print(table(rows + baselines, record("pixels").columns))
    if parse_overrides(list(overrides)).get("task.random_start", "").lower() == "false":  # one row per route
        print("\nwhere the episodes that did not complete ended, by route (or its start (x, y), m); s along the "
              "route (m)")
        print("| run | route | episodes | completed | the others: how many, why, at s (m) |")
        print("|---|---|---|---|---|")
        for job in jobs:
            places = evaluation_file("endings", *job, args.episodes, args.eval_seed, args.policy, overrides)
            if places.exists():  # evaluations cached before the endings were kept have none
                for line in ending_rows(" ".join(map(str, job)), json.loads(places.read_text())):
                    print(line)
    print("\n| run | command | frames | episodes | training time (s) |")
    print("|---|---|---|---|---|")
    for job in jobs:
        policy = load_policy_file(run_dir(*job) / "policy.pt")
        print(f"| {' '.join(map(str, job))} | `{policy.command}` | {policy.frames} | {policy.episodes} | "
              f"{training_seconds(*job):.0f} |")
    first = jobs[0]
    latency = pixel_latency(load(run_dir(*first) / "policy.pt"))
    print(f"\ngreedy inference per frame ({' '.join(map(str, first))}), one thread: {latency.total_ms:.2f} ms "
          f"(camera image {latency.render_ms:.2f} ms, network {latency.network_ms:.2f} ms; seed 003's budget 50 ms)")
    plots = Path(args.plots)
    asked = runs_name(args.configs, args.algos)
    name = "pixels_training.png" if asked == "seed003" else f"pixels_training_{asked}.png"
    plot_collision_rate(plots / name, {" ".join(map(str, job)): run_dir(*job) / "train.csv" for job in jobs},
                        "pixels: collision rate over training (last 20 episodes)")
    print(f"plot         {plots / name}")
    spread = f"pixels_seeds_{asked}.png"
    plot_seed_spread(plots / spread, {f"{config} {algo}": [run_dir(config, algo, seed) for seed in args.seeds]
                                      for config in args.configs for algo in args.algos},
                     "pixels: learning curves, mean and range over seeds")
    print(f"plot         {plots / spread}")
    print(f"rerun        python scripts/pixels_dqn_ddqn.py --configs {' '.join(args.configs)} --algos "
          f"{' '.join(args.algos)} --seeds {' '.join(map(str, args.seeds))} --episodes {args.episodes} "
          f"--eval-seed {args.eval_seed} --policy {args.policy}" + "".join(f" {pair}" for pair in overrides))


if __name__ == "__main__":
    main()
