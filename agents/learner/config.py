"""Training configs: one per task, with its seed paper's values as defaults (seed 000's
Table II for braking and driving; seeds 002, 004, 003 and 001 for theirs). Each is
named in its task's record in :mod:`agents.registry`.

Seed 000, Table II (both models): learning rate 0.0001, 100 episodes, batch
size 32, discount 0.99, epsilon 0.7, replay memory 500000. The paper gives
one epsilon; here it is the start of a linear decay (to ``eps_end`` over
``eps_decay_frames``), as DQN implementations do.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import torch

from agents.learner.loggers import check_logger
from agents.learner.networks import NETWORKS, PRECISIONS
from agents.rules.avoidance import AvoidanceConfig
from agents.rules.ray_shield import ShieldConfig
from mjdrive.checks import check_range
from mjdrive.configs import parse_overrides
from mjdrive.tasks import (
    BrakingConfig,
    DrivingConfig,
    HighwayTaskConfig,
    MultilaneConfig,
    PixelConfig,
    RayConfig,
)
from mjdrive.tasks.rays import fan_angles

ALGORITHMS = ("dqn", "ddqn")


class TrainConfig:
    """The base of every training config: its parts (task, dqn, run, and avoidance for the highway
    tasks) are frozen dataclasses, and it is valid when each of them is."""

    def validate(self) -> None:
        for part in dataclasses.fields(self):
            getattr(self, part.name).validate()
        if self.dqn.n_steps > 1 and (self.run.workers > 1 or self.run.ray):
            raise ValueError(f"dqn.n_steps ({self.dqn.n_steps}) > 1 needs one collector in this process "
                             f"(run.workers=1, run.ray=false, not {self.run.workers} and {self.run.ray}): "
                             "n-step returns join each batch to the one before it from the same worlds")
        mode = getattr(self.task, "action_mode", "discrete")
        if mode != "discrete":
            raise ValueError(f"task.action_mode must be 'discrete' to train here (DQN picks among discrete "
                             f"actions), got {mode!r}; the continuous mode is for continuous-control learners "
                             f"(gymnasium.make(..., config={{'action_mode': 'continuous'}}) or mjdrive.envs.make_env)")


@dataclass(frozen=True)
class DQNConfig:
    """The learner (seed 000 Table II where it gives a value)."""

    lr: float = 1e-4                       # Table II
    batch_size: int = 32                   # Table II
    gamma: float = 0.99                    # Table II
    eps_init: float = 0.7                  # Table II
    eps_end: float = 0.05
    eps_decay_frames: int = 20_000         # frames of linear decay from eps_init to eps_end
    eps_decay_rate: float = 0.0            # if > 0: epsilon is multiplied by this each frame instead (seed 004)
    buffer_size: int = 500_000             # Table II
    hidden: tuple[int, ...] = (64, 64)     # widths of the fully connected layers
    network: str = "mlp"                   # "mlp", or for images "cnn" / "cnn_seed003" (agents.learner.networks)
    random_shift: int = 0                  # pixels: replayed images shifted by up to this much (DrQ); 0: none
    exploration: str = "egreedy"           # or "softmax": seed 001's softmax(temperature * Q) sampling
    softmax_temperature: float = 100.0     # seed 001's Kivy agent: softmax(Q * 100)
    target_update_interval: int = 500      # gradient steps between hard target updates
    target_tau: float = 0.0                # > 0: Polyak averaging in place of hard updates, each gradient step
                                           # target <- (1 - tau) target + tau online (torchrl's SoftUpdate)
    max_grad_norm: float = 10.0
    loss: str = "smooth_l1"                # "l2" or "smooth_l1" (Huber): rewards reach -400
    reward_scale: float = 0.01             # the learner sees reward x this (the policy's optimum is unchanged)
    n_steps: int = 1                       # n-step returns (torchrl's MultiStepTransform); 1: one-step TD
    precision: str = "float32"             # "bfloat16": the CNNs' convolutions learn in mixed precision
                                           # (faster where the CPU has bfloat16 instructions; networks.py)
    channels_last: bool = False            # the CNNs' convolutions in NHWC memory: faster on CPUs, another
                                           # order of sums (a seed does not train as in NCHW; networks.py)
    guide_margin_weight: float = 0.0       # weight of the large-margin loss towards the task's guide actions
                                           # (DQfD's J_E, Hester et al. 2018: 1.0; dqn.guide_margin_loss); 0: off
    guide_margin: float = 0.8              # DQfD's margin: how far the guide's action's Q must lead the others
    guide_replay_share: float = 0.0        # share of each replayed batch drawn from the transitions whose action
                                           # left the guide's (agents.learner.replay: DQfD's prioritised replay,
                                           # binary); 0: uniform replay

    def validate(self) -> None:
        check_range("dqn.lr", self.lr, 1e-7, 1.0)
        check_range("dqn.batch_size", self.batch_size, 1, 65536, integer=True)
        check_range("dqn.gamma", self.gamma, 0.0, 1.0)
        check_range("dqn.eps_init", self.eps_init, 0.0, 1.0)
        check_range("dqn.eps_end", self.eps_end, 0.0, 1.0)
        check_range("dqn.eps_decay_frames", self.eps_decay_frames, 1, 10**9, integer=True)
        check_range("dqn.eps_decay_rate", self.eps_decay_rate, 0.0, 1.0)
        check_range("dqn.buffer_size", self.buffer_size, 1, 10**8, integer=True)
        check_range("dqn.reward_scale", self.reward_scale, 1e-6, 1e3)
        check_range("dqn.n_steps", self.n_steps, 1, 100, "decisions", integer=True)
        check_range("dqn.random_shift", self.random_shift, 0, 16, "pixels", integer=True)
        check_range("dqn.target_update_interval", self.target_update_interval, 1, 10**7, integer=True)
        check_range("dqn.target_tau", self.target_tau, 0.0, 1.0)
        check_range("dqn.guide_margin_weight", self.guide_margin_weight, 0.0, 100.0)
        check_range("dqn.guide_margin", self.guide_margin, 0.0, 100.0)
        check_range("dqn.guide_replay_share", self.guide_replay_share, 0.0, 0.95)
        if self.network not in NETWORKS:
            raise ValueError(f"dqn.network must be one of {NETWORKS}, got {self.network!r}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"dqn.precision must be one of {PRECISIONS}, got {self.precision!r}")
        if self.precision != "float32" and self.network == "mlp":
            raise ValueError(f"dqn.precision={self.precision} is for the CNNs' convolutions; the mlp network "
                             "learns in float32")
        if self.exploration not in ("egreedy", "softmax"):
            raise ValueError(f"dqn.exploration must be 'egreedy' or 'softmax', got {self.exploration!r}")
        check_range("dqn.softmax_temperature", self.softmax_temperature, 1e-3, 1e6)
        if self.loss not in ("l2", "smooth_l1"):
            raise ValueError(f"dqn.loss must be 'l2' or 'smooth_l1', got {self.loss!r}")
        if not self.hidden or any(not (1 <= h <= 4096) for h in self.hidden):
            raise ValueError(f"dqn.hidden must be widths in [1, 4096], got {self.hidden!r}")


def check_device(name: str, device: str) -> None:
    """``device`` names a torch device the learner can use here: cpu, or cuda[:i] with CUDA present."""
    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"{name} must be a torch device, cpu or cuda[:index], got {device!r}") from None
    if parsed.type not in ("cpu", "cuda"):
        raise ValueError(f"{name} must be cpu or cuda[:index], got {device!r}")
    if parsed.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"{name} is {device!r}, but this torch ({torch.__version__}) sees no CUDA device; "
                         "use cpu, or install a CUDA build of torch on a machine with a GPU")
    if parsed.type == "cuda" and parsed.index is not None and parsed.index >= torch.cuda.device_count():
        raise ValueError(f"{name} is {device!r}, but only {torch.cuda.device_count()} CUDA device(s) are visible")


@dataclass(frozen=True)
class RunConfig:
    """How long to train, how the data is collected, how often to evaluate and save."""

    episodes: int = 100                    # Table II: training stops after this many episodes ...
    frames: int = 0                        # ... or this many frames, if > 0 (--frames)
    num_worlds: int = 4                    # worlds collecting together, split evenly across the workers
    frames_per_batch: int = 16             # collected between bursts of updates
    updates_per_batch: int = 4             # gradient steps per batch (one per 4 frames)
    init_random_frames: int = 1024         # uniform-random actions before learning starts
    eval_interval: int = 5000              # frames between greedy evaluations
    eval_episodes: int = 8
    checkpoint_interval: int = 10000       # frames between checkpoints
    threads: int = 1                       # torch threads: 2 were measured ~12x slower on 2 cores
    workers: int = 1                       # collector processes (torchrl's MultiAsyncCollector); 1: this process
    ray: bool = False                      # collect on Ray (torchrl's RayCollector), run.workers collectors
    device: str = "cpu"                    # the learner's: networks, loss, replay storage ("cuda", "cuda:1")
    logger: str = "csv"                    # csv (train.csv, eval.csv only), tensorboard, wandb or mlflow, offline
    init_policy: str = ""                  # a policy file whose weights the Q-network starts from (a curriculum)

    def validate(self) -> None:
        check_range("run.episodes", self.episodes, 1, 10**7, integer=True)
        check_range("run.frames", self.frames, 0, 10**9, integer=True)
        check_range("run.num_worlds", self.num_worlds, 1, 64, integer=True)
        check_range("run.frames_per_batch", self.frames_per_batch, 1, 10**6, integer=True)
        if self.frames_per_batch % self.num_worlds:
            raise ValueError(f"run.frames_per_batch ({self.frames_per_batch}) must be a multiple of "
                             f"run.num_worlds ({self.num_worlds})")
        check_range("run.updates_per_batch", self.updates_per_batch, 0, 10**4, integer=True)
        check_range("run.init_random_frames", self.init_random_frames, 0, 10**8, integer=True)
        check_range("run.eval_interval", self.eval_interval, 1, 10**9, integer=True)
        check_range("run.eval_episodes", self.eval_episodes, 1, 10**5, integer=True)
        check_range("run.checkpoint_interval", self.checkpoint_interval, 1, 10**9, integer=True)
        check_range("run.threads", self.threads, 1, 256, integer=True)
        check_range("run.workers", self.workers, 1, 1024, integer=True)
        if self.num_worlds % self.workers:
            raise ValueError(f"run.num_worlds ({self.num_worlds}) must be a multiple of run.workers "
                             f"({self.workers}): the workers share the worlds evenly")
        check_device("run.device", self.device)
        check_logger(self.logger)
        if self.init_policy and not Path(self.init_policy).is_file():
            raise ValueError(f"run.init_policy must be a policy file, got {self.init_policy!r} (no such file)")


@dataclass(frozen=True)
class BrakingTrainConfig(TrainConfig):
    """Training the braking policy (seed 000 IV.D.a): Table II, except 80k frames and a learning
    rate of 5e-4, each for a measured reason (docs/results.md, "How the defaults were settled")."""

    task: BrakingConfig = field(default_factory=BrakingConfig)
    dqn: DQNConfig = field(default_factory=lambda: DQNConfig(lr=5e-4))
    run: RunConfig = field(default_factory=lambda: RunConfig(frames=80_000, eval_episodes=20))



@dataclass(frozen=True)
class DrivingTrainConfig(TrainConfig):
    """Training the driving policy (seed 000 IV.D.b): Table II, with its length as 100k frames,
    about 100 episodes of a policy that completes its routes (docs/results.md, "How the defaults were settled")."""

    task: DrivingConfig = field(default_factory=DrivingConfig)
    dqn: DQNConfig = field(default_factory=DQNConfig)
    run: RunConfig = field(default_factory=lambda: RunConfig(frames=100_000, eval_episodes=8, eval_interval=10_000))



def table_3_dqn(**changes) -> DQNConfig:
    """Seed 002 Table 3's learner (see :class:`HighwayTrainConfig`), with ``changes``."""
    values = dict(lr=5e-4, buffer_size=15_000, batch_size=32, gamma=0.7, target_update_interval=50,
                  eps_init=1.0, eps_end=0.05, eps_decay_frames=2_000, reward_scale=1.0, hidden=(256, 256))
    return DQNConfig(**{**values, **changes})


