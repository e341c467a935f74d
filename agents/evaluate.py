"""Running a policy for whole episodes and summarising them.

:func:`run_episodes` steps a (batched) environment with a policy until it has
the number of episodes asked for, and keeps each episode's per-step record
(the ``info`` entries: speed, d, phi, position, ...). The summaries here are
seed 000's Table 3 columns: success, collisions, mean |d|, mean |phi|.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from mjdrive.tasks.base import COLLISION, COMPLETED, REASONS, STOPPED, TIME_LIMIT

# The reason an episode ends in when it succeeded: stood near the car (braking), drove the
# route (driving), drove the whole time without a crash (highway, multilane).
SUCCESS = {"braking": STOPPED, "driving": COMPLETED, "highway": TIME_LIMIT, "multilane": TIME_LIMIT,
           "pixels": COMPLETED, "rays": COMPLETED}


@dataclass
class Episode:
    """One finished episode: its return, length (steps), why it ended and its per-step record."""

    world: int
    ret: float
    length: int
    reason: int
    trace: dict[str, np.ndarray] = field(repr=False, default_factory=dict)

    @property
    def reason_name(self) -> str:
        return REASONS[self.reason]


def run_episodes(env, policy, episodes: int, keys: tuple[str, ...] = (), progress: bool = False,
                 desc: str = "evaluating") -> list[Episode]:
    """Run ``policy`` greedily in ``env`` until ``episodes`` episodes have ended.

    Each world's episodes are returned in the order they ended; ``keys`` are
    extra tensordict entries (e.g. ``acting``) recorded per step beside ``info``.
    """
    n = env.batch_size[0]
    traces: list[dict[str, list]] = [{} for _ in range(n)]
    returns = np.zeros(n)
    done_episodes: list[Episode] = []
    bar = tqdm(total=episodes, desc=desc, unit="episode", disable=not progress, leave=False)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        while len(done_episodes) < episodes:
            td = policy(td)
            td, next_td = env.step_and_maybe_reset(td)
            _record(td, traces, returns, keys)
            done = td.get(("next", "done")).reshape(n).numpy()
            for i in np.flatnonzero(done):
                trace = {k: np.asarray(v) for k, v in traces[i].items()}
                reason = int(trace["reason"][-1])
                done_episodes.append(Episode(i, float(returns[i]), len(trace["reason"]), reason, trace))
                traces[i], returns[i] = {}, 0.0
                bar.update(1)
            td = next_td
    bar.close()
    return done_episodes[:episodes]


def _record(td: TensorDictBase, traces, returns, keys) -> None:
    info = td.get(("next", "info"))
    reward = td.get(("next", "reward")).reshape(-1).numpy()
    returns += reward
    columns = {k: info.get(k).numpy() for k in info.keys()}
    for key in keys:
        columns[key] = td.get(key).reshape(len(traces), -1)[:, 0].numpy()
    columns["reward"] = reward
    for i, trace in enumerate(traces):
        for k, v in columns.items():
            trace.setdefault(k, []).append(float(v[i]))


@dataclass(frozen=True)
class Summary:
    """Seed 000 Table 3's columns over a set of episodes (SI units: m, rad)."""

    runs: int
    success: float            # fraction that reached the goal (braking: stood near the car) without collision
    collisions: float         # fraction that ended in a collision
    mean_return: float
    std_return: float
    mean_abs_d: float         # m, over every step of every run (driving)
    mean_abs_phi: float       # rad
    median_final_gap: float   # m, braking: the true gap when the car stood still
    mean_duration: float = float("nan")  # s an episode lasted (highway tasks)


