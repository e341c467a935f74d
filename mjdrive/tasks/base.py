"""What every task gives back, and what every task offers.

Tasks are plain numpy: a task owns a :class:`~mjdrive.world.World`, turns a
discrete action into controls, steps the world and says what came of it.
The torchrl adapter (:mod:`mjdrive.envs`) batches tasks without knowing any.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class ObservationSpec:
    """One observation vector: its named entries and their bounds (SI units)."""

    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def shape(self) -> tuple[int, ...]:
        return (self.size,)


@dataclass(frozen=True)
class ImageSpec:
    """One image observation: uint8 pixels of ``shape`` (channels, height, width), 0 to 255."""

    shape: tuple[int, int, int]

    def validate(self) -> None:
        if len(self.shape) != 3 or any(not (1 <= n <= 4096) for n in self.shape):
            raise ValueError(f"ImageSpec.shape must be (channels, height, width) in [1, 4096], got {self.shape!r}")


@dataclass
class StepResult:
    """What one step did.

    Attributes:
        observations: key -> float32 vector (or uint8 image, for an :class:`ImageSpec`),
            one per key of ``Task.observation_specs``.
        reward: the task's reward for the step.
        terminated: the episode ended in a state of the task (collision, goal, off road).
        truncated: the episode was cut by the time limit.
        reward_terms: name -> value of each term the reward sums.
        info: what happened, for logs and evaluation (reason, speed, d, phi, ...).
    """

    observations: dict[str, np.ndarray]
    reward: float
    terminated: bool
    truncated: bool
    reward_terms: dict[str, float] = field(default_factory=dict)
    info: dict[str, float | str] = field(default_factory=dict)


# Why an episode ended, as the number a task writes into ``info["reason"]``.
RUNNING, COLLISION, STOPPED, TIME_LIMIT, COMPLETED, OFF_ROAD, LEFT_MAP = range(7)
REASONS = ("running", "collision", "stopped", "time limit", "completed", "off road", "left the map")


class Task(Protocol):
    """The interface :class:`mjdrive.envs.TaskEnv` relies on."""

    observation_specs: dict[str, ObservationSpec | ImageSpec]
    observation_key: str          # the entry of observation_specs its policy reads
    # policy_keys (optional): every entry its policy reads, observation_key first (pixels: image, speed)
    num_actions: int
    info_keys: tuple[str, ...]

    def reset(self, seed: int) -> dict[str, np.ndarray]: ...

    def step(self, action: int) -> StepResult: ...

    def close(self) -> None: ...


def observation_vector(spec: ObservationSpec, values: dict[str, float]) -> np.ndarray:
    """The float32 vector of ``values`` in ``spec``'s order, clipped to its bounds."""
    vector = np.array([values[name] for name in spec.names], dtype=np.float32)
    return np.clip(vector, spec.low, spec.high).astype(np.float32)


def start_on_route(world, rng: np.random.Generator, routes, random_start: bool, max_speed: float,
                   route: int | None = None) -> tuple[float, float]:
    """Reset ``world`` onto ``route`` (default: drawn from ``routes``): at its start from rest, or
    with ``random_start`` anywhere along its first 70 % at up to ``max_speed`` (m/s); traffic is
    seeded from ``rng``. Returns the start's arc length s (m) and speed (m/s)."""
    route = int(rng.choice(routes)) if route is None else route
    length = world.network.route(route).length
    s = rng.uniform(0.0, 0.7 * length) if random_start else 0.0
    speed = rng.uniform(0.0, max_speed) if random_start else 0.0
    world.reset(route, s=s, speed=speed, seed=int(rng.integers(2**31)))
    return s, speed


def policy_keys(task) -> tuple[str, ...]:
    """The observation entries ``task``'s policy reads, its ``observation_key`` first."""
    return tuple(getattr(task, "policy_keys", (task.observation_key,)))
