"""torchrl environments over mjdrive's tasks: several worlds batched in one process.

:class:`TaskEnv` is a native ``EnvBase`` with ``batch_size=[B]``: it steps B
task instances (each its own MuJoCo world) in turn. On a 2-core machine one
process with several worlds beats several processes; on bigger machines
``ParallelEnv`` serves copies built by the picklable :class:`TaskFactory`.
``num_worlds=None`` gives one world with no batch dimension (``batch_size=[]``),
as torchrl's ``GymEnv`` has it, for code that expects an unbatched env
(``TaskEnv.register_gym``, ``check_env_specs`` on single steps).

Keys: one observation per task key (``braking_observation``,
``driving_observation``, ``highway_observation`` and ``leader``, ``pixels`` (uint8
images) ...), ``action`` (an index into the task's actions, or the CARLA controls
(throttle, steer, brake) of a task in ``action_mode="continuous"``),
``reward``, ``done``/``terminated``/``truncated``, and ``info`` (what each
step did: ``reason``, speed, d, ... as floats) for evaluation. torchrl has no
info dictionary beside the tensordict, so ``info`` is an entry of the output,
apart from the policy's inputs: a policy reads ``task.policy_keys`` and the
replay buffer drops ``info``; torchrl's bridge to gymnasium moves it to
gymnasium's info dictionary, out of the observation:
``TaskEnv.register_gym(id, factory=TaskFactory(task), num_worlds=None, info_keys=[INFO_KEY])``
(mjdrive's own ids, :mod:`mjdrive.gym_envs`, also pass gymnasium's ``check_env``).
With ``chase_view=(width, height)`` each step also renders the chase camera into
``chase_view`` ((height, width, 3) uint8 RGB), which torchrl's ``VideoRecorder``
(``in_keys=["chase_view"]``) films for any policy.

Beside torchrl's API: :meth:`TaskEnv.plan_episodes` gives the seeds of the
next episodes (so an evaluation split over processes replays the same ones),
:meth:`TaskEnv.use_routes` fixes the town route each world resets onto, :meth:`TaskEnv.set_control_step_hook` lets a film or a
rule see every control period, and :meth:`TaskEnv.call` reads a task's own
state for a baseline (the driving task's guide).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from mjdrive.render import CameraView
from mjdrive.scene import CHASE_CAMERA
from mjdrive.tasks import make_task
from mjdrive.tasks.base import ImageSpec

CHASE_VIEW_KEY = "chase_view"
INFO_KEY = "info"


@dataclass(frozen=True)
class TaskFactory:
    """Builds one task: picklable, so worker processes can call it."""

    name: str
    config: Any = None

    def __call__(self):
        return make_task(self.name, self.config)


class TaskEnv(EnvBase):
    """``num_worlds`` instances of one task as a batched torchrl environment.

    Each episode's randomness comes from one seed: the next one of a plan
    (:meth:`plan_episodes`), or else one drawn from the environment's generator
    (set by :meth:`set_seed`), so a seeded environment replays the same
    episodes. :attr:`episode_index` says which episode each world is in: resets
    are numbered in order from 0 (a plan restarts the count), and a world past
    the end of its plan is at -1.
    """

    def __init__(self, factory: TaskFactory, num_worlds: int | None = 1, seed: int = 0,
                 chase_view: tuple[int, int] | None = None):
        if num_worlds is not None and not (isinstance(num_worlds, int) and 1 <= num_worlds <= 64):
            raise ValueError(f"num_worlds must be None (one unbatched world) or an integer in [1, 64], "
                             f"got {num_worlds!r}")
        self.batched = num_worlds is not None
        n = num_worlds if self.batched else 1
        super().__init__(batch_size=torch.Size([n] if self.batched else []), device="cpu")
        self.tasks = [factory() for _ in range(n)]
        first = self.tasks[0]
        self.info_keys = tuple(first.info_keys)
        self._cameras = self._chase_cameras(chase_view)
        self._make_specs(first)
        self._rng = np.random.default_rng(seed)
        self._last = {key: np.zeros((n, *spec.shape), _dtype_of(spec))
                      for key, spec in first.observation_specs.items()}
        if self._cameras:
            width, height = chase_view
            self._last[CHASE_VIEW_KEY] = np.zeros((n, height, width, 3), np.uint8)
        self._routes: list[int | None] = [None] * n
        self._plan: list[int] | None = None
        self._resets = 0
        self.episode_index = [-1] * n

    def _chase_cameras(self, chase_view: tuple[int, int] | None) -> list[CameraView]:
        """One chase camera per world (each its own OpenGL context), or none."""
        if chase_view is None:
            return []
        if not (isinstance(chase_view, (tuple, list)) and len(chase_view) == 2
                and all(isinstance(v, int) and 16 <= v <= 4096 for v in chase_view)):
            raise ValueError(f"chase_view must be None or (width, height) in pixels, each an integer in "
                             f"[16, 4096], got {chase_view!r}")
        width, height = chase_view
        return [CameraView(task.world.model, width, height, CHASE_CAMERA) for task in self.tasks]

    def _make_specs(self, task) -> None:
        b = self.batch_size
        observations = {key: _torch_spec(spec, b) for key, spec in task.observation_specs.items()}
        if self._cameras:
            height, width = self._cameras[0].height, self._cameras[0].width
            observations[CHASE_VIEW_KEY] = Bounded(low=0, high=255, shape=(*b, height, width, 3), dtype=torch.uint8)
        info = Composite({k: Unbounded(shape=b, dtype=torch.float32) for k in self.info_keys}, shape=b)
        self.observation_spec = Composite(**observations, **{INFO_KEY: info}, shape=b)
        controls = getattr(task, "control_spec", None)  # a task in action_mode="continuous"
        if controls is None:
            self.action_spec = Categorical(task.num_actions, shape=b, dtype=torch.int64)
        else:
            self.action_spec = _torch_spec(controls, b)
        self.reward_spec = Unbounded(shape=(*b, 1), dtype=torch.float32)
        self.done_spec = Composite(
            done=Categorical(2, shape=(*b, 1), dtype=torch.bool),
            terminated=Categorical(2, shape=(*b, 1), dtype=torch.bool),
            truncated=Categorical(2, shape=(*b, 1), dtype=torch.bool),
            shape=b,
        )

    def set_control_step_hook(self, hook) -> None:
        """Call ``hook(task)`` after every control period of every world (films, a rule that watches each period); None removes it."""
        for task in self.tasks:
            task.on_control_step = hook

    def call(self, method: str) -> list:
        """``method()`` of each world's task, in world order: for baselines that act on a task's own
        state (the driving task's ``guide_action``)."""
        return [getattr(task, method)() for task in self.tasks]

    def plan_episodes(self, seeds: list[int] | None) -> None:
        """The seeds of the next episodes, in the order worlds reset (episode k of the plan gets
        ``seeds[k]``); worlds that reset past its end draw from the generator, at index -1.
        None goes back to the generator alone."""
        self._plan = None if seeds is None else [int(s) for s in seeds]
        self._resets = 0

    def use_routes(self, routes: list[int | None]) -> None:
        """Fix the route each world resets onto (driving tasks); None draws from the config."""
        if len(routes) != len(self.tasks):
            raise ValueError(f"routes must give one entry per world ({len(self.tasks)}), got {len(routes)}")
        self._routes = list(routes)

    # --- EnvBase ----------------------------------------------------------------------------

    def _set_seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)
        self._resets = 0

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = len(self.tasks)
        mask = np.ones(n, dtype=bool)
        if tensordict is not None and "_reset" in tensordict:
            mask = tensordict.get("_reset").reshape(n).numpy()
        for i in np.flatnonzero(mask):
            seed = self._next_seed(i)
            observations = self.tasks[i].reset(seed, route=self._routes[i])
            for key, value in observations.items():
                self._last[key][i] = value
            self._film(i)
        false = np.zeros((n, 1), dtype=bool)
        info = {k: np.zeros(n, np.float32) for k in self.info_keys}
        return self._output(info, done={"done": false, "terminated": false, "truncated": false})

    def _next_seed(self, world: int) -> int:
        """The seed of ``world``'s next episode, and its index in :attr:`episode_index`."""
        k, self._resets = self._resets, self._resets + 1
        if self._plan is None:
            self.episode_index[world] = k
            return int(self._rng.integers(2**31))
        if k < len(self._plan):
            self.episode_index[world] = k
            return self._plan[k]
        self.episode_index[world] = -1
        return int(self._rng.integers(2**31))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        n = len(self.tasks)
        actions = self._actions(tensordict.get("action"))
        reward = np.zeros((n, 1), np.float32)
        terminated = np.zeros((n, 1), bool)
        truncated = np.zeros((n, 1), bool)
        info = {k: np.zeros(n, np.float32) for k in self.info_keys}
        for i, (task, action) in enumerate(zip(self.tasks, actions)):
            result = task.step(action)
            for key, value in result.observations.items():
                self._last[key][i] = value
            self._film(i)
            reward[i, 0], terminated[i, 0], truncated[i, 0] = result.reward, result.terminated, result.truncated
            for k in self.info_keys:
                info[k][i] = result.info[k]
        return self._output(info, reward=reward,
                            done={"done": terminated | truncated, "terminated": terminated, "truncated": truncated})

    def _actions(self, action: torch.Tensor) -> list:
        """One action per world: an int index, or a float32 (3,) array of CARLA controls."""
        n = len(self.tasks)
        if isinstance(self.action_spec, Categorical):
            return [int(a) for a in action.reshape(n).tolist()]
        return list(action.reshape(n, -1).to(torch.float32).numpy())

    def _film(self, world: int) -> None:
        if self._cameras:
            self._last[CHASE_VIEW_KEY][world] = self._cameras[world].render(self.tasks[world].world.data)

    def _output(self, info: dict[str, np.ndarray], reward: np.ndarray | None = None,
                done: dict[str, np.ndarray] | None = None) -> TensorDict:
        """The tensordict of the worlds' latest observations, ``info`` and the given reward and done
        flags, each (n, ...) here; without a batch dimension when the env is unbatched."""
        def out(array: np.ndarray) -> torch.Tensor:
            tensor = torch.from_numpy(array.copy())
            return tensor if self.batched else tensor[0]

        entries = {key: out(value) for key, value in self._last.items()}
        entries[INFO_KEY] = TensorDict({k: out(v) for k, v in info.items()}, batch_size=self.batch_size)
        if reward is not None:
            entries["reward"] = out(reward)
        entries.update({key: out(value) for key, value in (done or {}).items()})
        return TensorDict(entries, batch_size=self.batch_size)

    def close(self, *, raise_if_closed: bool = True) -> None:
        for camera in getattr(self, "_cameras", []):
            camera.close()
        self._cameras = []
        for task in getattr(self, "tasks", []):
            task.close()
        self.tasks = []
        super().close(raise_if_closed=raise_if_closed)


def _dtype_of(spec) -> type:
    return np.uint8 if isinstance(spec, ImageSpec) else np.float32


def _torch_spec(spec, batch: torch.Size) -> Bounded:
    """The batched torchrl spec of one task observation: uint8 pixels in [0, 255], or a
    float32 vector within its bounds."""
    if isinstance(spec, ImageSpec):
        return Bounded(low=0, high=255, shape=(*batch, *spec.shape), dtype=torch.uint8)
    return Bounded(low=torch.tensor(spec.low, dtype=torch.float32).expand(*batch, spec.size),
                   high=torch.tensor(spec.high, dtype=torch.float32).expand(*batch, spec.size),
                   shape=(*batch, spec.size), dtype=torch.float32)


def make_env(task: str, config=None, num_worlds: int | None = 1, seed: int = 0,
             chase_view: tuple[int, int] | None = None) -> TaskEnv:
    """A seeded :class:`TaskEnv` of ``num_worlds`` worlds of task ``task`` (None: one world, unbatched),
    rendering the chase view into ``chase_view`` at (width, height) pixels when given."""
    env = TaskEnv(TaskFactory(task, config), num_worlds, seed, chase_view)
    env.set_seed(seed)
    return env
