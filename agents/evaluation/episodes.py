"""Running a policy for whole episodes, and the one result type every evaluation reports.

:func:`run_episodes` steps a (batched) environment with a policy for one
episode per seed of :func:`episode_seeds`, and keeps each episode's per-step record
(the ``info`` entries: speed, d, phi, position, ..., plus any policy outputs
asked for, such as ``action`` or ``acting``). :func:`summarise` reduces a set
of episodes to a :class:`Summary`, whose fields are the columns of every
table mjdrive prints (``agents.evaluation.report.table``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.collectors import bootstrap_estimate
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from agents.evaluation.braking import BrakingMetrics, BrakingTrace, braking_metrics, summarise_braking
from mjdrive.tasks.base import COLLISION, LEFT_MAP, OFF_ROAD, REASONS, STOPPED

EVAL_SEED = 2024  # evaluation episodes' default seed: training draws from its run seed and seed + 1_000_003


def eval_seed_suffix(eval_seed: int) -> str:
    """A file name's mark of episodes drawn from ``eval_seed``: nothing for the default seed, else ``_evalS``."""
    return "" if eval_seed == EVAL_SEED else f"_eval{eval_seed}"


def episode_seeds(seed: int, count: int) -> list[int]:
    """The seeds of ``count`` evaluation episodes drawn from ``seed``: episode k's seed is the k-th
    draw of ``numpy.random.default_rng(seed)``, the stream a seeded :class:`~mjdrive.envs.TaskEnv`
    draws from, so episode k is the same in one world, in several and in any worker."""
    rng = np.random.default_rng(seed)
    return [int(rng.integers(2**31)) for _ in range(count)]


@dataclass
class Episode:
    """One finished episode: its index in the evaluation's plan, return, length (steps), why it
    ended and its per-step record."""

    index: int
    ret: float
    length: int
    reason: int
    trace: dict[str, np.ndarray] = field(repr=False, default_factory=dict)

    @property
    def reason_name(self) -> str:
        return REASONS[self.reason]


def run_episodes(env, policy, seeds, keys: tuple[str, ...] = (), progress=False,
                 desc: str = "evaluating") -> list[Episode]:
    """Run ``policy`` greedily in ``env`` for one episode per seed of ``seeds`` (see
    :func:`episode_seeds`); the episodes in the order of their seeds.

    The env's worlds take the seeds in the order they reset; worlds left over at the end run
    extra episodes that are dropped. ``keys`` are extra tensordict entries (e.g. ``action``,
    ``acting``) recorded per step beside ``info``. ``progress`` is True for a bar of its own or a
    callable called once per finished episode. A policy part with ``begin_episode(world, seed)``
    (uniform-random actions) hears of each new episode, so that its draws follow the seed.
    """
    seeds = [int(s) for s in seeds]
    n = env.batch_size[0]
    traces: list[dict[str, list]] = [{} for _ in range(n)]
    returns = np.zeros(n)
    finished: dict[int, Episode] = {}
    starters = _episode_starters(policy)
    bar = None
    if not callable(progress):
        bar = tqdm(total=len(seeds), desc=desc, unit="episode", disable=not progress, leave=False)
        progress = bar.update
    env.plan_episodes(seeds)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        running = _begin(env, starters, list(range(n)), seeds)
        while len(finished) < len(seeds):
            td = policy(td)
            td, next_td = env.step_and_maybe_reset(td)
            _record(td, traces, returns, keys)
            done = np.flatnonzero(td.get(("next", "done")).reshape(n).numpy())
            for i in done:
                trace = {k: np.asarray(v) for k, v in traces[i].items()}
                if running[i] >= 0:
                    finished[running[i]] = Episode(running[i], float(returns[i]), len(trace["reason"]),
                                                   int(trace["reason"][-1]), trace)
                    progress(1)
                traces[i], returns[i] = {}, 0.0
            running = _begin(env, starters, done, seeds, running)
            td = next_td
    env.plan_episodes(None)
    if bar is not None:
        bar.close()
    return [finished[k] for k in range(len(seeds))]


def _episode_starters(policy) -> list:
    """The parts of ``policy`` (itself, or its torch submodules) with ``begin_episode``."""
    parts = policy.modules() if isinstance(policy, torch.nn.Module) else [policy]
    return [part for part in parts if hasattr(part, "begin_episode")]


def _begin(env, starters, worlds, seeds, running=None) -> list[int]:
    """The plan index each world now runs (-1: an extra episode), after telling ``starters``
    of the episodes the ``worlds`` just reset into."""
    running = list(env.episode_index) if running is None else running
    for i in worlds:
        running[i] = env.episode_index[i]
        seed = seeds[running[i]] if running[i] >= 0 else -1 - int(i)
        for part in starters:
            part.begin_episode(int(i), seed)
    return running


def _record(td: TensorDictBase, traces, returns, keys) -> None:
    info = td.get(("next", "info"))
    reward = td.get(("next", "reward")).reshape(-1).numpy()
    returns += reward
    columns = {k: info.get(k).numpy() for k in info.keys()}
    for key in keys:  # what the step started from: a policy output, or an observation (entry by entry)
        values = td.get(key).reshape(len(traces), -1).numpy()
        if values.shape[1] == 1:
            columns[key] = values[:, 0]
        else:
            columns.update({f"{key}[{i}]": values[:, i] for i in range(values.shape[1])})
    columns["reward"] = reward
    for i, trace in enumerate(traces):
        for k, v in columns.items():
            trace.setdefault(k, []).append(float(v[i]))


