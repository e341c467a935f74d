"""Training a task's policy with DQN or Double DQN.

:func:`train` only wires the parts, in the order things happen in its loop
(as CleanRL's ``dqn.py``): collect a batch with the exploring policy, store
it, decay the exploration, take some gradient steps, sync the target network,
log, evaluate, save. The parts:

* :func:`start_or_resume`: the run's config, new or read back from its training state;
* :class:`Learner`: torchrl's actor, exploration, loss, target updater, optimiser and
  replay buffer (built in :mod:`agents.learner.dqn`, or :mod:`agents.learner.replay`'s), and their state,
  on ``run.device``;
* :func:`make_collector`: torchrl's collector: in this process, in ``run.workers``
  processes (``MultiAsyncCollector``) or on Ray (``RayCollector``); the worlds stay on the CPU;
* :class:`Evaluator`: greedy evaluations on fixed episodes, keeping the best policy;
* :class:`RunFiles`: the run directory's files.

A run directory holds ``config.json`` (command, seed, config), ``train.csv``
and ``eval.csv`` (and, with ``run.logger``, a torchrl logger's files: :mod:`agents.learner.loggers`),
``policy.pt`` (the latest policy, small), ``best.pt`` (the policy of the best
evaluation) and ``state.pt`` (everything needed to resume).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torchrl.collectors import Collector, MultiAsyncCollector
from torchrl.data import Categorical
from torchrl.envs import Compose, RewardScaling, RewardSum, TransformedEnv
from torchrl.weight_update import SharedMemWeightSyncScheme

from agents.cluster import import_ray, inherit_worker_env, ray_init_options, use_ray
from agents.evaluation.episodes import episode_seeds, run_episodes, summarise
from agents.learner.checkpoints import PolicyFile, load_state, save_state
from agents.learner.config import ALGORITHMS
from agents.learner.dqn import (
    GUIDE_ACTION_KEY,
    NStepReturns,
    guide_margin_loss,
    load_target_updater_state,
    make_actor,
    make_buffer,
    make_exploration,
    make_loss,
    make_optimizer,
    make_policy,
    make_target_updater,
    target_updater_state,
)
from agents.learner.loggers import CSVLog, flush_logger, make_logger
from agents.learner.networks import joined_vector_spec
from agents.learner.policies import start_from_policy
from agents.learner.replay import GuideFocusedReplay
from agents.registry import record, train_config
from agents.rules.avoidance import AvoidanceLayer
from agents.rules.ray_shield import SHIELDED_KEY, RayShield
from mjdrive.configs import flatten
from mjdrive.envs import make_env
from mjdrive.files import write_text_atomically
from mjdrive.tasks import TASKS
from mjdrive.tasks.base import COLLISION

EVAL_SEED_OFFSET = 1_000_003  # evaluation episodes never share seeds with training ones
# The Summary measures an in-training evaluation may log, beside success and mean return.
_LOGGED = ("collisions", "departures", "mean_abs_d", "mean_abs_phi", "mean_duration", "median_final_gap")


@dataclass
class TrainResult:
    out: Path
    frames: int
    episodes: int
    seconds: float
    last_eval: dict


@dataclass
class Run:
    """What one run is: its task, algorithm, seed, overrides and the config they make."""

    task: str
    algo: str
    seed: int
    overrides: dict[str, str]
    config: object
    command: str = ""


def start_or_resume(task: str, algo: str, seed: int, out: Path, overrides: dict[str, str] | None,
                    command: str, resume: bool) -> tuple[Run, dict | None]:
    """The run in ``out`` and its training state: a new run (refused if ``out`` already holds one),
    or with ``resume`` the one there, whose config may change only in ``run.*`` settings."""
    if algo not in ALGORITHMS:
        raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
    overrides = dict(overrides or {})
    state = load_state(out / "state.pt") if resume else None
    if state is not None:
        changed = {k: v for k, v in overrides.items() if not k.startswith("run.") and state["overrides"].get(k) != v}
        if changed:
            raise ValueError(f"{out} was trained with {state['overrides']}; a resumed run may change "
                             f"only run.* settings, not {changed}")
        if (state["task"], state["algo"], state["seed"]) != (task, algo, seed):
            raise ValueError(f"{out} holds a {state['task']} {state['algo']} run with seed {state['seed']}; "
                             f"resume it with those, not {task} {algo} {seed}")
        overrides = {**state["overrides"], **{k: v for k, v in overrides.items() if k.startswith("run.")}}
    elif (out / "state.pt").exists():
        raise FileExistsError(f"{out} already holds a run: pass --resume to continue it, or choose another --out")
    return Run(task, algo, seed, overrides, train_config(task, overrides), command), state


class Learner:
    """DQN's parts for one run, from torchrl: the greedy actor over the task's policy inputs, the
    exploring policy (with seed 004's layer or the ray shield when the config enables it), the loss (Double DQN for
    ``ddqn``), the target updater, the optimiser and the replay buffer, all on ``run.device``."""

    def __init__(self, run: Run, action_spec):
        dqn = run.config.dqn
        self.device = torch.device(run.config.run.device)
        task_class = TASKS[run.task][0]
        guide_options = [name for name, value in (("dqn.guide_margin_weight", dqn.guide_margin_weight),
                                                  ("dqn.guide_replay_share", dqn.guide_replay_share)) if value > 0]
        if guide_options and GUIDE_ACTION_KEY not in task_class.info_keys:
            raise ValueError(f"{guide_options[0]} must be 0 for {run.task}: it learns from the task's guide actions "
                             f"(info '{GUIDE_ACTION_KEY}'), which {run.task}'s steps do not give")
        self.keep_guide = bool(guide_options)  # store() keeps the guide's action with each transition
        self.keys = task_class.input_keys(run.config.task)
        self.specs = [task_class.policy_specs(run.config.task)[k] for k in self.keys]
        action_spec = action_spec.to(self.device)
        self.actor = make_actor(self.specs, self.keys, action_spec, dqn)
        if run.config.run.init_policy:  # before the loss copies the weights into its target network
            start_from_policy(self.actor, run.config.run.init_policy, run.task, dqn.network, self.keys)
        self.actor = self.actor.to(self.device)
        self.actor.eval()  # acting uses batch normalisation's running statistics; only updates train
        self.exploration = make_exploration(action_spec, dqn).to(self.device)
        self.policy = make_policy(self.actor, self.exploration)
        self.greedy = self.actor
        avoidance = getattr(run.config, "avoidance", None)
        if avoidance is not None and avoidance.enabled:  # seed 004: the rule acts in training and evaluation alike
            self.policy, self.greedy = AvoidanceLayer(self.policy, avoidance), AvoidanceLayer(self.actor, avoidance)
        shield = getattr(run.config, "shield", None)
        if shield is not None and shield.enabled:  # the ray shield, likewise
            self.policy, self.greedy = RayShield(self.policy), RayShield(self.actor)
        self.loss = make_loss(self.actor, action_spec, dqn, run.algo).to(self.device)
        self.target = make_target_updater(self.loss, dqn)
        self.optimizer = make_optimizer(self.loss, dqn)
        self.buffer = (GuideFocusedReplay(dqn.buffer_size, dqn.batch_size, dqn.guide_replay_share, GUIDE_ACTION_KEY,
                                          self.device)
                       if dqn.guide_replay_share > 0 else make_buffer(dqn, self.device))
        self.n_step = NStepReturns(dqn.n_steps, dqn.gamma) if dqn.n_steps > 1 else None
        self.num_actions = int(action_spec.n)
        self.dqn = dqn

    def store(self, batch) -> None:
        """A collected batch (worlds x time) into the replay buffer, as n-step transitions with
        ``dqn.n_steps`` > 1; what only logging reads is left out, but for the guide's action (the
        margin loss's label and the focused replay's, from the step's info: the guide's action at the
        transition's first state)."""
        guide = batch.get(("next", "info", GUIDE_ACTION_KEY)) if self.keep_guide else None
        batch = batch.exclude("info", ("next", "info"), "episode_reward", ("next", "episode_reward"),
                              "avoidance_intervened", SHIELDED_KEY)
        if guide is not None:
            batch.set(GUIDE_ACTION_KEY, guide)
        if self.n_step is not None:
            batch = self.n_step(batch)
            if batch is None:
                return
        self.buffer.extend(batch.reshape(-1))

    def update(self, steps: int) -> list[float]:
        """``steps`` gradient steps on replayed batches, the target synced as configured; their losses."""
        losses = []
        self.actor.train()
        for _ in range(steps):
            replayed = self.buffer.sample()
            loss_value = self.loss(replayed)["loss"]
            if self.dqn.guide_margin_weight > 0:
                loss_value = loss_value + self.dqn.guide_margin_weight * guide_margin_loss(
                    self.actor, replayed, self.dqn.guide_margin)
            self.optimizer.zero_grad()
            loss_value.backward()
            torch.nn.utils.clip_grad_norm_(self.loss.parameters(), self.dqn.max_grad_norm)
            self.optimizer.step()
            self.target.step()
            losses.append(float(loss_value.detach()))
        self.actor.eval()
        return losses

    def policy_file(self, run: Run, counters: dict) -> PolicyFile:
        """The greedy network and what made it, as a shippable policy file."""
        vector = joined_vector_spec(self.specs)  # the vector input: the whole observation, or what is beside an image
        weights = self.actor.module[0].module.state_dict()
        return PolicyFile(task=run.task, algo=run.algo, observation_key=self.keys[0],
                          observation_names=list(vector.names), low=list(vector.low), high=list(vector.high),
                          num_actions=self.num_actions, hidden=list(self.dqn.hidden),
                          state_dict={k: v.detach().cpu().clone() for k, v in weights.items()},
                          config=flatten(run.config), command=run.command, seed=run.seed,
                          frames=counters["frames"], episodes=counters["episodes"], network=self.dqn.network,
                          input_keys=list(self.keys),
                          image_shape=list(self.specs[0].shape) if len(self.specs) > 1 else [])

    def state_dict(self) -> dict:
        return {"loss": self.loss.state_dict(), "optimizer": self.optimizer.state_dict(),
                "exploration": self.exploration.state_dict(), "buffer": self.buffer.state_dict(),
                "target_updater": target_updater_state(self.target)}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.exploration.load_state_dict(state["exploration"])
        self.buffer.load_state_dict(state["buffer"])
        if "target_updater" in state:  # state files from before 2026-12-22 restart the sync count at 0
            load_target_updater_state(self.target, state["target_updater"])