def summarise(task: str, episodes: list[Episode]) -> Summary:
    returns = np.array([e.ret for e in episodes])
    success = np.mean([e.reason == SUCCESS[task] for e in episodes])
    collisions = np.mean([e.reason == COLLISION for e in episodes])
    d = np.concatenate([np.abs(e.trace["d"]) for e in episodes]) if "d" in episodes[0].trace else np.array([np.nan])
    phi = np.concatenate([np.abs(e.trace["phi"]) for e in episodes]) if "phi" in episodes[0].trace else np.array([np.nan])
    gaps = [e.trace["gap_true"][-1] for e in episodes if e.reason == STOPPED and "gap_true" in e.trace]
    durations = [e.trace["time"][-1] for e in episodes if "time" in e.trace]
    return Summary(len(episodes), float(success), float(collisions), float(returns.mean()), float(returns.std()),
                   float(np.mean(d)), float(np.mean(phi)), float(np.median(gaps)) if gaps else float("nan"),
                   float(np.mean(durations)) if durations else float("nan"))


# --- mjdrive eval -----------------------------------------------------------------------------

POLICIES = ("supervisor", "braking", "driving", "random-braking", "guide")


def evaluate_policy(policy: str, routes: int = 3, runs: int = 20, seed: int = 0, braking_path=None,
                    driving_path=None, safety=None, traffic: int = 20, pedestrians: int = 30,
                    num_worlds: int = 4, progress: bool = True):
    """Run seed 000's evaluation of ``policy``.

    Returns (task, [(label, episodes)], env period in s, route objects by label). The supervisor and
    the driving policy drive each of the first ``routes`` town routes ``runs`` times from its start;
    the braking policy (or a uniform-random one, ``random-braking``) faces ``runs`` random placements.
    """
    from dataclasses import replace

    from torchrl.envs.utils import RandomPolicy

    from agents.drive import (
        BRAKING_POLICY,
        DRIVING_POLICY,
        load_supervisor,
        supervisor_task_config,
    )
    from agents.policies import load_actor, task_config_of
    from mjdrive.envs import make_env
    from mjdrive.tasks import BrakingConfig, DrivingConfig

    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    if not (1 <= routes <= 3):
        raise ValueError(f"routes must be in [1, 3] (the town has three), got {routes}")
    if runs < 1:
        raise ValueError(f"runs must be at least 1, got {runs}")
    worlds = max(1, min(num_worlds, runs))
    if policy in ("braking", "random-braking"):
        env = make_env("braking", BrakingConfig(), worlds, seed)
        actor = RandomPolicy(env.action_spec) if policy == "random-braking" else \
            load_actor(braking_path or BRAKING_POLICY, "braking")[0]
        episodes = run_episodes(env, actor, runs, progress=progress, desc=policy)
        period = env.tasks[0].world.control_period
        env.close()
        return "braking", [("random placements", episodes)], period, {}
    if policy == "supervisor":
        actor = load_supervisor(braking_path or BRAKING_POLICY, driving_path or DRIVING_POLICY, safety)
        config = supervisor_task_config(actor.driving_task, traffic, pedestrians)
        keys = ("acting",)
    else:
        trained, actor = DrivingConfig(), None
        if policy == "driving":
            actor, driving_file = load_actor(driving_path or DRIVING_POLICY, "driving")
            trained = task_config_of(driving_file)
        config = replace(trained, random_start=False, traffic=traffic, pedestrians=pedestrians, max_seconds=240.0)
        keys = ()
    results, route_of = [], {}
    period = None
    for route in range(routes):
        env = make_env("driving", config, worlds, seed + 1000 * route)
        env.use_routes([route] * worlds)
        network = env.tasks[0].world.network
        label = f"{route}: {network.route(route).name}"
        run_actor = actor if actor is not None else _GuidePolicy(env)
        results.append((label, run_episodes(env, run_actor, runs, keys=keys, progress=progress,
                                            desc=f"{policy} route {route}")))
        route_of[label] = network.route(route)
        period = env.tasks[0].world.control_period
        env.close()
    return "driving", results, period, route_of


class _GuidePolicy:
    """pi_sub itself, the discretised pure-pursuit guide, as a policy (a baseline)."""

    def __init__(self, env):
        self.env = env

    def __call__(self, td):
        td.set("action", torch.tensor([task.guide_action() for task in self.env.tasks]))
        return td
