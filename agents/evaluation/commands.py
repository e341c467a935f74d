"""How ``mjdrive eval TASK`` evaluates each kind of task: its own flags, its runs, its table and plots.

Every evaluation takes ``--seed`` (the seed its episodes are drawn from, default
:data:`~agents.evaluation.episodes.EVAL_SEED`, which no training run or test
uses), ``--threads``, and ``--workers``/``--ray`` (where its episodes run: an
:class:`~agents.evaluation.workers.EpisodeRunner`, the same numbers everywhere);
each kind adds only the flags that apply to it:

* :class:`EpisodesEvaluation`: one policy's episodes in one task (braking's random
  placements, pixels and rays beside uniform-random steering, rays also behind their shield,
  any new task);
* :class:`RouteEvaluation`: seed 000's Table 3 over the town's routes (driving, supervisor);
* :class:`DensityEvaluation`: seed 002's sweep over traffic densities (highway);
* :class:`AvoidanceEvaluation`: seed 004's comparison without and with its layer (multilane).

A task's record in :mod:`agents.registry` names its kind.
"""

from __future__ import annotations

import argparse
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.evaluation.braking import plot_braking
from agents.evaluation.episodes import BRAKING_INPUT, braking_trace, episode_braking, episode_seeds, summarise
from agents.evaluation.highway import AVOIDANCE_COLUMNS, avoidance_rows, density_sweep, density_table
from agents.evaluation.latency import pixel_latency
from agents.evaluation.report import table
from agents.evaluation.town import drive_routes, route_plots, route_table
from agents.evaluation.workers import EpisodeJob, EpisodeRunner
from agents.learner.policies import Policy
from agents.rules.avoidance import AvoidanceConfig
from agents.rules.ray_shield import SHIELDED_KEY, count_interventions
from mjdrive.configs import override, parse_overrides
from mjdrive.tasks import TASKS, task_config


def policy_arguments(parser: argparse.ArgumentParser) -> None:
    """--checkpoint and --random: what drives, for every task with one policy file."""
    parser.add_argument("--checkpoint", default=None, help="policy file (default: the shipped one)")
    parser.add_argument("--random", action="store_true", help="uniform-random actions instead of a policy")


def task_override_arguments(parser: argparse.ArgumentParser) -> None:
    """task.key=value overrides of the task config the episodes run in."""
    parser.add_argument("task_overrides", nargs="*", metavar="task.key=value",
                        help="change the task config the episodes run in (e.g. task.start=far_corner); "
                             "the policy's inputs must stay the same")


def plots_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--plots", default="runs/eval", help="folder for the PNG plots (default %(default)s)")


def load_policy(record, args) -> Policy:
    """The policy ``args`` ask for (--checkpoint, the shipped file, or --random where the command
    has it), in the task config the task's evaluations run in."""
    if getattr(args, "random", False):
        config = record.evaluation_task(task_config(record.name))
        return Policy.uniform_random(record.name, _task_overridden(config, args))
    path = args.checkpoint or record.shipped
    if path is None:
        raise ValueError(f"no {record.name} policy is shipped: train one with `mjdrive train {record.name}` "
                         "and pass --checkpoint")
    return overridden(record, Policy.load(record.name, path), args, path)


def overridden(record, policy: Policy, args, source) -> Policy:
    """``policy`` in its task config as the task's evaluations run it, with the ``task.key=value``
    overrides of ``args``; refused where they change the inputs of the policy in ``source``
    (a layout change, ``task.town.*``, keeps them)."""
    config = _task_overridden(record.evaluation_task(policy.config), args)
    task_class = TASKS[record.name][0]
    before, after = task_class.policy_specs(policy.config), task_class.policy_specs(config)
    if before != after:
        raise ValueError(f"{' '.join(args.task_overrides)} changes the inputs of the policy in {source}; "
                         "evaluate it in a task config with the inputs it was trained on")
    if (getattr(config, "action_mode", "discrete") != "discrete"
            or task_class.action_count(config) != task_class.action_count(policy.config)):
        raise ValueError(f"{' '.join(args.task_overrides)} changes the actions of the policy in {source}; "
                         "it chooses among the discrete actions it was trained on")
    policy.config = config
    return policy