class Evaluator:
    """Greedy evaluations on the same episodes each time (so that they compare), in the task config
    the task's evaluations run in; the best one (success, then return) is kept as ``best.pt``."""

    def __init__(self, run: Run, actor, files: RunFiles, device: torch.device):
        self.record = record(run.task)
        episodes = run.config.run.eval_episodes
        self.seed = run.seed + EVAL_SEED_OFFSET
        self.env = make_env(run.task, self.record.evaluation_task(run.config.task),
                            min(episodes, run.config.run.num_worlds), self.seed)
        self.actor = actor if device.type == "cpu" else _OnDevice(actor, device)
        self.episodes, self.files = episodes, files
        self.columns = [c for c in self.record.columns if c in _LOGGED]  # only the measures that apply to the task
        rows = files.eval_log.rows
        self.best = max(((r["success"], r["mean_return"]) for r in rows), default=(-1.0, -np.inf))

    def __call__(self, counters: dict, policy_file) -> dict:
        """Evaluate now; returns the logged row. ``policy_file()`` gives the policy to keep if best."""
        episodes = run_episodes(self.env, self.actor, episode_seeds(self.seed, self.episodes))
        summary = summarise(episodes, self.record.success)
        row = {"frames": counters["frames"], "episodes": counters["episodes"], "success": summary.success,
               "mean_return": summary.mean_return, **{c: getattr(summary, c) for c in self.columns}}
        self.files.eval_log.add(row)
        if (summary.success, summary.mean_return) > self.best:
            self.best = (summary.success, summary.mean_return)
            policy_file().save(self.files.out / "best.pt")
        return row

    def close(self) -> None:
        self.env.close()