def table_3_run(**changes) -> RunConfig:
    """Seed 002 Table 3's schedule: 20000 decisions, learning from the 100th, one gradient step per
    decision (train frequency 1, gradient steps 1), collected 4 worlds at a time."""
    values = dict(frames=20_000, num_worlds=4, frames_per_batch=4, updates_per_batch=4, init_random_frames=100,
                  eval_interval=5_000, eval_episodes=8, checkpoint_interval=5_000)
    return RunConfig(**{**values, **changes})


@dataclass(frozen=True)
class HighwayTrainConfig(TrainConfig):
    """Training seed 002's highway policy: its Table 3, with Stable-Baselines3's DQN defaults
    where the table is silent (the paper trained with SB3).

    Table 3: MLP policy, learning rate 5e-4, buffer 15000, learning starts 100, batch 32,
    gamma 0.7, train frequency 1, gradient steps 1, target update interval 50, 20000
    timesteps. SB3 defaults: epsilon from 1.0 to 0.05 over the first 10 % of the run, Huber
    loss, gradient norm clipped at 10, no reward scaling. The MLP is [256, 256] (rl-agents'
    DQN for highway-env) rather than SB3's [64, 64], for a measured reason (docs/results.md,
    "How the highway defaults were settled").
    """

    task: HighwayTaskConfig = field(default_factory=HighwayTaskConfig)
    dqn: DQNConfig = field(default_factory=lambda: table_3_dqn())
    run: RunConfig = field(default_factory=lambda: table_3_run())
    avoidance: AvoidanceConfig = field(default_factory=AvoidanceConfig)


