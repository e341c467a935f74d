"""What every task gives back, what every task offers, and the one step they share.

Tasks are plain numpy: a task owns a :class:`~mjdrive.world.World`, turns a
discrete action into controls, steps the world and says what came of it.
:class:`TaskBase` holds the step every task follows (check the action, run
the control periods, end on time); a task supplies its parts. The torchrl
adapter (:mod:`mjdrive.envs`) batches tasks through :class:`Task` alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from mjdrive.vehicle import Controls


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


ACTION_MODES = ("discrete", "continuous")
"""How a task that offers both takes its action: an index into its discrete actions, or CARLA's controls."""
# An action vector's names and bounds have the shape of an observation's, so the same spec class.
CONTROL_SPEC = ObservationSpec(names=("throttle", "steer", "brake"), low=(0.0, -1.0, 0.0), high=(1.0, 1.0, 1.0))
"""The action of a task in ``action_mode="continuous"``: CARLA's controls, in this order (steer
negative to the left)."""


def check_action_mode(owner: str, mode: str) -> None:
    """Refuse an ``action_mode`` outside :data:`ACTION_MODES`, naming ``owner``'s field."""
    if mode not in ACTION_MODES:
        raise ValueError(f"{owner}.action_mode must be one of {ACTION_MODES}, got {mode!r}")


# Why an episode ended, as the number a task writes into ``info["reason"]``.
RUNNING, COLLISION, STOPPED, TIME_LIMIT, COMPLETED, OFF_ROAD, LEFT_MAP = range(7)
REASONS = ("running", "collision", "stopped", "time limit", "completed", "off road", "left the map")


class Task(Protocol):
    """Exactly what :class:`mjdrive.envs.TaskEnv` and the learning side call on a task.

    :class:`TaskBase` implements ``step`` for every task; a task supplies the parts.
    """

    name: str                                               # the registry name ("braking", ...)
    config: object                                          # its frozen config dataclass
    observation_specs: dict[str, ObservationSpec | ImageSpec]
    observation_key: str                                    # the policy's main input
    policy_keys: tuple[str, ...]                            # every input the policy reads, observation_key first
    num_actions: int                                        # discrete actions; unused when control_spec is set
    control_spec: ObservationSpec | None                    # CONTROL_SPEC in continuous mode, else None
    info_keys: tuple[str, ...]                              # the float entries of StepResult.info
    world: object                                           # its World
    on_control_step: Callable[[Task], None] | None          # called after every control period (films)

    @classmethod
    def policy_specs(cls, config) -> dict[str, ObservationSpec | ImageSpec]: ...

    @classmethod
    def action_count(cls, config) -> int: ...

    def reset(self, seed: int, route: int | None = None) -> dict[str, np.ndarray]: ...

    def step(self, action) -> StepResult: ...

    def close(self) -> None: ...