class _OnDevice:
    """``module`` on ``device`` acting on the CPU worlds' tensordicts: moved there and back."""

    def __init__(self, module, device: torch.device):
        self.module, self.device = module, device

    def __call__(self, tensordict):
        return self.module(tensordict.to(self.device)).to("cpu")


@dataclass(frozen=True)
class TrainingEnv:
    """Builds the environment one collector steps: ``num_worlds`` worlds of the task, the episode
    return summed before the reward is scaled (so the logged return is in the task's units).
    Picklable, so collector processes and Ray actors build their own."""

    task: str
    config: object
    num_worlds: int
    seed: int
    reward_scale: float

    def __call__(self) -> TransformedEnv:
        return TransformedEnv(make_env(self.task, self.config, self.num_worlds, self.seed),
                              Compose(RewardSum(), RewardScaling(loc=0.0, scale=self.reward_scale)))


def collector_action_spec(run: Run) -> Categorical:
    """The action spec of one collector's environment: the task's action count, batched over the
    worlds each collector steps (what the exploration draws random actions for)."""
    settings = run.config.run
    count = TASKS[run.task][0].action_count(run.config.task)
    return Categorical(count, shape=(settings.num_worlds // settings.workers,), dtype=torch.int64)


def make_collector(run: Run, policy, frames: int):
    """torchrl's collector for ``run`` resuming at ``frames``: one ``Collector`` in this process, or
    ``run.workers`` collectors in processes (``MultiAsyncCollector``) or on Ray (``RayCollector``).

    The workers share ``run.num_worlds`` worlds evenly; each batch is ``run.frames_per_batch``
    frames of one worker, handed over as it comes, so the workers go on collecting while the
    learner updates (a synchronous collector, which waits for all workers and then for the
    learner, was measured no faster than one process here: docs/benchmarks.md). Worker w's
    worlds draw from seed ``seed + frames + 7919 w``. The policy runs on ``run.device``, the
    worlds on the CPU.
    """
    settings = run.config.run
    workers = settings.workers
    envs = [TrainingEnv(run.task, run.config.task, settings.num_worlds // workers, run.seed + frames + 7919 * w,
                        run.config.dqn.reward_scale) for w in range(workers)]
    common = dict(frames_per_batch=settings.frames_per_batch, total_frames=-1,
                  init_random_frames=max(0, settings.init_random_frames - frames),
                  policy_device=settings.device, env_device="cpu", storing_device="cpu")
    # The policies are feed-forward and the worlds give every key they read: no transform to add
    # (torchrl 0.16 would otherwise append an InitTracker to every world).
    no_added_transforms = {"auto_register_policy_transforms": False}
    if use_ray(settings.ray):
        import_ray()
        from torchrl.collectors.distributed import RayCollector

        # total_frames: torchrl 0.15's RayCollector takes -1 ("no end") as a goal already reached.
        collector = RayCollector(envs, policy, collector_class=Collector, num_collectors=workers, sync=False,
                                 collector_kwargs=dict(no_added_transforms),  # each remote Collector's own
                                 remote_configs={"num_cpus": 1, "num_gpus": 0},
                                 ray_init_config=ray_init_options(workers),
                                 **{**common, "total_frames": 2**62})
        collector.update_policy_weights_(policy)  # the first sync names the policy later ones copy from
        return collector
    if workers == 1:
        return Collector(envs[0](), policy, **common, **no_added_transforms)
    inherit_worker_env()
    # atomic: each worker acts with a private copy of the weights, refreshed by update_policy_weights_()
    # after every update, never with weights the optimizer is half-way through writing (torchrl 0.16's default).
    return MultiAsyncCollector(envs, policy, num_threads=settings.threads,
                               weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=True)},
                               **common, **no_added_transforms)