@dataclass(frozen=True)
class MultilaneTrainConfig(TrainConfig):
    """Training seed 004's policy. The paper gives only its exploration: epsilon from 0.9,
    multiplied by 0.9992 each step; the rest is seed 002's Table 3 and network (the same
    kind of highway decisions), 20000 steps being 200 of its 100-step episodes. Seed 004
    trains with its collision-avoidance layer on (``avoidance.enabled``); the rewards, which
    reach -150 per step, are scaled by 0.01 for the learner.
    """

    task: MultilaneConfig = field(default_factory=MultilaneConfig)
    dqn: DQNConfig = field(default_factory=lambda: table_3_dqn(
        eps_init=0.9, eps_end=0.0, eps_decay_rate=0.9992, reward_scale=0.01))
    run: RunConfig = field(default_factory=lambda: table_3_run())
    avoidance: AvoidanceConfig = field(default_factory=lambda: AvoidanceConfig(enabled=True))


@dataclass(frozen=True)
class PixelTrainConfig(TrainConfig):
    """Training seed 003's camera steering policy, with its values: Huber loss, Adam at 1e-3,
    replay of 10000 transitions (stored as uint8 images), batch 32, target network every
    1000 gradient steps, gamma 0.9, epsilon from 1.0 to 0.05 over 10000 steps, 150
    episodes (IV, IV.B-C, VI.C), fully connected 256 -> 32 -> 13 (VIII).

    Where it is silent: one gradient step per 4 frames (the Atari DQN's rhythm) after
    1000 random frames, rewards x 0.1 for the learner (a step earns at most 0.15 and a
    penalty costs 10, whose large errors the Huber loss takes linearly), and the lighter ``cnn`` network (see
    :mod:`agents.learner.networks`; ``dqn.network=cnn_seed003`` is the paper's as described).
    """

    task: PixelConfig = field(default_factory=PixelConfig)
    dqn: DQNConfig = field(default_factory=lambda: DQNConfig(
        lr=1e-3, batch_size=32, gamma=0.9, eps_init=1.0, eps_end=0.05, eps_decay_frames=10_000,
        buffer_size=10_000, hidden=(256, 32), network="cnn", target_update_interval=1_000,
        loss="smooth_l1", reward_scale=0.1))
    run: RunConfig = field(default_factory=lambda: RunConfig(
        episodes=150, num_worlds=4, frames_per_batch=8, updates_per_batch=2, init_random_frames=1_000,
        eval_interval=10_000, eval_episodes=4, checkpoint_interval=10_000))


