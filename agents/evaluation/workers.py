"""Evaluation episodes in this process, in worker processes, or as Ray tasks, with the same results.

An evaluation is a plan: one seed per episode (:func:`~agents.evaluation.episodes.episode_seeds`).
Episode k depends on its seed alone (the task draws everything from it, the policy is greedy,
and uniform-random actions are drawn from the same seed), so it is the same episode whichever
world, process or machine runs it. :class:`EpisodeRunner` runs a plan:

* ``workers=1``: in this process, ``job.num_worlds`` worlds batched in one environment;
* ``workers=N``: N worker processes (``spawn``, one torch thread each), one world each,
  taking the episodes one at a time from a shared queue, so long and short episodes balance;
* ``ray=True`` (or ``RAY_ADDRESS`` set): one Ray task per episode on the cluster that
  ``ray.init()`` joins (a local one when there is none; ``workers`` then caps its CPUs).

Each worker builds the job's environment and actor once and keeps them for the job's later
episodes. The results come back in plan order, with one progress bar over all of them.
"""

from __future__ import annotations

import uuid
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from multiprocessing import get_context

from tqdm import tqdm

from agents.cluster import import_ray, inherit_worker_env, ray_init_options, use_ray
from agents.evaluation.episodes import Episode, run_episodes
from agents.learner.policies import GuidePolicy, Policy
from agents.rules.avoidance import AvoidanceConfig, AvoidanceLayer
from agents.rules.ray_shield import RayShield, shield_config
from mjdrive.envs import make_env


@dataclass(frozen=True)
class EpisodeJob:
    """Everything a process needs to run episodes of one policy: the policy (its actor and task
    config), the entries to record per step, the town route to drive (None: the task draws it),
    the driving task's guide in place of the policy, seed 004's layer or the ray shield over it, and
    how many worlds to batch when it runs in this process."""

    policy: Policy
    keys: tuple[str, ...] = ()
    route: int | None = None
    guide: bool = False
    avoidance: AvoidanceConfig | None = None
    shield: bool = False
    num_worlds: int = 1
    key: str = field(default_factory=lambda: uuid.uuid4().hex, compare=False)

    def build(self, num_worlds: int):
        """(environment, actor) of ``num_worlds`` worlds for this job's episodes."""
        config = shield_config(self.policy.task, self.policy.config) if self.shield else self.policy.config
        env = make_env(self.policy.task, config, num_worlds)
        if self.route is not None:
            env.use_routes([self.route] * num_worlds)
        actor = GuidePolicy(env) if self.guide else self.policy.actor_for(env)
        if self.avoidance is not None and self.avoidance.enabled:
            actor = AvoidanceLayer(actor, self.avoidance)
        if self.shield:
            actor = RayShield(actor)
        return env, actor


class EpisodeRunner:
    """Runs planned episodes (see the module docstring); use it as a context manager, or call
    :meth:`close`, so that its worker processes end.

    Args:
        workers: processes to run episodes in (1: this process).
        ray: run each episode as a Ray task (``ray`` installed: the ``ray`` extra).
    """

    def __init__(self, workers: int = 1, ray: bool = False):
        if not (isinstance(workers, int) and 1 <= workers <= 1024):
            raise ValueError(f"workers must be an integer in [1, 1024], got {workers!r}")
        self.workers = workers
        self.ray = use_ray(ray)
        self._pool = None
        self._remote = None

    def __enter__(self) -> EpisodeRunner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def where(self) -> str:
        """Where the episodes run, in words (for tables)."""
        if self.ray:
            return "Ray tasks"
        return "this process" if self.workers == 1 else f"{self.workers} worker processes"

    def run(self, job: EpisodeJob, seeds: list[int], progress: bool = True, desc: str = "evaluating") -> list[Episode]:
        """One episode of ``job`` per seed, in the order of ``seeds``."""
        seeds = [int(s) for s in seeds]
        if self.ray:
            return self._run_on_ray(job, seeds, progress, desc)
        if self.workers == 1:
            env, actor = job.build(max(1, min(job.num_worlds, len(seeds))))
            try:
                return run_episodes(env, actor, seeds, job.keys, progress, desc)
            finally:
                env.close()
        return self._run_in_workers(job, seeds, progress, desc)

    def _run_in_workers(self, job, seeds, progress, desc) -> list[Episode]:
        if self._pool is None:
            self._pool = process_pool(self.workers)
        futures = [self._pool.submit(run_one_episode, job, k, seed) for k, seed in enumerate(seeds)]
        return _gather((future.result() for future in as_completed(futures)), len(seeds), progress, desc)

    def _run_on_ray(self, job, seeds, progress, desc) -> list[Episode]:
        ray = import_ray()
        if not ray.is_initialized():
            ray.init(**ray_init_options(self.workers))
        if self._remote is None:
            self._remote = ray.remote(num_cpus=1)(run_one_episode)
        job_ref = ray.put(job)
        pending = [self._remote.remote(job_ref, k, seed) for k, seed in enumerate(seeds)]

        def finished():
            nonlocal pending
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                yield ray.get(ready[0])
        return _gather(finished(), len(seeds), progress, desc)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


def process_pool(processes: int) -> ProcessPoolExecutor:
    """``processes`` spawned worker processes with mjdrive's one-thread settings
    (:data:`agents.cluster.WORKER_ENV`): two torch processes of two threads each on two cores slow
    each other down many times over."""
    inherit_worker_env()
    return ProcessPoolExecutor(processes, mp_context=get_context("spawn"))


def _gather(episodes, count: int, progress, desc: str) -> list[Episode]:
    """The ``count`` episodes arriving in any order, back in plan order, with a progress bar."""
    results: dict[int, Episode] = {}
    with tqdm(total=count, desc=desc, unit="episode", disable=not progress, leave=False) as bar:
        for episode in episodes:
            results[episode.index] = episode
            bar.update(1)
    return [results[k] for k in range(count)]


# --- in a worker process ------------------------------------------------------------------------

_built: dict[str, tuple] = {}  # this process's environment and actor, by job key


def run_one_episode(job: EpisodeJob, index: int, seed: int) -> Episode:
    """Episode ``index`` of ``job`` (seed ``seed``) in one world of this process, kept for the
    job's next episodes."""
    import torch

    torch.set_num_threads(1)
    if job.key not in _built:
        for env, _ in _built.values():
            env.close()
        _built.clear()
        _built[job.key] = job.build(1)
    env, actor = _built[job.key]
    (episode,) = run_episodes(env, actor, [seed], job.keys)
    return replace(episode, index=index)