class RunFiles:
    """The run directory: ``config.json``, the CSV logs, ``policy.pt`` and ``state.pt`` (and
    ``best.pt``, written by the evaluator)."""

    def __init__(self, out: Path, state: dict | None, logger=None):
        self.out, self.logger = out, logger
        self.train_log = CSVLog(out / "train.csv", state["train_rows"] if state else None, logger)
        self.eval_log = CSVLog(out / "eval.csv", state["eval_rows"] if state else None, logger)

    def write_config(self, run: Run) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        write_text_atomically(self.out / "config.json", json.dumps(
            {"task": run.task, "algo": run.algo, "seed": run.seed, "command": run.command,
             "overrides": run.overrides, "config": flatten(run.config)}, indent=2))

    def checkpoint(self, run: Run, learner: Learner, counters: dict) -> None:
        """The latest policy, the logs and everything a resumed run needs."""
        learner.policy_file(run, counters).save(self.out / "policy.pt")
        self.train_log.write()
        self.eval_log.write()
        flush_logger(self.logger)
        save_state({"task": run.task, "algo": run.algo, "seed": run.seed, "overrides": run.overrides,
                    **learner.state_dict(), "torch_rng": torch.get_rng_state(), "counters": counters,
                    "train_rows": self.train_log.rows, "eval_rows": self.eval_log.rows}, self.out / "state.pt")