# Named pixel configurations: `mjdrive train pixels` overrides (docs/results.md's rows). seed003 is
# PixelTrainConfig as it stands; the others are issue #15's levers on a 64 x 64 image: two frames
# stacked, each decision held for two periods (10 Hz), seed 003's full network (its third stage
# unstrided, a 4 x 4 map at this size) and the target network synced every 250 gradient steps.
# junctions64 drives the turning routes 0-2 on the command at the next junction (CARLA's
# conditional driving), slowing for the corners, with twice the decisions; junctions64_branched
# has one network head per command (networks.py), junctions64_5hz decides at 5 Hz, and
# junctions64_empty drives empty streets (no cars, no traffic lights), junctions64_empty_steer1 also
# with the full steering range (a 6 m right turn needs 0.73 of it, at seed 003's edge); the _guide ones
# are also paid for steering as the route's pure-pursuit guide does (task.guide_reward). The _traffic_
# ones bring the 10 cars and the traffic lights back for a policy that learned the empty streets, with
# less exploration and room to wait at red lights. quick40 learns lane keeping on empty streets in about
# a minute (masks at 40 x 40, 5 Hz, a faster epsilon decay and target sync, one gradient step per two
# decisions): the test suite's pixel learning check; the _nstep3 ones learn from 3-step returns.
_PIXEL_LEVERS = ("task.image_size=64", "task.frame_stack=2", "task.action_repeat=2", "dqn.network=cnn_seed003",
                 "dqn.target_update_interval=250")
