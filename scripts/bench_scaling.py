"""Scaling past one process: evaluation episodes and training collection at 1, 2, ... workers.

Evaluation: the same planned episodes (``episode_seeds``) of a shipped policy run by
:class:`agents.evaluation.workers.EpisodeRunner` in this process (``--workers 1``: the
task's usual batched worlds) and in N worker processes (one world each); the results
must be identical, and the table says whether they are. Collection: ``mjdrive train``'s
loop (:func:`agents.learner.train.train`, the task's default config, updates included)
for a fixed number of frames with ``run.workers`` = 1, 2, ... (torchrl's ``Collector`` /
``MultiAsyncCollector``), and optionally on a local Ray (``--ray``).

Every row gives wall time, environment steps (frames) per second, the speed-up over
the one-process row measured in the same run and the efficiency (speed-up / workers).
World construction and process start are included: they are part of what a user waits
for. Rerun with:

    python scripts/bench_scaling.py [--workers 1 2] [--eval-tasks supervisor highway]
        [--episodes 8 60] [--train-task highway] [--frames 3000] [--ray]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import replace

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mjdrive  # noqa: E402,F401  (EGL before MuJoCo)
from agents.evaluation.commands import RouteEvaluation  # noqa: E402
from agents.evaluation.episodes import EVAL_SEED, episode_seeds  # noqa: E402
from agents.evaluation.town import drive_routes  # noqa: E402
from agents.evaluation.workers import EpisodeJob, EpisodeRunner  # noqa: E402
from agents.learner.train import train  # noqa: E402
from agents.registry import record  # noqa: E402

EVAL_SETTINGS = {"highway": {"vehicles": (80,)}}  # the densest of seed 002's sweep: the costliest steps


def shipped_policy(task: str):
    """The shipped policy of ``task`` in the config its evaluation runs in (the supervisor: both files)."""
    from agents.evaluation.commands import load_policy
    from agents.rules.supervisor import BRAKING_POLICY, DRIVING_POLICY, load_supervisor

    if task == "supervisor":
        return load_supervisor(BRAKING_POLICY, DRIVING_POLICY)
    policy = load_policy(record(task), argparse.Namespace(random=False, checkpoint=None))
    return replace(policy, config=replace(policy.config, **EVAL_SETTINGS.get(task, {})))


def evaluate(task: str, policy, episodes: int, runner: EpisodeRunner):
    """``episodes`` evaluation episodes of ``policy``: on town route 0 for the town tasks (Table 3's
    drive), else the task's own episodes."""
    if isinstance(record(task).evaluation, RouteEvaluation):
        return drive_routes(policy, 1, episodes, EVAL_SEED, progress=False, runner=runner)[0][1]
    job = EpisodeJob(policy, num_worlds=getattr(record(task).evaluation, "num_worlds", 1))
    return runner.run(job, episode_seeds(EVAL_SEED, episodes), progress=False)


def evaluation_rows(task: str, episodes: int, workers: list[int], ray: bool) -> list[dict]:
    policy = shipped_policy(task)
    rows, reference = [], None
    for n, on_ray in [(n, False) for n in workers] + ([(max(workers), True)] if ray else []):
        start = time.perf_counter()
        with EpisodeRunner(n, ray=on_ray) as runner:
            done = evaluate(task, policy, episodes, runner)
        wall = time.perf_counter() - start
        outcome = [(e.reason, e.length, e.ret) for e in done]
        reference = reference or outcome
        rows.append({"what": f"eval {task}", "where": runner.where, "workers": n, "wall": wall,
                     "frames": sum(e.length for e in done), "same": outcome == reference})
    return rows


def collection_rows(task: str, frames: int, workers: list[int], ray: bool) -> list[dict]:
    rows = []
    for n, on_ray in [(n, False) for n in workers] + ([(max(workers), True)] if ray else []):
        overrides = {"run.frames": str(frames), "run.workers": str(n), "run.ray": str(on_ray).lower(),
                     "run.eval_interval": str(10 * frames), "run.checkpoint_interval": str(10 * frames),
                     "run.eval_episodes": "1"}
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            result = train(task, "ddqn", 0, f"{out}/run", overrides, progress=False)
            wall = time.perf_counter() - start
        where = "Ray collectors" if on_ray else ("this process" if n == 1 else f"{n} collector processes")
        rows.append({"what": f"train {task}", "where": where, "workers": n, "wall": wall,
                     "frames": result.frames, "same": None})
    return rows


def print_table(rows: list[dict]) -> None:
    print(f"{'run':<16} {'where':<24} {'workers':>7} {'wall s':>8} {'frames':>7} {'frames/s':>9} "
          f"{'speed-up':>8} {'efficiency':>10} {'same results':>12}")
    base = {}
    for row in rows:
        rate = row["frames"] / row["wall"]
        base.setdefault(row["what"], rate)
        speedup = rate / base[row["what"]]
        same = "-" if row["same"] is None else ("yes" if row["same"] else "NO")
        print(f"{row['what']:<16} {row['where']:<24} {row['workers']:>7} {row['wall']:>8.1f} {row['frames']:>7} "
              f"{rate:>9.1f} {speedup:>7.2f}x {speedup / row['workers']:>9.0%} {same:>12}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts (default 1 2)")
    parser.add_argument("--eval-tasks", nargs="*", default=["supervisor", "highway"],
                        help="tasks whose shipped policies are evaluated (town tasks: on route 0)")
    parser.add_argument("--episodes", type=int, nargs="*", default=[8, 60],
                        help="evaluation episodes per row, one count per --eval-tasks entry")
    parser.add_argument("--train-task", default="highway", help="task trained for the collection rows")
    parser.add_argument("--frames", type=int, default=3000, help="training frames per row")
    parser.add_argument("--ray", action="store_true", help="add rows on a local Ray of max(--workers) CPUs")
    args = parser.parse_args()
    workers = sorted(set(args.workers))
    if workers[0] != 1:
        parser.error("--workers must include 1: the speed-ups are against it")
    if len(args.episodes) != len(args.eval_tasks):
        parser.error("--episodes needs one count per --eval-tasks entry")
    rows = [row for task, n in zip(args.eval_tasks, args.episodes) for row in evaluation_rows(task, n, workers, args.ray)]
    rows += collection_rows(args.train_task, args.frames, workers, args.ray)
    print(f"{os.cpu_count()} cores; one torch thread per process; wall time includes world construction "
          "and process start")
    print_table(rows)
    for task in args.eval_tasks:
        mine = [r for r in rows if r["what"] == f"eval {task}"]
        two = next((r for r in mine if r["workers"] == 2 and "worker" in r["where"]), None)
        if two is not None:
            speedup = (two["frames"] / two["wall"]) / (mine[0]["frames"] / mine[0]["wall"])
            print(f"target: eval {task} --workers 2 >= 1.6x --workers 1 with identical results: {speedup:.2f}x, "
                  f"{'identical' if two['same'] else 'NOT identical'} -> "
                  f"{'met' if speedup >= 1.6 and two['same'] else 'NOT met'}")
    print(f"Rerun: python scripts/bench_scaling.py --workers {' '.join(map(str, workers))} --eval-tasks "
          f"{' '.join(args.eval_tasks)} --episodes {' '.join(map(str, args.episodes))} --train-task "
          f"{args.train_task} --frames {args.frames}" + (" --ray" if args.ray else ""))


if __name__ == "__main__":
    main()
