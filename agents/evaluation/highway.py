"""Evaluating highway policies: seed 002's density sweep and seed 004's comparison without and with its
collision-avoidance layer.

Seed 002 (section 4.3) evaluates 20 deterministic episodes at each of 20, 40,
60 and 80 vehicles and reports mean reward, mean duration and success (40 s
without a crash), Tables 4-7. Twenty episodes pin a success rate to about
+-9 points, so the sweep runs more and reports the first 20 beside all of them.
Episode k has seed k of :func:`~agents.evaluation.episodes.episode_seeds` (the
same traffic) for every policy evaluated with the same ``seed``, wherever it runs. Seed 004's layer
is compared on the same episodes without and with it (:func:`avoidance_rows`), its interventions
counted by kind (:class:`Interventions`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from agents.evaluation.episodes import (
    EVAL_SEED,
    Episode,
    Summary,
    episode_seeds,
    summarise,
)
from agents.evaluation.report import table
from agents.evaluation.workers import EpisodeJob, EpisodeRunner
from agents.learner.policies import Policy
from agents.rules.avoidance import AvoidanceConfig
from mjdrive.tasks.meta_actions import SLOWER

# Seed 002, Tables 4-7: vehicles -> (mean reward, mean duration s, success rate).
INTERVENED = "avoidance_intervened"  # the layer's per-decision mark, recorded to count its interventions
PAPER = {20: (35.61, 36.3, 0.901), 40: (34.46, 37.95, 0.949), 60: (26.53, 33.85, 0.846), 80: (19.30, 24.4, 0.61)}


@dataclass(frozen=True)
class Interventions:
    """The avoidance layer's overruled decisions over a set of episodes, by kind."""

    slowed: int = 0      # replaced with "slower": the car ahead too close
    kept_lane: int = 0   # an unsafe lane change refused ("idle") or abandoned (steered back)

    @property
    def total(self) -> int:
        return self.slowed + self.kept_lane


def count_interventions(episodes: list[Episode]) -> Interventions:
    """:class:`Interventions` of episodes recorded with ``keys=(INTERVENED, "action")``: an overruled
    decision carried out as "slower" was the ahead rule's, any other a kept lane."""
    marked = [(e.trace[INTERVENED] > 0.5, e.trace["action"]) for e in episodes]
    slowed = sum(int((m & (a == SLOWER)).sum()) for m, a in marked)
    return Interventions(slowed, sum(int(m.sum()) for m, _ in marked) - slowed)


def run_highway(policy: Policy, episodes: int, seed: int, vehicles: int | None = None,
                avoidance: AvoidanceConfig | None = None, progress: bool = True,
                runner: EpisodeRunner | None = None) -> tuple[list[Episode], Interventions]:
    """(episodes, the avoidance layer's interventions over them) of ``policy`` in its task, drawn
    from ``seed``; ``vehicles`` fixes the traffic count (highway)."""
    config = policy.config if vehicles is None else replace(policy.config, vehicles=(vehicles,))
    layered = avoidance is not None and avoidance.enabled
    job = EpisodeJob(replace(policy, config=config), keys=(INTERVENED, "action") if layered else (),
                     avoidance=avoidance if layered else None)
    desc = f"{policy.task} {policy.label}" + (f" {vehicles} vehicles" if vehicles is not None else "")
    done = (runner or EpisodeRunner()).run(job, episode_seeds(seed, episodes), progress, desc)
    return done, count_interventions(done) if layered else Interventions()


def density_sweep(policy: Policy, densities=(20, 40, 60, 80), episodes: int = 100, seed: int = EVAL_SEED,
                  progress: bool = True, runner: EpisodeRunner | None = None) -> dict[int, list[Episode]]:
    """Episodes of ``policy`` at each traffic count of ``densities``; count n's from seed ``seed + n``."""
    return {n: run_highway(policy, episodes, seed + n, n, progress=progress, runner=runner)[0] for n in densities}


def density_table(record, results: dict[int, list[Episode]], first: int = 20) -> str:
    """Per density, the first ``first`` episodes and all of them, beside seed 002's Tables 4-7."""
    rows, extra = [], {}
    for n, episodes in results.items():
        paper = PAPER.get(n)
        for subset in ([episodes[:first], episodes] if len(episodes) > first else [episodes]):
            label = f"{n} vehicles, {len(subset)} episodes"
            rows.append((label, summarise(subset, record.success)))
            if paper:
                extra[label] = {"paper: reward / duration / success":
                                f"{paper[0]:.2f} / {paper[1]:.2f} / {100 * paper[2]:.1f} %"}
    return table(rows, record.columns, first="traffic", extra=extra)


@dataclass(frozen=True)
class AvoidanceSummary(Summary):
    """A :class:`~agents.evaluation.episodes.Summary` with the layer's interventions per episode by kind."""

    slowed: float = float("nan")     # "slower" put in place (too close ahead), per episode
    kept_lane: float = float("nan")  # unsafe lane changes refused or abandoned, per episode


def avoidance_summary(episodes: list[Episode], success_reason: int, counts: Interventions) -> AvoidanceSummary:
    summary = summarise(episodes, success_reason, counts.total)
    return AvoidanceSummary(**{f.name: getattr(summary, f.name) for f in fields(Summary)},
                            slowed=counts.slowed / len(episodes), kept_lane=counts.kept_lane / len(episodes))


def avoidance_rows(record, policy: Policy, episodes: int, seed: int, avoidance: AvoidanceConfig | None = None,
                   vehicles: int | None = None, progress: bool = True,
                   runner: EpisodeRunner | None = None) -> list[tuple[str, object]]:
    """Seed 004's comparison: ``policy`` without and with the collision-avoidance layer on the same
    episodes (``vehicles`` fixes the highway's traffic count); interventions per episode counted,
    in all and by kind."""
    rows = []
    layer = avoidance or AvoidanceConfig(enabled=True)
    for label, config in (("without the layer", None), ("with the layer", layer)):
        done, counts = run_highway(policy, episodes, seed, vehicles, config, progress, runner)
        rows.append((f"{policy.label}, {label}", avoidance_summary(done, record.success, counts)))
    return rows


AVOIDANCE_COLUMNS = ("runs", "collisions", "mean_return", "mean_duration", "interventions", "slowed", "kept_lane")
