"""The ray task's guides driving on their own: how far a reactive rule gets on the beams.

Each guide of ``mjdrive.tasks.rays`` (``route``: turn towards the shortest street route's
look-ahead point, blind to obstacles; ``gap``: follow the gap, the free heading nearest that
bearing as the beams read it, :mod:`mjdrive.tasks.gap_follow`; ``plan``: the first action of the
best sequence of actions whose predicted path keeps the car's footprint clear of the beams' hits,
:mod:`mjdrive.tasks.arc_planner`) drives the ray task by its own
``guide_action`` on the episodes ``mjdrive eval rays --seed S --episodes N`` draws, from each
start, with the beams of a named ray configuration (``RAY_CONFIGS``, whose inputs the rule reads
as a policy would). It prints, per configuration, guide and start, the share of episodes that
reach the destination, end in a collision or leave the road, and their mean length. These are
the rows a learned policy should beat, and the ceiling of what a guide reward teaches. Rerun with:

    python scripts/rays_guides.py [--configs scan61_route_lead route_lead] [--guides route gap]
        [--episodes 50] [--eval-seed 2024] [--starts corner far_corner]
    python scripts/rays_guides.py --configs scan61_mem6_plan_margin --guides plan gap
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from tqdm import tqdm

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from agents.evaluation.episodes import EVAL_SEED, Episode, Summary, episode_seeds, summarise
from agents.learner.config import RAY_CONFIGS
from agents.registry import train_config
from mjdrive.configs import parse_overrides
from mjdrive.tasks import make_task
from mjdrive.tasks.base import COMPLETED


def drive(config, seeds: list[int], desc: str) -> Summary:
    """The guide's episodes (one per seed), summarised as ``mjdrive eval`` summarises a policy's."""
    task = make_task("rays", config)
    episodes = []
    try:
        for index, seed in enumerate(tqdm(seeds, desc=desc, unit="episode", leave=False)):
            task.reset(seed)
            ret, decisions = 0.0, 0
            while True:
                result = task.step(task.guide_action())
                ret, decisions = ret + result.reward, decisions + 1
                if result.terminated or result.truncated:
                    break
            episodes.append(Episode(index, ret, decisions, int(result.info["reason"])))
    finally:
        task.close()
    return summarise(episodes, COMPLETED)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", choices=sorted(RAY_CONFIGS), default=["scan61_route_lead", "route_lead"])
    parser.add_argument("--guides", nargs="+", choices=("route", "gap", "plan"), default=["route", "gap"])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--eval-seed", type=int, default=EVAL_SEED, help="seed the episodes are drawn from")
    parser.add_argument("--starts", nargs="+", choices=("corner", "far_corner"), default=["corner", "far_corner"])
    args = parser.parse_args()
    seeds = episode_seeds(args.eval_seed, args.episodes)
    print(f"Ray guides driving alone, {args.episodes} episodes per start from seed {args.eval_seed}\n")
    print("| configuration | guide | start | reach | collisions | off road | mean length (decisions) |")
    print("|---|---|---|---|---|---|---|")
    for name in args.configs:
        trained = train_config("rays", parse_overrides(list(RAY_CONFIGS[name]))).task
        for guide in args.guides:
            for start in args.starts:
                row = drive(replace(trained, guide=guide, start=start), seeds, f"{name} {guide} {start}")
                print(f"| {name} | {guide} | {start} | {row.success:.0%} | {row.collisions:.0%} | "
                      f"{row.departures:.0%} | {row.mean_length:.0f} |", flush=True)
    print("\nRerun: python scripts/rays_guides.py --configs " + " ".join(args.configs) + " --guides "
          + " ".join(args.guides) + f" --episodes {args.episodes} --eval-seed {args.eval_seed}")


if __name__ == "__main__":
    main()
