"""Training a task's policy (braking, driving, highway, multilane, pixels, rays) with DQN or Double DQN.

The loop reads in the order things happen (as CleanRL's ``dqn.py``): collect
a batch with the epsilon-greedy policy, store it, decay epsilon, take some
gradient steps, sync the target network, log, evaluate, save. The parts are
torchrl's, built in :mod:`agents.dqn`; the environment is
:class:`mjdrive.envs.TaskEnv`.

A run directory holds ``config.json`` (command, seed, config), ``train.csv``
and ``eval.csv`` (and TensorBoard events when tensorboard is installed),
``policy.pt`` (the latest policy, small), ``best.pt`` (the policy of the best
evaluation) and ``state.pt`` (everything needed to resume).
"""

from __future__ import annotations

import csv
import io
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torchrl.collectors import Collector
from torchrl.envs import (
    Compose,
    RewardScaling,
    RewardSum,
    TransformedEnv,
)

from agents.checkpoints import PolicyFile, load_state, save_state
from agents.config import ALGORITHMS, evaluation_task_config, train_config
from agents.dqn import (
    make_actor,
    make_buffer,
    make_exploration,
    make_loss,
    make_optimizer,
    make_policy,
    make_target_updater,
)
from agents.evaluate import run_episodes, summarise
from agents.safety import SafetyLayer
from mjdrive.configs import flatten
from mjdrive.envs import make_env
from mjdrive.files import write_text_atomically
from mjdrive.tasks.base import COLLISION, policy_keys

EVAL_SEED_OFFSET = 1_000_003  # evaluation episodes never share seeds with training ones


@dataclass
class TrainResult:
    out: Path
    frames: int
    episodes: int
    seconds: float
    last_eval: dict


class _Log:
    """Rows of scalars kept in memory, written out as CSV (atomically) with each checkpoint, so
    the file always matches the state a resumed run starts from."""

    def __init__(self, path: Path, rows: list[dict] | None = None):
        self.path, self.rows = path, rows or []
        self.tb = _tensorboard(path.parent)

    def add(self, row: dict) -> None:
        self.rows.append(row)
        if self.tb is not None:
            for k, v in row.items():
                if k != "frames":
                    self.tb.add_scalar(f"{self.path.stem}/{k}", v, row["frames"])

    def write(self) -> None:
        if not self.rows:
            return
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=list(self.rows[0]))
        writer.writeheader()
        writer.writerows(self.rows)
        write_text_atomically(self.path, text.getvalue())


