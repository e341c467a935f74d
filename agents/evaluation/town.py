"""Seed 000's Table 3: the driving policy or the supervisor over the town's routes.

Each of the first ``routes`` town routes is driven ``runs`` times from its
start among traffic and pedestrians (four worlds at a time in one process, or
in workers: :mod:`agents.evaluation.workers`); route ``r``'s episodes are drawn
from seed ``seed + 1000 r``. The table gives success,
collisions, mean |d| and |phi| per route and over all of them (and, for the
supervisor, its braking metrics); the PNG plots are seed 000's Figs. 7-14
(trajectories, d and phi against time) and the speed and gap of a few runs.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from agents.evaluation.braking import plot_braking
from agents.evaluation.episodes import BRAKING_INPUT, Episode, braking_trace, episode_braking, episode_seeds, summarise
from agents.evaluation.report import plot_d_phi, plot_trajectory, table
from agents.evaluation.workers import EpisodeJob, EpisodeRunner
from agents.learner.policies import Policy
from agents.rules.supervisor import DRIVING, TTC_BRAKE
from mjdrive.perception import PerceptionConfig
from mjdrive.roads import TownConfig, make_town
from mjdrive.tasks import DrivingConfig
from mjdrive.world import DEFAULT_CONTROL_PERIOD

NUM_WORLDS = 4


def town_config(policy: Policy, traffic: int, pedestrians: int) -> DrivingConfig:
    """The drive Table 3 evaluates: each route from its start, among ``traffic`` cars and
    ``pedestrians`` walkers, for up to 240 s (the supervisor's config already says so)."""
    return replace(policy.config, random_start=False, traffic=traffic, pedestrians=pedestrians, max_seconds=240.0)


def drive_routes(policy: Policy, routes: int, runs: int, seed: int, traffic: int = 20, pedestrians: int = 30,
                 progress: bool = True, guide: bool = False,
                 runner: EpisodeRunner | None = None) -> list[tuple[str, list[Episode]]]:
    """[(route label, its episodes)] of ``policy`` on each of the first ``routes`` town routes; with
    ``guide``, the driving task's pure-pursuit guide drives instead (in ``policy.config``)."""
    if not (1 <= routes <= 3):
        raise ValueError(f"--routes must be in [1, 3] (the town has three), got {routes}")
    if runs < 1:
        raise ValueError(f"--runs must be at least 1, got {runs}")
    town = replace(policy, config=town_config(policy, traffic, pedestrians))
    keys = ("acting", BRAKING_INPUT) if policy.task == "supervisor" else ()
    network = make_town(policy.config.town)  # the layout the episodes drive (task.town)
    runner = runner or EpisodeRunner()
    results = []
    for route in range(routes):
        job = EpisodeJob(town, keys, route=route, guide=guide, num_worlds=NUM_WORLDS)
        episodes = runner.run(job, episode_seeds(seed + 1000 * route, runs), progress, f"{policy.task} route {route}")
        results.append((f"{route}: {network.route(route).name}", episodes))
    return results


def braking_for_obstacles(trace: dict[str, np.ndarray], max_range: float = PerceptionConfig().max_range):
    """(T,) bool: the supervisor braked (its braking policy or the TTC rule acted) with an obstacle
    in sight, d_obs short of the sensing range. The braking policy also brakes to hold the town's
    speed with nothing ahead; those brakes have no time to collision."""
    return (trace["acting"] != DRIVING) & (trace[f"{BRAKING_INPUT}[0]"] < max_range - 1e-3)


def supervisor_braking(episodes: list[Episode]):
    """Each supervisor episode's braking metrics: the speed and the perceived gap d_obs, braking
    where :func:`braking_for_obstacles` says so."""
    return [episode_braking(e, DEFAULT_CONTROL_PERIOD, braking_for_obstacles) for e in episodes]


def route_table(record, results: list[tuple[str, list[Episode]]]) -> str:
    """Table 3: one row per route and, with more than one, a row over all of them; for the supervisor
    also its braking metrics and the TTC brake's interventions."""
    supervisor = record.name == "supervisor"

    def row(label, episodes):
        if not supervisor:
            return label, summarise(episodes, record.success)
        interventions = int(sum((e.trace["acting"] == TTC_BRAKE).sum() for e in episodes))
        return label, summarise(episodes, record.success, interventions, supervisor_braking(episodes))

    rows = [row(label, episodes) for label, episodes in results]
    if len(rows) > 1:
        rows.append(row("all", [e for _, episodes in results for e in episodes]))
    return table(rows, record.columns, first="route")


def route_plots(folder: Path, name: str, results: list[tuple[str, list[Episode]]],
                town: TownConfig | None = None) -> list[Path]:
    """Seed 000's Figs. 7-14 for each route (and the supervisor's speed and gap) in the town
    ``town`` (default: the default town); the paths written."""
    network = make_town(town)
    written = []
    for k, (label, episodes) in enumerate(results):
        trajectory = folder / f"{name}_trajectory_route{k}.png"
        plot_trajectory(trajectory, network.route(k), episodes, f"{name}, route {label}")
        d_phi = folder / f"{name}_d_phi_route{k}.png"
        plot_d_phi(d_phi, episodes, DEFAULT_CONTROL_PERIOD, f"{name}, route {label}")
        written += [trajectory, d_phi]
        if name == "supervisor":
            speed_gap = folder / f"{name}_braking_route{k}.png"
            traces = [braking_trace(e, braking_for_obstacles) for e in episodes]
            plot_braking(speed_gap, traces, DEFAULT_CONTROL_PERIOD, f"{name}, route {label}: speed and d_obs")
            written.append(speed_gap)
    return written