_JUNCTIONS = ("task.routes=0,1,2", "task.command=true", "task.curve_speed=true", "run.frames=80000")
# the traffic stage after the empty streets: the guide, 10 cars, room for red-light waits, less exploration
_TRAFFIC_STAGE = (*_JUNCTIONS, "task.max_steer=1.0", "task.guide_reward=1.0", "task.max_steps=2500",
                  "dqn.eps_init=0.2", "run.frames=50000")


def _levers_with(image: str, *changes: str) -> tuple[str, ...]:
    """The overrides of camera input ``image`` with the levers, and ``changes`` ("key=value") beside
    them or in place of a lever's own value."""
    merged = {"task.image": image, **parse_overrides(list(_PIXEL_LEVERS)), **parse_overrides(list(changes))}
    return tuple(f"{key}={value}" for key, value in merged.items())


PIXEL_CONFIGS: dict[str, tuple[str, ...]] = {
    "seed003": (),
    "gray64": _levers_with("gray", "run.frames=40000"),
    "masks64": _levers_with("masks", "run.frames=40000"),
    # masks64 evaluated every 5000 decisions (eight picks for best.pt in place of four): its training is
    # masks64's to the last digit (evaluations draw nothing from training), as table3_select is table3's.
    "masks64_select": _levers_with("masks", "run.frames=40000", "run.eval_interval=5000"),
    # masks64 also paid for steering as the route's pure-pursuit guide does (task.guide_reward, a reward
    # from the route's geometry that the policy never sees); the shipped pixel policy's configuration.
    "masks64_guide": _levers_with("masks", "run.frames=40000", "task.guide_reward=1.0"),
    # masks64_guide trained for 60000 decisions: its first 40000 are masks64_guide's to the last digit, so it
    # adds two later candidates for best.pt and 20000 more decisions of learning (for a seed that learns late):
    # target 1's final configuration (docs/results.md).
    "masks64_guide_60k": _levers_with("masks", "run.frames=60000", "task.guide_reward=1.0"),
    "masks_depth64": _levers_with("masks_depth", "run.frames=40000"),
    "junctions64": _levers_with("masks", *_JUNCTIONS),
    "junctions64_branched": _levers_with("masks", *_JUNCTIONS, "dqn.network=cnn_seed003_branched"),
    "junctions64_5hz": _levers_with("masks", *_JUNCTIONS, "task.action_repeat=4"),
    "junctions64_empty": _levers_with("masks", *_JUNCTIONS, "task.traffic=0"),
    "junctions64_empty_steer1": _levers_with("masks", *_JUNCTIONS, "task.traffic=0", "task.max_steer=1.0",
                                             "run.frames=100000"),
    "junctions64_guide": _levers_with("masks", *_JUNCTIONS, "task.max_steer=1.0", "task.guide_reward=1.0",
                                      "run.frames=100000"),
    "junctions64_empty_guide": _levers_with("masks", *_JUNCTIONS, "task.traffic=0", "task.max_steer=1.0",
                                            "task.guide_reward=1.0", "run.frames=100000"),
    "junctions64_traffic_from_empty": _levers_with(
        "masks", *_TRAFFIC_STAGE, "run.init_policy=policies/pixels_junctions64_empty_guide_dqn_seed0.pt"),
    "junctions64_traffic_after_empty": _levers_with("masks", *_TRAFFIC_STAGE),  # run.init_policy: PIXEL_STAGES
    "quick40": ("task.image=masks", "task.image_size=40", "task.action_repeat=4", "task.traffic=0",
                "dqn.eps_decay_frames=2000", "dqn.target_update_interval=100", "run.init_random_frames=500",
                "run.updates_per_batch=4", "run.eval_interval=2000", "run.frames=6000"),
}
PIXEL_CONFIGS["quick40_nstep3"] = (*PIXEL_CONFIGS["quick40"], "dqn.n_steps=3")  # the n-step lever, alone
# quick128: quick40 at seed 003's 128 x 128, where the convolutions are most of a gradient step
# (channels-last, as its runs were made); quick128_bf16 learns them in bfloat16 mixed precision
# (the precision lever, alone).
PIXEL_CONFIGS["quick128"] = (*PIXEL_CONFIGS["quick40"], "task.image_size=128", "dqn.channels_last=true")
PIXEL_CONFIGS["quick128_bf16"] = (*PIXEL_CONFIGS["quick128"], "dqn.precision=bfloat16")
PIXEL_CONFIGS["junctions64_traffic_from_empty_nstep3"] = (*PIXEL_CONFIGS["junctions64_traffic_from_empty"],
                                                        "dqn.n_steps=3")  # the n-step lever on target 2