def _task_overridden(config, args):
    """``config`` with the ``task.key=value`` overrides on the command line (none: unchanged)."""
    pairs = parse_overrides(getattr(args, "task_overrides", None) or [])
    wrong = [key for key in pairs if not key.startswith("task.")]
    if wrong:
        raise ValueError(f"evaluation overrides change the task config only: task.KEY=VALUE, got {wrong}")
    return override(config, {key[len("task."):]: value for key, value in pairs.items()})


@dataclass(frozen=True)
class EpisodesEvaluation:
    """``--episodes`` episodes of one policy, ``num_worlds`` worlds at a time; with ``baseline``,
    uniform-random actions on the same episodes beside it; with ``braking``, each episode's
    braking metrics and a PNG of speed and gap; with ``latency`` (pixels), a ``--latency`` flag;
    with ``shield`` (rays), a ``--shield`` flag: each policy also behind the ray shield
    (:mod:`agents.rules.ray_shield`) on the same episodes, its interventions counted."""

    episodes: int = 50
    num_worlds: int = 1
    baseline: bool = False
    braking: bool = False
    latency: bool = False
    shield: bool = False

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        policy_arguments(parser)
        task_override_arguments(parser)
        parser.add_argument("--episodes", type=int, default=self.episodes, help="default %(default)s")
        if self.braking:
            plots_argument(parser)
        if self.latency:
            parser.add_argument("--latency", action="store_true",
                                help="also time greedy inference per frame on one thread")
        if self.shield:
            parser.add_argument("--shield", action="store_true",
                                help="also run each policy behind the ray shield (agents.rules.ray_shield) "
                                     "on the same episodes")

    def run(self, record, args, runner: EpisodeRunner) -> str:
        _check_episodes(args.episodes)
        if getattr(args, "latency", False) and args.random:
            raise ValueError("--latency times a trained policy's network: it does not go with --random")
        policy = load_policy(record, args)
        policies = [policy]
        if self.baseline and policy.actor is not None:  # the baseline acts in the same task config
            policies.append(Policy.uniform_random(record.name, policy.config))
        rows, lines = [], []
        for p, shielded in itertools.product(policies, (False, True) if getattr(args, "shield", False) else (False,)):
            episodes = self._episodes(p, args, runner, shielded)
            braking = None
            if self.braking:
                braking = [episode_braking(e, p.config.decision_period, _braked) for e in episodes]
                path = Path(args.plots) / f"{record.name}_speed_gap{'' if p is policy else '_random'}.png"
                plot_braking(path, [braking_trace(e, _braked) for e in episodes], p.config.decision_period,
                             f"{record.name}: {p.label}")
                lines.append(f"plot         {path}")
            interventions = count_interventions(episodes) if shielded else None
            rows.append((f"{p.label}, shielded" if shielded else p.label,
                         summarise(episodes, record.success, interventions, braking)))
        text = [table(rows, record.columns), *lines]
        if getattr(args, "latency", False):
            latency = pixel_latency(policy)
            text.append(f"latency      {latency.total_ms:.2f} ms per frame on one thread (render "
                        f"{latency.render_ms:.2f} ms, network {latency.network_ms:.2f} ms; median of "
                        f"{latency.frames} frames; seed 003's budget 50 ms)")
        return "\n".join(text)

    def _episodes(self, policy: Policy, args, runner: EpisodeRunner, shielded: bool = False):
        keys = ("action", BRAKING_INPUT) if self.braking else ((SHIELDED_KEY,) if shielded else ())
        job = EpisodeJob(policy, keys, num_worlds=self.num_worlds, shield=shielded)
        return runner.run(job, episode_seeds(args.seed, args.episodes),
                          desc=f"{policy.label}, shielded" if shielded else policy.label)


