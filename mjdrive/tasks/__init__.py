"""Tasks: observations, actions, rewards and terminations, in plain numpy.

``TASKS`` is the simulator side's registry: each task name with its task class and config
class (the learning side's record of the same name is ``agents.registry``).
:func:`make_task` builds one. Every task follows :class:`~mjdrive.tasks.base.TaskBase`'s step.
"""

from __future__ import annotations

from mjdrive.tasks.actions import (
    BRAKING_ACTIONS,
    DRIVING_ACTIONS,
    TABLE_I,
    ActionConfig,
)
from mjdrive.tasks.base import REASONS, ObservationSpec, StepResult, Task, TaskBase
from mjdrive.tasks.braking import BrakingConfig, BrakingTask
from mjdrive.tasks.driving import DrivingConfig, DrivingTask, SupervisorConfig, SupervisorTask
from mjdrive.tasks.highway import HighwayTask, HighwayTaskConfig
from mjdrive.tasks.meta_actions import META_ACTIONS
from mjdrive.tasks.multilane import MultilaneConfig, MultilaneTask
from mjdrive.tasks.pixels import PixelConfig, PixelTask
from mjdrive.tasks.rays import RAY_ACTIONS, RayConfig, RayTask

TASKS = {
    "braking": (BrakingTask, BrakingConfig),        # seed 000
    "driving": (DrivingTask, DrivingConfig),        # seed 000
    "supervisor": (SupervisorTask, SupervisorConfig),  # seed 000's combined architecture
    "highway": (HighwayTask, HighwayTaskConfig),    # seed 002
    "multilane": (MultilaneTask, MultilaneConfig),  # seed 004
    "pixels": (PixelTask, PixelConfig),             # seed 003
    "rays": (RayTask, RayConfig),                   # seed 001
}


def register_task(name: str, task_class: type, config_class: type) -> None:
    """Make task ``name`` known: ``task_class(config)`` builds it from a ``config_class`` instance.
    The learning side's record of the same name is ``agents.registry.register``."""
    if name in TASKS:
        raise ValueError(f"task {name!r} is already registered")
    TASKS[name] = (task_class, config_class)


def task_config(name: str):
    """A fresh default config of task ``name``."""
    return _entry(name)[1]()


def make_task(name: str, config=None) -> Task:
    """Build task ``name`` (one of ``TASKS``) with ``config`` (default: the paper's)."""
    task_class, config_class = _entry(name)
    config = config if config is not None else config_class()
    if not isinstance(config, config_class):
        raise TypeError(f"task {name!r} takes a {config_class.__name__}, got {type(config).__name__}")
    return task_class(config)


def _entry(name: str):
    if name not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}, got {name!r}")
    return TASKS[name]


__all__ = [
    "BRAKING_ACTIONS",
    "DRIVING_ACTIONS",
    "REASONS",
    "TABLE_I",
    "TASKS",
    "ActionConfig",
    "BrakingConfig",
    "BrakingTask",
    "DrivingConfig",
    "DrivingTask",
    "HighwayTask",
    "HighwayTaskConfig",
    "META_ACTIONS",
    "MultilaneConfig",
    "MultilaneTask",
    "ObservationSpec",
    "PixelConfig",
    "PixelTask",
    "RAY_ACTIONS",
    "RayConfig",
    "RayTask",
    "StepResult",
    "SupervisorConfig",
    "SupervisorTask",
    "Task",
    "TaskBase",
    "make_task",
    "register_task",
    "task_config",
]