PIXEL_CONFIGS["junctions64_traffic_from_empty_lr3e4"] = (*PIXEL_CONFIGS["junctions64_traffic_from_empty"],
                                                       "dqn.lr=3e-4")  # a slower fine-tune (seed 003: 1e-3)

# Curriculum stages: a configuration here starts from the best policy (best.pt) of the same algorithm
# and seed's run of the configuration it names (scripts/pixels_dqn_ddqn.py trains that stage first).
# junctions64_traffic_from_empty is the same stage, every seed from one shipped Deep Q-Network file.
PIXEL_STAGES: dict[str, str] = {"junctions64_traffic_after_empty": "junctions64_empty_guide"}


# Named highway configurations (`mjdrive train highway` overrides; scripts/highway_density.py's rows):
# table3 is HighwayTrainConfig as it stands (seed 002's Table 3); table3_nstep3 learns from 3-step
# returns, issue #15's n-step lever (the crash looked at, at 20 vehicles, was a rear-end closing for
# 4 decisions: a cost that one-step targets carry back one decision per update).
# table3_select evaluates twice as often on twice the episodes, so that best.pt (the run's best
# evaluation) is picked among eight checkpoints on 16 episodes each rather than four on 8.
HIGHWAY_CONFIGS: dict[str, tuple[str, ...]] = {
    "table3": (),
    "table3_nstep3": ("dqn.n_steps=3",),
    "table3_select": ("run.eval_interval=2500", "run.eval_episodes=16"),
}
# table3_select with the target network synced every 500 gradient steps (Table 3: 50): a steadier learner?
HIGHWAY_CONFIGS["table3_select_sync500"] = (*HIGHWAY_CONFIGS["table3_select"], "dqn.target_update_interval=500")
# table3_select trained for 40000 decisions (Table 3: 20000), evaluated as often: its first 20000 decisions are
# table3_select's to the last digit (evaluations draw nothing from training), so it adds eight later picks
# (target 6's configuration until table3_select64_40k_polyak; docs/results.md, seed 002 at low density).
HIGHWAY_CONFIGS["table3_select_40k"] = (*HIGHWAY_CONFIGS["table3_select"], "run.frames=40000")
# table3_select_40k trained on to 60000 decisions: its first 40000 are table3_select_40k's to the last digit,
# so it adds eight later picks and 20000 more decisions of learning. Measured, not kept (docs/results.md).
HIGHWAY_CONFIGS["table3_select_60k"] = (*HIGHWAY_CONFIGS["table3_select"], "run.frames=60000")
# table3_select_40k picking best.pt on 64 greedy episodes per evaluation in place of 16: its training is
# table3_select_40k's to the last digit (evaluations draw nothing from training); only the pick can move.
HIGHWAY_CONFIGS["table3_select64_40k"] = (*HIGHWAY_CONFIGS["table3_select_40k"], "run.eval_episodes=64")
# table3_select64_40k with the target network Polyak-averaged every gradient step (tau 0.02: its time
# constant, 1 / tau, is Table 3's 50 steps between hard syncs) in place of those hard syncs: target 6's
# configuration, and the shipped highway policy's (docs/results.md).
HIGHWAY_CONFIGS["table3_select64_40k_polyak"] = (*HIGHWAY_CONFIGS["table3_select64_40k"], "dqn.target_tau=0.02")
# _polyak01: tau 0.01 (a time constant of 100 steps), a slower-moving target than _polyak's 0.02. Measured on
# validation, not kept (docs/results.md).
HIGHWAY_CONFIGS["table3_select64_40k_polyak01"] = (*HIGHWAY_CONFIGS["table3_select64_40k"], "dqn.target_tau=0.01")
# table3_select_40k discounting by 0.8 in place of Table 3's 0.7: at 20 vehicles most collisions are the ego
# closing at 27 m/s on a slower car ahead in the right lane over two or three decisions (docs/results.md),
# a cost that 0.7 weighs at 0.34-0.49 three and two decisions ahead, 0.8 at 0.51-0.64.
HIGHWAY_CONFIGS["table3_select_40k_gamma08"] = (*HIGHWAY_CONFIGS["table3_select_40k"], "dqn.gamma=0.8")
# Both levers at once, picked on 16 episodes per evaluation (a third of the time of 64 per run).
HIGHWAY_CONFIGS["table3_select_40k_polyak_gamma08"] = (*HIGHWAY_CONFIGS["table3_select_40k_gamma08"], "dqn.target_tau=0.02")


