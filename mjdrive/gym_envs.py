"""mjdrive's tasks as gymnasium environments: ``gymnasium.make("mjdrive/Highway-v0")``.

Importing this module registers one id per task of :data:`mjdrive.tasks.TASKS` (:data:`IDS`):
``mjdrive/Braking-v0``, ``Driving-v0``, ``Supervisor-v0``, ``Highway-v0``, ``Multilane-v0``,
``Pixels-v0`` and ``Rays-v0``. gymnasium 1.x has no plugin entry points (they were removed
in 1.0), so a script imports this module first, as highway-env users ``import highway_env``::

    import gymnasium
    import mjdrive.gym_envs  # registers the mjdrive/ ids

    env = gymnasium.make("mjdrive/Highway-v0", config={"vehicles": "[20]"}, render_mode="rgb_array")

or names the module in the id: ``gymnasium.make("mjdrive.gym_envs:mjdrive/Highway-v0")``.

:class:`MjdriveEnv` is one task (plain numpy, one world), not the batched torchrl
:class:`mjdrive.envs.TaskEnv`; both draw each episode's seed from the same stream, so the
gymnasium env reset with ``seed=s`` replays ``make_env(task, config, 1, s)``'s episodes.
gymnasium is an optional dependency (the extra ``gym``: ``pip install -e '.[gym]'``); only this
module needs it.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from mjdrive.configs import override
from mjdrive.render import CameraView
from mjdrive.scene import CHASE_CAMERA
from mjdrive.tasks import TASKS, make_task, task_config
from mjdrive.tasks.base import ImageSpec, ObservationSpec

NAMESPACE = "mjdrive"
IDS: dict[str, str] = {}
"""Task name -> its registered gymnasium id, e.g. "highway" -> "mjdrive/Highway-v0"."""
RENDER_WIDTH, RENDER_HEIGHT = 640, 360  # the chase view's default size (pixels), as `mjdrive rollout`'s


class MjdriveEnv(gymnasium.Env):
    """One mjdrive task as a ``gymnasium.Env``.

    Args:
        task: a task name of :data:`mjdrive.tasks.TASKS` ("highway", ...).
        config: the task's config: None (the task's defaults), a ready config dataclass
            (e.g. ``HighwayTaskConfig(...)``), or a dict of dotted overrides exactly as
            ``mjdrive train`` takes them, ``{"vehicles": "[20]", "actions.max_decel": 6.0}``
            (values as strings or plain values; a leading ``task.`` is accepted). An unknown
            key raises ValueError naming it and the valid keys.
        render_mode: None, or "rgb_array": :meth:`render` returns the chase view.
        render_width, render_height: the chase view's size (pixels).

    Observation: the inputs the task's policy reads (``task.policy_keys``), not every array
    the task computes (the highway's ``leader`` is for rule-based baselines only).

    - One policy key (every task but two): a float32 ``Box`` of that vector, its bounds the
      task's (SI units; the task clips into them).
    - Several keys: a ``Dict`` of them. ``supervisor``: ``driving_observation`` (3,) and
      ``braking_observation`` (3,); ``pixels``: ``pixels``, a uint8 (1, 128, 128) grayscale
      image (channels first, 0-255) and ``pixels_speed``, the ego speed (1,) in m/s, since
      one frame shows no speed.

    Action: ``Discrete(num_actions)``, the task's action index; for the driving and pixel tasks
    in ``action_mode="continuous"`` (``config={"action_mode": "continuous"}``), a float32 ``Box``
    of CARLA's controls (throttle, steer, brake) in [0, 1] x [-1, 1] x [0, 1], steer negative
    to the left.

    Reward, terminated, truncated: the task's. Truncation is the task's own time limit, so
    no ``TimeLimit`` wrapper is registered (``max_episode_steps`` is None).

    Info: :meth:`reset` returns ``{}``; :meth:`step` returns ``task.info_keys`` as floats (numpy
    float64, a Python float too), ``reason`` first: an index into :data:`mjdrive.tasks.REASONS`
    (0 running, 1 collision ...).

    Seeding: ``reset(seed=s)`` seeds :attr:`np_random`, and every reset takes its episode's
    seed as the next ``np_random.integers(2**31)``: the draw :class:`~mjdrive.envs.TaskEnv`
    makes from ``numpy.random.default_rng(s)``, so the same seed gives the same episodes here
    and in the torchrl env.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": None}  # fps set per task in __init__

    def __init__(self, task: str, config: Any = None, render_mode: str | None = None,
                 render_width: int = RENDER_WIDTH, render_height: int = RENDER_HEIGHT):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.task = make_task(task, task_config_from(task, config))
        self.render_mode = render_mode
        self._render_size = (render_width, render_height)
        self._camera: CameraView | None = None
        self._keys = self.task.policy_keys
        specs = type(self.task).policy_specs(self.task.config)
        if len(self._keys) == 1:
            self.observation_space = _space(specs[self._keys[0]])
        else:
            self.observation_space = spaces.Dict({key: _space(specs[key]) for key in self._keys})
        controls = self.task.control_spec
        self.action_space = spaces.Discrete(self.task.num_actions) if controls is None else _space(controls)
        decision_period = self.task.controls_per_decision * self.task.world.control_period  # s
        self.metadata = {**self.metadata, "render_fps": 1.0 / decision_period}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``options`` may hold ``route`` (an int) for the town-route tasks
        (driving, supervisor, pixels). Returns (observation, ``{}``)."""
        super().reset(seed=seed)
        options = dict(options or {})
        route = options.pop("route", None)
        if options:
            raise ValueError(f"reset options may hold only 'route', got {sorted(options)}")
        episode_seed = int(self.np_random.integers(2**31))
        return self._observation(self.task.reset(episode_seed, route=route)), {}

    def step(self, action):
        """One decision of the task. Returns (observation, reward, terminated, truncated, info)."""
        if isinstance(self.action_space, spaces.Discrete):
            if not self.action_space.contains(action):
                raise ValueError(f"{self.task.name} action must be an integer in [0, {self.action_space.n - 1}], "
                                 f"got {action!r}")
            action = int(action)
        result = self.task.step(action)  # a continuous action is checked by the task, naming the control
        # numpy float64 (a Python float too): torchrl's GymWrapper reads an info value's dtype.
        info = {key: np.float64(result.info[key]) for key in self.task.info_keys}
        return (self._observation(result.observations), float(result.reward),
                bool(result.terminated), bool(result.truncated), info)

    def render(self) -> np.ndarray | None:
        """The chase view now, (render_height, render_width, 3) uint8 RGB; None without a render_mode."""
        if self.render_mode is None:
            return None
        if self._camera is None:  # an OpenGL context of its own: made only when first asked for
            width, height = self._render_size
            self._camera = CameraView(self.task.world.model, width, height, CHASE_CAMERA)
        return self._camera.render(self.task.world.data)

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()
            self._camera = None
        if getattr(self, "task", None) is not None:
            self.task.close()
            self.task = None

    def _observation(self, observations: dict[str, np.ndarray]):
        # Copies: the caller keeps what it is given, and the task may reuse its arrays.
        if len(self._keys) == 1:
            return np.array(observations[self._keys[0]], copy=True)
        return {key: np.array(observations[key], copy=True) for key in self._keys}


def task_config_from(task: str, config: Any):
    """The config of ``task`` that ``config`` describes: None (the defaults), a config dataclass
    of the task (used as it is), or a dict of dotted overrides (``"sensors.camera_width"``,
    also ``"task.sensors.camera_width"``) parsed as ``mjdrive train`` parses them."""
    if config is None or dataclasses.is_dataclass(config):
        return config  # make_task checks the dataclass is the task's
    if not isinstance(config, dict):
        raise TypeError(f"config must be None, a dict of dotted overrides or a task config, "
                        f"got {type(config).__name__}")
    overrides = {key.removeprefix("task."): value for key, value in config.items()}
    return override(task_config(task), overrides)


def gym_id(task: str) -> str:
    """The gymnasium id of task ``task``: "highway" -> "mjdrive/Highway-v0"."""
    return f"{NAMESPACE}/{task.capitalize()}-v0"


def register_envs() -> None:
    """Register an id for each task of :data:`mjdrive.tasks.TASKS` with gymnasium, and list it in
    :data:`IDS`. Ids already registered are left as they are, so calling this again registers only
    tasks added since (``mjdrive.tasks.register_task``)."""
    for name in TASKS:
        env_id = IDS[name] = gym_id(name)
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=f"{__name__}:MjdriveEnv", kwargs={"task": name},
                               max_episode_steps=None)


def _space(spec: ObservationSpec | ImageSpec) -> spaces.Box:
    if isinstance(spec, ImageSpec):
        return spaces.Box(0, 255, shape=spec.shape, dtype=np.uint8)
    return spaces.Box(np.array(spec.low, np.float32), np.array(spec.high, np.float32), dtype=np.float32)


register_envs()
