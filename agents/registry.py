"""The learning side's one registry: a task name -> everything ``mjdrive train``, ``eval`` and
``rollout`` need of it.

The simulator side's registry (:data:`mjdrive.tasks.TASKS`) gives each name its task class
and config class; the task class gives the policy's inputs, their specs and the action
count. This record adds the rest: the training config, how success is judged, the shipped
policy, how the task is evaluated and filmed, and its table's columns. Adding a task is
one task file, one line in ``TASKS`` and one :class:`TaskRecord` here (docs/adding_a_task.md).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

from agents.evaluation.commands import (
    AvoidanceEvaluation,
    DensityEvaluation,
    EpisodesEvaluation,
    RouteEvaluation,
)
from agents.film import (
    as_configured,
    generic_overlay,
    highway_film_task,
    meta_action_overlay,
    pixels_film_task,
    pixels_overlay,
    rays_film_task,
    rays_overlay,
    supervisor_overlay,
    town_film_task,
)
from agents.learner.config import (
    BrakingTrainConfig,
    DrivingTrainConfig,
    HighwayTrainConfig,
    MultilaneTrainConfig,
    PixelTrainConfig,
    RayTrainConfig,
)
from agents.learner.policies import POLICY_DIR
from mjdrive.configs import override
from mjdrive.tasks.base import COMPLETED, STOPPED, TIME_LIMIT


def _unchanged(config):
    return config


@dataclass(frozen=True)
class TaskRecord:
    """What the learning side needs of one task (its name is a key of ``mjdrive.tasks.TASKS``)."""

    name: str
    train_config: type | None           # its training config (task, dqn, run, ...); None: not trained itself
    success: int                        # the reason a successful episode ends in (mjdrive.tasks.base)
    columns: tuple[str, ...]            # its table's columns: keys of agents.evaluation.report.COLUMNS
    evaluation: object                  # how `mjdrive eval` runs it (agents.evaluation.commands)
    shipped: Path | None = None         # the shipped policy file
    evaluation_task: Callable = _unchanged  # the task config greedy evaluations run in, from the trained one
    film_task: Callable = as_configured     # (task config, RolloutConfig) -> both, set for a film
    film_overlay: Callable = generic_overlay  # (td, task, panel side) -> (overlay text, side panel or None)
    film_scene: str = "town"            # the scene `mjdrive rollout --policy NAME` drives by default
    routes: bool = False                # its episodes start on a town route that a caller may choose
    summary: str = ""                   # one line for `mjdrive eval --help`: what the evaluation reports


_BRAKING_COLUMNS = ("median_ttc_at_onset", "median_peak_decel", "max_peak_decel", "median_peak_jerk")
_TOWN_COLUMNS = ("runs", "success", "collisions", "mean_abs_d", "mean_abs_phi")
_SENSOR_COLUMNS = ("runs", "success", "collisions", "departures", "mean_abs_d", "length_spread", "return_spread")


def _corner_start(config):
    """The ray task is evaluated from its corner (training starts anywhere on the streets);
    ``task.start=far_corner`` on the command line evaluates the other direction."""
    return replace(config, start="corner")


REGISTRY: dict[str, TaskRecord] = {record.name: record for record in (
    TaskRecord("braking", BrakingTrainConfig, STOPPED,
               ("runs", "success", "collisions", "median_final_gap", *_BRAKING_COLUMNS, "mean_return"),
               EpisodesEvaluation(episodes=100, num_worlds=4, braking=True), POLICY_DIR / "braking_ddqn_seed0.pt",
               film_scene="highway", summary="seed 000's braking policy on random placements: stops, final gap, "
                                             "TTC at brake onset, peak deceleration and jerk"),
    TaskRecord("driving", DrivingTrainConfig, COMPLETED, (*_TOWN_COLUMNS, "mean_return"), RouteEvaluation(),
               POLICY_DIR / "driving_ddqn_seed0.pt", film_task=town_film_task, routes=True,
               summary="seed 000's driving policy (or its guide) over the town's routes: Table 3 and Figs. 7-14"),
    TaskRecord("supervisor", None, COMPLETED,
               (*_TOWN_COLUMNS, "median_stop_gap", *_BRAKING_COLUMNS, "interventions", "mean_return"),
               RouteEvaluation(supervisor=True), film_task=town_film_task, film_overlay=supervisor_overlay,
               routes=True, summary="seed 000's supervisor (braking over driving policy) over the town's routes: "
                                    "Table 3 with braking metrics"),
    TaskRecord("highway", HighwayTrainConfig, TIME_LIMIT,
               ("runs", "mean_return", "mean_duration", "success", "collisions"), DensityEvaluation(),
               POLICY_DIR / "highway_table3_select64_40k_polyak_ddqn_seed0.pt", film_task=highway_film_task,
               film_overlay=meta_action_overlay, film_scene="highway",
               summary="seed 002's policy at each traffic density beside its Tables 4-7"),
    TaskRecord("multilane", MultilaneTrainConfig, TIME_LIMIT,
               ("runs", "success", "collisions", "mean_return", "mean_duration"), AvoidanceEvaluation(),
               POLICY_DIR / "multilane_ddqn_seed0.pt", film_task=highway_film_task,
               film_overlay=meta_action_overlay, film_scene="highway",
               summary="seed 004's policy without and with its collision-avoidance layer, same episodes"),
    TaskRecord("pixels", PixelTrainConfig, COMPLETED, _SENSOR_COLUMNS, EpisodesEvaluation(baseline=True, latency=True),
               POLICY_DIR / "pixels_masks64_guide_60k_ddqn_seed0.pt", film_task=pixels_film_task, film_overlay=pixels_overlay,
               routes=True, summary="seed 003's camera policy beside uniform-random steering on the same episodes"),
    TaskRecord("rays", RayTrainConfig, COMPLETED,
               (*(c for c in _SENSOR_COLUMNS if c != "mean_abs_d"), "interventions"),
               EpisodesEvaluation(baseline=True, shield=True), POLICY_DIR / "rays_scan61_mem6_plan_margin_dqn_seed1.pt",
               evaluation_task=_corner_start, film_task=rays_film_task, film_overlay=rays_overlay,
               summary="seed 001's ray policy from the town's corner beside uniform-random actions; "
                       "--shield: each also behind the ray shield"),
)}


def register(task: TaskRecord) -> None:
    """Make ``task`` known to ``mjdrive train``, ``eval`` and ``rollout``; its name must already be a
    task of ``mjdrive.tasks.TASKS`` (``mjdrive.tasks.register_task``)."""
    from mjdrive.tasks import TASKS

    if task.name in REGISTRY:
        raise ValueError(f"task {task.name!r} is already registered")
    if task.name not in TASKS:
        raise ValueError(f"register the task {task.name!r} with mjdrive.tasks.register_task first")
    REGISTRY[task.name] = task


def record(name: str) -> TaskRecord:
    """The record of task ``name``."""
    if name not in REGISTRY:
        raise ValueError(f"task must be one of {sorted(REGISTRY)}, got {name!r}")
    return REGISTRY[name]


def trainable() -> list[str]:
    """The names of the tasks `mjdrive train` trains."""
    return sorted(name for name, r in REGISTRY.items() if r.train_config is not None)


def train_config(name: str, overrides: dict[str, str] | None = None):
    """A fresh training config for task ``name`` with dotted ``overrides`` applied."""
    config_class = record(name).train_config
    if config_class is None:
        raise ValueError(f"the {name} task is not trained itself (it combines trained policies); "
                         f"train one of {trainable()}")
    return override(config_class(), overrides or {})