# Named ray configurations (mjdrive train rays overrides; scripts/rays_seeds.py): seed001 is seed 001's
# agent and inputs; route guides by the shortest street route (its bearing 12 m on, its length, progress
# judged along it); _lead also observes the heading command's lead over the car's heading (the state the
# actions turn); _guide pays 0.1 per decision turning as the route guide does (as much as a decision's
# progress); _beam10 makes each of the three beams 10 degrees wide (rays a degree apart at body height).
RAY_CONFIGS: dict[str, tuple[str, ...]] = {
    "seed001": (),
    "route": ("task.guidance=route", "task.progress=route"),
}
RAY_CONFIGS["route_lead"] = (*RAY_CONFIGS["route"], "task.observe_lead=true")
RAY_CONFIGS["route_lead_guide"] = (*RAY_CONFIGS["route_lead"], "task.guide_reward=0.1")
RAY_CONFIGS["route_lead_guide_beam10"] = (*RAY_CONFIGS["route_lead_guide"], "task.beam_width=0.1745")
# Seed 001's agent has no target network (a hard update every gradient step), which makes Double DQN
# the same algorithm as DQN (the same runs to the last digit); _sync500 lets the target lag 500 steps.
RAY_CONFIGS["route_lead_guide_sync500"] = (*RAY_CONFIGS["route_lead_guide"], "dqn.target_update_interval=500")
# _egreedy explores epsilon-greedily (1.0 to 0.05 over 20000 decisions) in place of seed 001's
# softmax(100 Q), which is all but greedy once actions' Q-values stand 0.05 apart (odds e^5).
RAY_CONFIGS["route_lead_guide_egreedy"] = (*RAY_CONFIGS["route_lead_guide"], "dqn.exploration=egreedy",
                                           "dqn.eps_init=1.0", "dqn.eps_end=0.05", "dqn.eps_decay_frames=20000")
# scan61 reads 61 beams 3 degrees apart across +-90 degrees (a rangefinder's scan: seed 001's three thin
# beams pass a cone half a metre beside the car's line, and a cone is 0.14 m across at the beams' height);
# _gap pays guide_reward for turning as the gap-following rule on those beams does (the route's bearing,
# or the free heading nearest it: mjdrive.tasks.gap_follow), which alone reaches 90 % and 80 % of 20
# validation episodes from the two corners (scripts/rays_guides.py --eval-seed 3000).
SCAN61 = "task.ray_angles=" + ",".join(f"{angle:.6f}" for angle in fan_angles(90.0, 3.0))
RAY_CONFIGS["scan61_route_lead"] = (*RAY_CONFIGS["route_lead"], SCAN61)
RAY_CONFIGS["scan61_route_lead_gap"] = (*RAY_CONFIGS["scan61_route_lead"], "task.guide=gap", "task.guide_reward=0.1")
RAY_CONFIGS["scan61_route_lead_gap05"] = (*RAY_CONFIGS["scan61_route_lead"], "task.guide=gap", "task.guide_reward=0.5")
# _h256: two hidden layers of 256 in place of seed 001's one of 30 (the gap rule is a geometric function
# of 61 ranges); _sync100: a target network synced every 100 gradient steps (so Double DQN differs from DQN).
RAY_CONFIGS["scan61_route_lead_gap05_h256"] = (*RAY_CONFIGS["scan61_route_lead_gap05"], "dqn.hidden=256,256")
RAY_CONFIGS["scan61_route_lead_gap05_h256_sync100"] = (*RAY_CONFIGS["scan61_route_lead_gap05_h256"],
                                                        "dqn.target_update_interval=100")
# _margin adds DQfD's large-margin loss towards the gap guide's actions (weight 1, margin 0.8, Hester et al.
# 2018) to the TD loss: the guide reward alone left the policy agreeing with the guide on 3 decisions in 4.
RAY_CONFIGS["scan61_gap05_h256_margin"] = (*RAY_CONFIGS["scan61_route_lead_gap05_h256"], "dqn.guide_margin_weight=1.0")
RAY_CONFIGS["scan61_gap05_h256_margin_sync100"] = (*RAY_CONFIGS["scan61_gap05_h256_margin"],
                                                   "dqn.target_update_interval=100")
