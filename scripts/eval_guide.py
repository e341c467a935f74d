"""The guide pi_sub (pure pursuit snapped to Table I's steering) on the town's routes.

It is the driving reward's reference and a baseline for the learned driving
policy. This measures it on each route, without traffic, for two values of
``ActionConfig.turn_steer``: Table I's 0.6 and mjdrive's default 0.8 (this
car's full lock is 32 degrees, CARLA's cars' about 70). Rerun with:

    python scripts/eval_guide.py [--speed-limit 6.0]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from mjdrive.tasks import ActionConfig, DrivingConfig, DrivingTask
from mjdrive.tasks.base import REASONS


def drive(task: DrivingTask, route: int) -> tuple[str, float, float, float]:
    """(how it ended, mean |d| m, max |d| m, seconds) driving ``route`` with the guide."""
    task.reset(0, route=route)
    d = []
    while True:
        result = task.step(task.guide_action())
        d.append(abs(result.info["d"]))
        if result.terminated or result.truncated:
            return REASONS[int(result.info["reason"])], float(np.mean(d)), float(np.max(d)), \
                len(d) * task.world.control_period


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed-limit", type=float, default=ActionConfig().speed_limit)
    args = parser.parse_args()
    print("| turn steer | route | ended | mean abs d (m) | max abs d (m) | time (s) |")
    print("|---|---|---|---|---|---|")
    for turn in (0.6, 0.8):
        config = replace(DrivingConfig(traffic=0, random_start=False),
                         actions=ActionConfig(turn_steer=turn, speed_limit=args.speed_limit))
        task = DrivingTask(config)
        for route in range(3):
            ended, mean_d, max_d, seconds = drive(task, route)
            name = task.world.network.route(route).name
            print(f"| {turn} | {route}: {name} | {ended} | {mean_d:.3f} | {max_d:.2f} | {seconds:.1f} |")
        task.close()


if __name__ == "__main__":
    main()