def train(task: str, algo: str, seed: int, out: str | Path, overrides: dict[str, str] | None = None,
          command: str = "", resume: bool = False, progress: bool = True) -> TrainResult:
    """Train the ``task`` policy with ``algo`` ('dqn' or 'ddqn') into ``out``; see the module docstring."""
    from tqdm import tqdm

    out = Path(out)
    run, state = start_or_resume(task, algo, seed, out, overrides, command, resume)
    settings = run.config.run
    torch.set_num_threads(settings.threads)
    torch.manual_seed(seed)
    files = RunFiles(out, state, make_logger(settings.logger, out, f"{task}_{algo}_seed{seed}"))
    files.write_config(run)

    counters = {"frames": 0, "episodes": 0, "updates": 0, "seconds": 0.0}
    if state is not None:
        counters = state["counters"]
    learner = Learner(run, collector_action_spec(run))
    evaluator = Evaluator(run, learner.greedy, files, learner.device)
    if state is not None:
        learner.load_state_dict(state)
        torch.set_rng_state(state["torch_rng"])

    def policy_file() -> PolicyFile:
        return learner.policy_file(run, counters)

    collector = make_collector(run, learner.policy, counters["frames"])
    recent: list[float] = []
    recent_collisions: list[float] = []
    last_eval = {}
    next_eval = (counters["frames"] // settings.eval_interval + 1) * settings.eval_interval
    next_save = (counters["frames"] // settings.checkpoint_interval + 1) * settings.checkpoint_interval
    started = time.perf_counter() - counters["seconds"]
    goal, goal_name = (settings.frames, "frames") if settings.frames else (settings.episodes, "episodes")
    bar = tqdm(total=goal, initial=counters[goal_name], desc=f"{task} {algo} seed {seed}", unit=goal_name[:-1],
               disable=not progress, mininterval=1.0)
    for data in collector:
        # store
        learner.store(data)
        data = data.reshape(-1)
        counters["frames"] += data.numel()
        learner.exploration.step(data.numel())
        done = data.get(("next", "done")).reshape(-1)
        finished = data.get(("next", "episode_reward")).reshape(-1)[done].tolist()
        recent = (recent + finished)[-20:]
        crashed = (data.get(("next", "info", "reason")).reshape(-1)[done] == COLLISION).float().tolist()
        recent_collisions = (recent_collisions + crashed)[-20:]
        counters["episodes"] += len(finished)
        # learn
        losses = []
        if counters["frames"] >= settings.init_random_frames and len(learner.buffer) >= run.config.dqn.batch_size:
            losses = learner.update(settings.updates_per_batch)
            counters["updates"] += len(losses)
            collector.update_policy_weights_()  # the collector's copies act with the new weights
        # log, evaluate, save
        counters["seconds"] = time.perf_counter() - started
        if finished:
            eps = float(learner.exploration.eps)  # NaN for softmax sampling (rays), which has none
            files.train_log.add({"frames": counters["frames"], "episodes": counters["episodes"],
                                 "seconds": round(counters["seconds"], 1), **({} if np.isnan(eps) else {"epsilon": eps}),
                                 "episode_return": float(np.mean(finished)), "mean_return_20": float(np.mean(recent)),
                                 "collision_rate_20": float(np.mean(recent_collisions)),
                                 "loss": float(np.mean(losses)) if losses else float("nan")})
        if counters["frames"] >= next_eval:
            last_eval = evaluator(counters, policy_file)
            next_eval += settings.eval_interval
        if counters["frames"] >= next_save:
            files.checkpoint(run, learner, counters)
            next_save += settings.checkpoint_interval
        bar.update(min(counters[goal_name], goal) - bar.n)
        bar.set_postfix(frames=counters["frames"], eps=f"{float(learner.exploration.eps):.2f}",
                        ret=f"{np.mean(recent):.0f}" if recent else "-", refresh=False)
        if counters[goal_name] >= goal:
            break
    bar.close()
    collector.shutdown()
    if not last_eval or last_eval["frames"] != counters["frames"]:
        last_eval = evaluator(counters, policy_file)
    files.checkpoint(run, learner, counters)
    flush_logger(files.logger, finished=True)
    evaluator.close()
    return TrainResult(out, counters["frames"], counters["episodes"], counters["seconds"], last_eval)