# _margin10 weighs the margin loss ten times the TD loss (all but imitation, with the task's rewards kept);
# _x2 takes two gradient steps per decision collected in place of one.
RAY_CONFIGS["scan61_gap05_h256_margin10"] = (*RAY_CONFIGS["scan61_route_lead_gap05_h256"], "dqn.guide_margin_weight=10.0")
RAY_CONFIGS["scan61_gap05_h256_margin10_x2"] = (*RAY_CONFIGS["scan61_gap05_h256_margin10"], "run.updates_per_batch=8")
# mem6_plan: the planning guide (mjdrive.tasks.arc_planner: every sequence of four actions rolled
# forward with the car's footprint against the beams' hits) in place of the gap rule, on the hits of
# the last six scans (task.scan_memory=6), which the policy reads too as a ring of 72 ranges around
# the car: what passed behind the bumper, beside the body, where no beam looks.
RAY_CONFIGS["scan61_mem6_plan_margin"] = (*RAY_CONFIGS["scan61_route_lead"], "task.scan_memory=6", "task.guide=plan",
                                          "task.guide_reward=0.5", "dqn.hidden=256,256", "dqn.guide_margin_weight=1.0")
RAY_CONFIGS["scan61_mem6_plan_margin10"] = (*RAY_CONFIGS["scan61_mem6_plan_margin"], "dqn.guide_margin_weight=10.0")
# _focus draws a quarter of each replayed batch from the transitions where the acting policy left the planner's
# action (agents.learner.replay): the learner's own mistakes (14-16 % of a run's transitions), replayed about
# 1.7 times as often. Measured on validation, not kept (docs/results.md).
RAY_CONFIGS["scan61_mem6_plan_margin_focus"] = (*RAY_CONFIGS["scan61_mem6_plan_margin"], "dqn.guide_replay_share=0.25")
# _plan3 looks three decisions ahead (27 sequences) in place of four (81): a cheaper guide, for the time budget.
RAY_CONFIGS["scan61_mem6_plan3_margin"] = (*RAY_CONFIGS["scan61_mem6_plan_margin"], "task.plan_horizon=3")
# _shield trains behind the ray shield (agents.rules.ray_shield: the policy's best-valued action among those
# its planner keeps clear longest, at 0.5 m), as seed 004 trains behind its layer: the replay holds what the
# car did, and episodes run on past the obstacles the shield steers round.
RAY_CONFIGS["scan61_mem6_plan3_margin_shield"] = (*RAY_CONFIGS["scan61_mem6_plan3_margin"], "task.clearance=true",
                                                  "shield.enabled=true")
# _clear observes the shield's three clearances too (task.observe_clearance: each action's time clear, s),
# so that the policy can learn which way stays open.
RAY_CONFIGS["scan61_mem6_plan_margin_clear"] = (*RAY_CONFIGS["scan61_mem6_plan_margin"], "task.observe_clearance=true")


@dataclass(frozen=True)
class RayTrainConfig(TrainConfig):
    """Training seed 001's destination seeker with its agent's values: a 30-unit hidden
    layer, Adam at 1e-3, gamma 0.9, replay of 100000, batches of 100, learning from the
    100th transition with one update per step, the action drawn from softmax(100 Q), and
    no separate target network (a hard update every gradient step). The paper trains
    until it is stopped; here 60000 decisions. Training episodes start anywhere on the
    streets (the destination stays at the far corner), so that the car meets every street
    and junction, as seed 001's car does driving to and from its destination; evaluation
    starts at the corner. Options beyond seed 001 (off by default; see mjdrive.tasks.rays):
    task.guidance=route|both (the bearing to the shortest street route's look-ahead point,
    task.route_ahead m on, and the route's length), task.progress=route, task.goal_range=lo,hi
    (destinations drawn by route distance), task.round_trip=true, task.start=far_corner,
    task.ray_angles (a scan), task.guide=route|gap|plan with task.guide_reward, task.scan_memory=N;
    shield.enabled=true with task.clearance=true trains behind the ray shield (agents.rules.ray_shield).
    """

    task: RayConfig = field(default_factory=lambda: RayConfig(start="anywhere"))
    dqn: DQNConfig = field(default_factory=lambda: DQNConfig(
        lr=1e-3, batch_size=100, gamma=0.9, buffer_size=100_000, hidden=(30,), target_update_interval=1,
        exploration="softmax", softmax_temperature=100.0, loss="smooth_l1", reward_scale=1.0))
    run: RunConfig = field(default_factory=lambda: RunConfig(
        frames=60_000, num_worlds=4, frames_per_batch=4, updates_per_batch=4, init_random_frames=100,
        eval_interval=5_000, eval_episodes=8, checkpoint_interval=10_000))
    shield: ShieldConfig = field(default_factory=ShieldConfig)  # train behind agents.rules.ray_shield

    def validate(self) -> None:
        super().validate()
        if self.shield.enabled and not self.task.clearance:
            raise ValueError("shield.enabled=true needs task.clearance=true: the shield reads the task's clearances")