class TaskBase:
    """The step every task shares; subclasses supply its parts.

    One decision (:meth:`step`):

    1. check the action: an integer in [0, num_actions), or, for a task in continuous mode
       (``control_spec`` set), three floats within CARLA's ranges, passed on as
       :class:`~mjdrive.vehicle.Controls`;
    2. ``apply(action)``: the task turns it into what its controllers follow;
    3. for each of ``controls_per_decision`` control periods: ``world.step(controls())``,
       then ``after_control_step()`` (the task's per-period bookkeeping; True ends the
       decision early, e.g. on a collision), then ``on_control_step(self)`` if set;
    4. ``measure()``: read the state the rest of the step judges (Frenet state, neighbours);
    5. ``end_reason()``, ``reward(reason)``, ``observe()`` and ``info()``;
    6. the episode is truncated (reason TIME_LIMIT) after ``max_decisions`` decisions.

    :meth:`reset` draws the episode from ``seed`` through ``begin_episode(rng, route)``
    and returns ``observe()``.
    """

    name: str = "task"
    on_control_step: Callable[[TaskBase], None] | None = None
    control_spec: ObservationSpec | None = None  # CONTROL_SPEC for a task in continuous mode
    controls_per_decision: int = 1
    max_decisions: int = 1

    # --- what the learning side reads from the class, without building a world ------------

    @classmethod
    def policy_specs(cls, config) -> dict[str, ObservationSpec | ImageSpec]:
        """The specs of ``policy_keys`` for ``config``, in that order."""
        raise NotImplementedError

    @classmethod
    def input_keys(cls, config) -> tuple[str, ...]:
        """The inputs the policy reads with ``config``: ``policy_keys``, unless the config adds some
        (the pixel task's junction command)."""
        return tuple(cls.policy_specs(config))

    @classmethod
    def action_count(cls, config) -> int:
        """How many discrete actions the task takes with ``config``."""
        return cls.num_actions

    # --- the template -------------------------------------------------------------------

    def reset(self, seed: int, route: int | None = None) -> dict[str, np.ndarray]:
        """Start an episode drawn from ``seed`` (on ``route``, for the town-route tasks)."""
        self._decisions_left = self.max_decisions
        self.begin_episode(np.random.default_rng(seed), route)
        return self.observe()

    def step(self, action) -> StepResult:
        """One decision; see the class docstring."""
        self.apply(self.checked_action(action))
        for _ in range(self.controls_per_decision):
            self.world.step(self.controls())
            stop = self.after_control_step()
            if self.on_control_step is not None:
                self.on_control_step(self)
            if stop:
                break
        self._decisions_left -= 1
        self.measure()
        reason = self.end_reason()
        reward, terms = self.reward(reason)
        truncated = reason == RUNNING and self._decisions_left <= 0
        observations = self.observe()
        info = {"reason": TIME_LIMIT if truncated else reason, **self.info()}
        return StepResult(observations, float(reward), reason != RUNNING, truncated, terms, info)

    def checked_action(self, action) -> int | Controls:
        """``action`` as ``apply`` takes it: an int index, or the :class:`Controls` of a continuous action."""
        if self.control_spec is not None:
            return continuous_controls(self.name, action)
        if not (isinstance(action, (int, np.integer)) and 0 <= action < self.num_actions):
            raise ValueError(f"{self.name} action must be an integer in [0, {self.num_actions - 1}], got {action!r}")
        return int(action)

    # --- the parts a task supplies ------------------------------------------------------

    def begin_episode(self, rng: np.random.Generator, route: int | None) -> None:
        """Place the ego and whatever the episode needs, drawing from ``rng``."""
        raise NotImplementedError

    def apply(self, action: int | Controls) -> None:
        """Take up a checked ``action`` for the coming decision (Controls in continuous mode)."""
        raise NotImplementedError

    def controls(self):
        """The :class:`~mjdrive.vehicle.Controls` for the next control period."""
        raise NotImplementedError

    def after_control_step(self) -> bool:
        """Bookkeeping after each control period; True ends the decision now (default: a collision)."""
        return self.world.contacts.collided

    def measure(self) -> None:
        """Read, once per decision, the state that the reason, reward, observation and info judge."""

    def end_reason(self) -> int:
        """Why the episode ends now (RUNNING: it goes on); the time limit is the template's."""
        raise NotImplementedError

    def reward(self, reason: int) -> tuple[float, dict[str, float]]:
        """(reward, its named terms) of the decision that ended in ``reason``."""
        raise NotImplementedError

    def observe(self) -> dict[str, np.ndarray]:
        """Every entry of ``observation_specs`` now (cameras render here, when the task has them)."""
        raise NotImplementedError

    def info(self) -> dict[str, float]:
        """The ``info_keys`` other than ``reason``, as floats."""
        raise NotImplementedError

    def close(self) -> None:
        rig = getattr(self, "rig", None)
        if rig is not None:
            rig.close()


def continuous_controls(task: str, action) -> Controls:
    """The :class:`Controls` of a continuous action: a sequence of three finite numbers (throttle,
    steer, brake), shape (3,), within :data:`CONTROL_SPEC`'s bounds; else a ValueError naming the entry
    and its range."""
    values = np.asarray(action) if _numeric(action) else None
    if values is None or values.shape != (CONTROL_SPEC.size,):
        raise ValueError(f"{task} action must be (throttle, steer, brake), three numbers, got {action!r}")
    for name, value, low, high in zip(CONTROL_SPEC.names, values, CONTROL_SPEC.low, CONTROL_SPEC.high):
        if not (np.isfinite(value) and low <= value <= high):
            raise ValueError(f"{task} action {name} must be in [{low:g}, {high:g}], got {float(value)!r}")
    throttle, steer, brake = (float(v) for v in values)
    return Controls(throttle=throttle, steer=steer, brake=brake)


def _numeric(action) -> bool:
    """Whether ``action`` is numbers (not strings or objects), whatever its shape."""
    try:
        return np.asarray(action).dtype.kind in "iuf"
    except (TypeError, ValueError):
        return False


def reject_route(task: TaskBase, route: int | None) -> None:
    """Tasks without town routes take no ``route``."""
    if route is not None:
        raise ValueError(f"the {task.name} task has no routes to choose, got route={route!r}")


def summed(terms: dict[str, float]) -> tuple[float, dict[str, float]]:
    """(sum of ``terms``, ``terms``): the reward of a task whose reward is the sum of its terms."""
    return float(sum(terms.values())), terms


def decisions_in(seconds: float, decision_period: float) -> int:
    """The decisions an episode of ``seconds`` lasts: rounded up to whole decisions (at least one)."""
    return max(1, math.ceil(seconds / decision_period - 1e-9))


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
