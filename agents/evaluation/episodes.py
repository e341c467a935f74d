"""Running a policy for whole episodes, and the one result type every evaluation reports.

:func:`run_episodes` steps a (batched) environment with a policy until it has
the number of episodes asked for, and keeps each episode's per-step record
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
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from agents.evaluation.braking import BrakingMetrics, BrakingTrace, braking_metrics, summarise_braking
from mjdrive.tasks.base import COLLISION, LEFT_MAP, OFF_ROAD, REASONS, STOPPED

EVAL_SEED = 2024  # evaluation episodes' default seed: training draws from its run seed and seed + 1_000_003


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
    extra tensordict entries (e.g. ``action``, ``acting``) recorded per step beside ``info``.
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