def _tensorboard(folder: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(str(folder / "tensorboard"))


def train(task: str, algo: str, seed: int, out: str | Path, overrides: dict[str, str] | None = None,
          command: str = "", resume: bool = False, progress: bool = True) -> TrainResult:
    """Train the ``task`` policy with ``algo`` ('dqn' or 'ddqn') into ``out``; see the module docstring."""
    from tqdm import tqdm

    if algo not in ALGORITHMS:
        raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
    out = Path(out)
    state = load_state(out / "state.pt") if resume else None
    if state is not None:
        # A resumed run keeps its config; only how long it runs (run.*) may change.
        changed = {k: v for k, v in (overrides or {}).items()
                   if not k.startswith("run.") and state["overrides"].get(k) != v}
        if changed:
            raise ValueError(f"{out} was trained with {state['overrides']}; a resumed run may change "
                             f"only run.* settings, not {changed}")
        overrides = {**state["overrides"], **{k: v for k, v in (overrides or {}).items() if k.startswith("run.")}}
        if (state["task"], state["algo"], state["seed"]) != (task, algo, seed):
            raise ValueError(f"{out} holds a {state['task']} {state['algo']} run with seed {state['seed']}; "
                             f"resume it with those, not {task} {algo} {seed}")
    elif (out / "state.pt").exists():
        raise FileExistsError(f"{out} already holds a run: pass --resume to continue it, or choose another --out")
    config = train_config(task, overrides)
    dqn, run = config.dqn, config.run
    torch.set_num_threads(run.threads)
    torch.manual_seed(seed)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomically(out / "config.json", json.dumps(
        {"task": task, "algo": algo, "seed": seed, "command": command, "overrides": overrides or {},
         "config": flatten(config)}, indent=2))

    frames_done = state["counters"]["frames"] if state else 0
    # RewardSum before the scaling: the logged episode return is in the task's own units.
    env = TransformedEnv(make_env(task, config.task, run.num_worlds, seed + frames_done),
                         Compose(RewardSum(), RewardScaling(loc=0.0, scale=dqn.reward_scale)))
    eval_env = make_env(task, evaluation_task_config(task, config.task), min(run.eval_episodes, run.num_worlds),
                        seed + EVAL_SEED_OFFSET)
    first_task = env.base_env.tasks[0]
    keys = policy_keys(first_task)
    specs = [first_task.observation_specs[k] for k in keys]
    vector = specs[-1]  # the vector input: the whole observation, or the pixel task's speed
    actor = make_actor(specs, keys, env.action_spec, dqn)
    actor.eval()  # acting uses batch normalisation's running statistics; only updates train
    exploration = make_exploration(env.action_spec, dqn)
    policy = make_policy(actor, exploration)
    safety = getattr(config, "safety", None)
    eval_actor = actor
    if safety is not None and safety.enabled:  # seed 004: the rule acts in training and evaluation alike
        policy, eval_actor = SafetyLayer(policy, safety), SafetyLayer(actor, safety)
    loss = make_loss(actor, env.action_spec, dqn, algo)
    target = make_target_updater(loss, dqn)
    optimizer = make_optimizer(loss, dqn)
    buffer = make_buffer(dqn)
    counters = {"frames": 0, "episodes": 0, "updates": 0, "seconds": 0.0}
    train_log, eval_log = _Log(out / "train.csv"), _Log(out / "eval.csv")
    if state is not None:
        loss.load_state_dict(state["loss"])
        optimizer.load_state_dict(state["optimizer"])
        exploration.load_state_dict(state["exploration"])
        buffer.load_state_dict(state["buffer"])
        torch.set_rng_state(state["torch_rng"])
        counters = state["counters"]
        train_log.rows, eval_log.rows = state["train_rows"], state["eval_rows"]

    def policy_file() -> PolicyFile:
        return PolicyFile(task=task, algo=algo, observation_key=keys[0],
                          observation_names=list(vector.names), low=list(vector.low), high=list(vector.high),
                          num_actions=int(env.action_spec.n), hidden=list(dqn.hidden),
                          state_dict={k: v.clone() for k, v in actor.module[0].module.state_dict().items()},
                          config=flatten(config), command=command, seed=seed,
                          frames=counters["frames"], episodes=counters["episodes"], network=dqn.network,
                          input_keys=list(keys), image_shape=list(specs[0].shape) if len(specs) > 1 else [])

    def save() -> None:
        policy_file().save(out / "policy.pt")
        train_log.write()
        eval_log.write()
        save_state({"task": task, "algo": algo, "seed": seed, "overrides": overrides or {},
                    "loss": loss.state_dict(), "optimizer": optimizer.state_dict(),
                    "exploration": exploration.state_dict(), "buffer": buffer.state_dict(),
                    "torch_rng": torch.get_rng_state(), "counters": counters,
                    "train_rows": train_log.rows, "eval_rows": eval_log.rows}, out / "state.pt")

    best = (-1.0, -np.inf)
    if eval_log.rows:
        best = max((r["success"], r["mean_return"]) for r in eval_log.rows)

    def evaluate() -> dict:
        nonlocal best
        eval_env.set_seed(seed + EVAL_SEED_OFFSET)  # the same episodes at every evaluation, so they compare
        summary = summarise(task, run_episodes(eval_env, eval_actor, run.eval_episodes))
        row = {"frames": counters["frames"], "episodes": counters["episodes"], "success": summary.success,
               "collisions": summary.collisions, "mean_return": summary.mean_return,
               "mean_abs_d": summary.mean_abs_d, "median_final_gap": summary.median_final_gap,
               "mean_duration": summary.mean_duration}
        eval_log.add(row)
        if (summary.success, summary.mean_return) > best:
            best = (summary.success, summary.mean_return)
            policy_file().save(out / "best.pt")
        return row

    collector = Collector(env, policy, frames_per_batch=run.frames_per_batch, total_frames=-1,
                          init_random_frames=max(0, run.init_random_frames - counters["frames"]))
    recent: list[float] = []
    recent_collisions: list[float] = []
    last_eval, next_eval = {}, (counters["frames"] // run.eval_interval + 1) * run.eval_interval
    next_save = (counters["frames"] // run.checkpoint_interval + 1) * run.checkpoint_interval
    started = time.perf_counter() - counters["seconds"]
    goal, goal_name = (run.frames, "frames") if run.frames else (run.episodes, "episodes")
    bar = tqdm(total=goal, initial=counters[goal_name], desc=f"{task} {algo} seed {seed}", unit=goal_name[:-1],
               disable=not progress, mininterval=1.0)
    for data in collector:
        # store
        data = data.reshape(-1)
        buffer.extend(data.exclude("info", ("next", "info"), "episode_reward", ("next", "episode_reward"),
                                   "safety_intervened"))
        counters["frames"] += data.numel()
        exploration.step(data.numel())
        done = data.get(("next", "done")).reshape(-1)
        finished = data.get(("next", "episode_reward")).reshape(-1)[done].tolist()
        recent = (recent + finished)[-20:]
        crashed = (data.get(("next", "info", "reason")).reshape(-1)[done] == COLLISION).float().tolist()
        recent_collisions = (recent_collisions + crashed)[-20:]
        counters["episodes"] += len(finished)
        # learn
        losses = []
        if counters["frames"] >= run.init_random_frames and len(buffer) >= dqn.batch_size:
            actor.train()
            for _ in range(run.updates_per_batch):
                loss_value = loss(buffer.sample())["loss"]
                optimizer.zero_grad()
                loss_value.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), dqn.max_grad_norm)
                optimizer.step()
                target.step()
                counters["updates"] += 1
                losses.append(float(loss_value.detach()))
            actor.eval()
        # log, evaluate, save
        counters["seconds"] = time.perf_counter() - started
        if finished:
            train_log.add({"frames": counters["frames"], "episodes": counters["episodes"],
                           "seconds": round(counters["seconds"], 1), "epsilon": float(exploration.eps),
                           "episode_return": float(np.mean(finished)), "mean_return_20": float(np.mean(recent)),
                           "collision_rate_20": float(np.mean(recent_collisions)),
                           "loss": float(np.mean(losses)) if losses else float("nan")})
        if counters["frames"] >= next_eval:
            last_eval = evaluate()
            next_eval += run.eval_interval
        if counters["frames"] >= next_save:
            save()
            next_save += run.checkpoint_interval
        bar.update(min(counters[goal_name], goal) - bar.n)
        bar.set_postfix(frames=counters["frames"], eps=f"{float(exploration.eps):.2f}",
                        ret=f"{np.mean(recent):.0f}" if recent else "-", refresh=False)
        if counters[goal_name] >= goal:
            break
    bar.close()
    collector.shutdown()
    if not last_eval or last_eval["frames"] != counters["frames"]:
        last_eval = evaluate()
    save()
    env.close()
    eval_env.close()
    return TrainResult(out, counters["frames"], counters["episodes"], counters["seconds"], last_eval)