@dataclass(frozen=True)
class RouteEvaluation:
    """Seed 000's Table 3 over the town's routes; the supervisor combines two policy files."""

    supervisor: bool = False

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        if self.supervisor:
            from agents.rules.supervisor import BRAKING_POLICY, DRIVING_POLICY

            parser.add_argument("--braking", default=str(BRAKING_POLICY), help="braking policy file (default: shipped)")
            parser.add_argument("--driving", default=str(DRIVING_POLICY), help="driving policy file (default: shipped)")
            parser.add_argument("--ttc-brake", action="store_true",
                                help="add the rule-based brake under a time to collision of 1.5 s")
        else:
            policy_arguments(parser)
            parser.add_argument("--guide", action="store_true",
                                help="the pure-pursuit guide pi_sub drives instead of a policy (a baseline)")
        parser.add_argument("--routes", type=int, default=3, help="the first N town routes (default %(default)s)")
        parser.add_argument("--runs", "--episodes", dest="runs", type=int, default=20,
                            help="episodes per route (default %(default)s)")
        parser.add_argument("--traffic", type=int, default=20, help="other cars in town (default %(default)s)")
        parser.add_argument("--pedestrians", type=int, default=30, help="walkers in town (default %(default)s)")
        plots_argument(parser)
        task_override_arguments(parser)

    def run(self, record, args, runner: EpisodeRunner) -> str:
        policy = self._policy(record, args)
        results = drive_routes(policy, args.routes, args.runs, args.seed, args.traffic, args.pedestrians,
                               guide=not self.supervisor and args.guide, runner=runner)
        plots = route_plots(Path(args.plots), record.name, results, policy.config.town)
        return "\n".join([f"policy       {policy.label}", route_table(record, results),
                          f"plots        {', '.join(str(p) for p in plots)}"])

    def _policy(self, record, args) -> Policy:
        if self.supervisor:
            from agents.rules.supervisor import TTCBrakeConfig, load_supervisor

            policy = load_supervisor(args.braking, args.driving, TTCBrakeConfig(enabled=args.ttc_brake))
            return overridden(record, policy, args, args.driving)
        if args.guide:
            config = _task_overridden(task_config(record.name), args)
            if config.action_mode != "discrete":
                raise ValueError("--guide drives with the discrete driving actions: it takes no "
                                 f"task.action_mode={config.action_mode}")
            return Policy(record.name, None, config, "guide")
        return load_policy(record, args)


@dataclass(frozen=True)
class DensityEvaluation:
    """Seed 002's sweep over traffic densities, beside its Tables 4-7; with ``--avoidance``, also
    seed 004's layer at the highest density."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        policy_arguments(parser)
        parser.add_argument("--episodes", type=int, default=100,
                            help="episodes per density (default %(default)s; the first 20 are also reported "
                                 "alone, as seed 002 does)")
        parser.add_argument("--densities", type=int, nargs="+", default=[20, 40, 60, 80],
                            help="traffic counts (default %(default)s)")
        parser.add_argument("--avoidance", action="store_true",
                            help="also compare seed 004's collision-avoidance layer at the highest density")

    def run(self, record, args, runner: EpisodeRunner) -> str:
        _check_episodes(args.episodes)
        if any(not 0 <= n <= 200 for n in args.densities):
            raise ValueError(f"--densities must be vehicle counts in [0, 200], got {args.densities}")
        policy = load_policy(record, args)
        sweep = density_sweep(policy, tuple(args.densities), args.episodes, args.seed, runner=runner)
        text = [f"policy       {policy.label}", density_table(record, sweep)]
        if args.avoidance:
            rows = avoidance_rows(record, policy, args.episodes, args.seed, vehicles=max(args.densities),
                                  runner=runner)
            text += [f"collision-avoidance layer at {max(args.densities)} vehicles", table(rows, AVOIDANCE_COLUMNS)]
        return "\n".join(text)


@dataclass(frozen=True)
class AvoidanceEvaluation:
    """Seed 004's comparison: collisions per episode without and with its layer, same episodes."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        policy_arguments(parser)
        parser.add_argument("--episodes", type=int, default=100, help="episodes per row (default %(default)s)")

    def run(self, record, args, runner: EpisodeRunner) -> str:
        _check_episodes(args.episodes)
        policy = load_policy(record, args)
        rows = avoidance_rows(record, policy, args.episodes, args.seed, AvoidanceConfig(enabled=True), runner=runner)
        return table(rows, AVOIDANCE_COLUMNS)


def _braked(trace) -> np.ndarray:
    """The braking task's decisions that braked (action 0)."""
    return trace["action"] == 0


def _check_episodes(episodes: int) -> None:
    if episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {episodes}")