@dataclass(frozen=True)
class Summary:
    """A set of episodes, in the measures the seeds report (SI units: m, s, rad). Rates are
    fractions of episodes; a measure a task does not record is NaN."""

    runs: int
    success: float            # ended in the task's success reason (braking: stood near the car)
    collisions: float         # ended in a collision
    departures: float         # left the lane, the road or the map
    mean_return: float
    std_return: float
    mean_length: float        # steps
    std_length: float
    mean_abs_d: float         # m from the lane centre, over every step
    mean_abs_phi: float       # rad
    mean_duration: float      # s an episode lasted (highway tasks)
    interventions: float      # a rule's interventions per episode (NaN without a rule)
    median_final_gap: float   # m (true) at the end of the episodes that stood near the obstacle (braking)
    median_stop_gap: float    # m (perceived) where braking brought the car to a standstill
    median_ttc_at_onset: float  # s: gap / speed when braking began
    median_peak_decel: float  # m/s^2
    max_peak_decel: float     # m/s^2
    median_peak_jerk: float   # m/s^3
    success_ci: tuple[float, float] = (float("nan"), float("nan"))  # 95 % interval of the success rate (Wilson)
    return_ci: tuple[float, float] = (float("nan"), float("nan"))   # 95 % interval of the mean return (bootstrap)


def summarise(episodes: list[Episode], success_reason: int, interventions: int | None = None,
              braking: list[BrakingMetrics] | None = None) -> Summary:
    """The :class:`Summary` of ``episodes``; success means ending in ``success_reason``.
    ``interventions`` is a rule's count over them; ``braking``, each episode's braking metrics."""
    if not episodes:
        raise ValueError("summarise needs at least one episode")
    reasons = np.array([e.reason for e in episodes])
    returns = np.array([e.ret for e in episodes])
    lengths = np.array([e.length for e in episodes], dtype=float)
    gaps = [e.trace["gap_true"][-1] for e in episodes if e.reason == STOPPED and "gap_true" in e.trace]
    durations = [e.trace["time"][-1] for e in episodes if "time" in e.trace]
    brakes = summarise_braking(braking) if braking else {}
    return Summary(
        runs=len(episodes),
        success=float(np.mean(reasons == success_reason)),
        collisions=float(np.mean(reasons == COLLISION)),
        departures=float(np.mean(np.isin(reasons, (OFF_ROAD, LEFT_MAP)))),
        mean_return=float(returns.mean()), std_return=float(returns.std()),
        success_ci=wilson_interval(int(np.sum(reasons == success_reason)), len(episodes)),
        return_ci=mean_interval(returns),
        mean_length=float(lengths.mean()), std_length=float(lengths.std()),
        mean_abs_d=_mean_abs(episodes, "d"), mean_abs_phi=_mean_abs(episodes, "phi"),
        mean_duration=float(np.mean(durations)) if durations else float("nan"),
        interventions=interventions / len(episodes) if interventions is not None else float("nan"),
        median_final_gap=float(np.median(gaps)) if gaps else float("nan"),
        median_stop_gap=brakes.get("median_stop_gap_m", float("nan")),
        median_ttc_at_onset=brakes.get("median_ttc_at_onset_s", float("nan")),
        median_peak_decel=brakes.get("median_peak_decel_m_s2", float("nan")),
        max_peak_decel=brakes.get("max_peak_decel_m_s2", float("nan")),
        median_peak_jerk=brakes.get("median_peak_jerk_m_s3", float("nan")),
    )


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95 % Wilson score interval of a rate of ``successes`` in ``trials``: unlike a bootstrap,
    it does not collapse to a point at 0 or 100 % (20 of 20 gives 84-100 %)."""
    rate = successes / trials
    centre = (rate + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * np.sqrt(rate * (1 - rate) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def mean_interval(values: np.ndarray, resamples: int = 2000) -> tuple[float, float]:
    """The 95 % percentile-bootstrap interval of the mean of ``values`` (torchrl's
    ``bootstrap_estimate``), with a fixed generator so that a table prints the same twice."""
    if len(values) < 2:
        return float("nan"), float("nan")
    summary = bootstrap_estimate(torch.as_tensor(np.asarray(values, dtype=np.float64)), statistic="mean",
                                 num_resamples=resamples, generator=torch.Generator().manual_seed(0))
    return float(summary["ci_low"]), float(summary["ci_high"])


def _mean_abs(episodes: list[Episode], key: str) -> float:
    if key not in episodes[0].trace:
        return float("nan")
    return float(np.mean(np.concatenate([np.abs(e.trace[key]) for e in episodes])))


BRAKING_INPUT = "braking_observation"  # [d_obs m, v m/s, coll]: what a braking decision was taken on


def braking_trace(episode: Episode, braking_of) -> BrakingTrace:
    """The states an episode's decisions were taken in, and the one it ended in: the braking input's
    d_obs and speed recorded before each step (``run_episodes(keys=(BRAKING_INPUT, ...))``), then
    the final step's ``d_obs`` and ``speed``; ``braking_of(trace)`` gives the (T,) bool of the
    decisions that braked."""
    trace = episode.trace
    gap = np.append(trace[f"{BRAKING_INPUT}[0]"], trace["d_obs"][-1])
    speed = np.append(trace[f"{BRAKING_INPUT}[1]"], trace["speed"][-1])
    return BrakingTrace(speed, gap, np.append(braking_of(trace), False))


def episode_braking(episode: Episode, period: float, braking_of) -> BrakingMetrics:
    """Braking metrics of one episode (see :func:`braking_trace`), decisions ``period`` s apart."""
    return braking_metrics(*braking_trace(episode, braking_of), period)
