"""Filming a trained highway policy: the chase view with the chosen meta-action drawn on it.

The task decides once a second and its controllers act ten times a second;
the film takes a frame after control periods (``fps`` at most the control rate),
each with the decision that is being carried out, the policy's Q-values, and
whether the safety layer overruled it.
"""

from __future__ import annotations

from dataclasses import replace

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from agents.highway_eval import HighwayPolicy
from agents.safety import SafetyLayerConfig
from mjdrive.envs import make_env
from mjdrive.rollout import Filmer, RolloutConfig
from mjdrive.tasks import META_ACTIONS
from mjdrive.tasks.base import REASONS, RUNNING
from mjdrive.video import VideoWriter


def film_highway(config: RolloutConfig, policy: HighwayPolicy, safety: SafetyLayerConfig | None = None,
                 progress: bool = True) -> dict:
    """Film ``policy`` for ``config.seconds`` (traffic count ``config.traffic`` on seed 002's
    highway). Returns the video path, frames, decisions, how it ended and the overlay lines."""
    if config.scene != "highway":
        raise ValueError("the highway policies drive the highway: use --scene highway")
    # The task's own time limit lies past the filmed seconds, so the film ends the run, not a truncation.
    task_config = replace(policy.config, seconds=config.seconds + 1.0, scenery_seed=config.seed)
    if policy.task == "highway":
        task_config = replace(task_config, vehicles=(config.traffic,))
    rate = 1.0 / task_config.control_period
    config = replace(config, fps=min(config.fps, rate))
    config.validate()
    env = make_env(policy.task, task_config, num_worlds=1, seed=config.seed)
    task = env.tasks[0]
    filmer = Filmer(task.world, config)
    actor = policy.actor_for(env, safety)
    total = int(round(config.seconds * config.fps))
    state = {"text": "", "next_frame": 0.0}
    lines, reason, decisions = [], RUNNING, 0
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC), \
            VideoWriter(config.out, config.fps, filmer.size) as video, \
            tqdm(total=total, desc="rendering", unit="frame", disable=not progress) as bar:

        def take_frame(task) -> None:
            if video.frames_written < total and task.world.time + 1e-9 >= state["next_frame"]:
                video.write(filmer.frame(state["text"]))
                state["next_frame"] += 1.0 / config.fps
                bar.update(1)

        task.on_control_step = take_frame
        td = env.reset()
        while video.frames_written < total:
            td = actor(td)
            state["text"] = _status(td, task)
            lines.append(state["text"].splitlines()[1])
            td = env.step(td)
            decisions += 1
            reason = int(td.get(("next", "info", "reason"))[0])
            if reason != RUNNING:
                break
            td = td.get("next")
    task.on_control_step = None
    filmer.close()
    env.close()
    return {"video": str(video.path), "frames": video.frames_written, "decisions": decisions,
            "ended": REASONS[reason] if reason != RUNNING else "filmed to the end", "lines": lines}


def _status(td, task) -> str:
    """Three overlay lines: time, speed and lane; the meta-action; the Q-values."""
    action = int(td.get("action")[0])
    overruled = "safety_intervened" in td.keys() and bool(td.get("safety_intervened")[0])
    world, ego = task.world, task.ego
    head = (f"t {world.time:4.1f} s  v {3.6 * float(ego.speed[0]):5.1f} km/h  "
            f"target {3.6 * task.driver.target_speed:3.0f} km/h  lane {int(ego.lane[0])}")
    chosen = f"action: {META_ACTIONS[action]}" + ("  (safety layer: slower)" if overruled else "")
    if "action_value" not in td.keys():
        return "\n".join([head, chosen, "random policy"])
    q = td.get("action_value")[0].tolist()
    values = "Q: " + "  ".join(f"{name.split()[-1]} {v:.2f}" for name, v in zip(META_ACTIONS, q))
    return "\n".join([head, chosen, values])
