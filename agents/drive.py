"""The trained supervisor at the wheel: its task, its actor, and a filmed rollout.

The supervisor drives the town's routes among traffic. Its task is the
driving task with the camera on (the braking observation, d_obs from
perception) and all six Table I actions; no rule brakes for it.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from agents.policies import load_actor, task_config_of
from agents.supervisor import ACTORS, SafetyConfig, Supervisor
from mjdrive.envs import make_env
from mjdrive.rollout import Filmer, RolloutConfig
from mjdrive.tasks import TABLE_I, DrivingConfig
from mjdrive.tasks.base import REASONS, RUNNING
from mjdrive.video import VideoWriter

POLICY_DIR = Path(__file__).resolve().parents[1] / "policies"
BRAKING_POLICY = POLICY_DIR / "braking_ddqn_seed0.pt"
DRIVING_POLICY = POLICY_DIR / "driving_ddqn_seed0.pt"


def supervisor_task_config(trained: DrivingConfig, traffic: int = 20, pedestrians: int = 30,
                           max_seconds: float = 240.0) -> DrivingConfig:
    """The town task the supervisor is evaluated on: the driving policy's training task (its
    observation and action settings), each route from its start, traffic on, the camera on, all six
    Table I actions, and no rule braking."""
    return replace(trained, random_start=False, traffic=traffic, pedestrians=pedestrians,
                   brake_for_traffic=False, obstacle_sensing=True, all_actions=True, max_seconds=max_seconds)


def load_supervisor(braking: str | Path = BRAKING_POLICY, driving: str | Path = DRIVING_POLICY,
                    safety: SafetyConfig | None = None) -> Supervisor:
    """The supervisor over two policy files; ``supervisor.driving_task`` is the driving policy's
    training task config."""
    braking_actor, _ = load_actor(braking, "braking")
    driving_actor, driving_file = load_actor(driving, "driving")
    return Supervisor(braking_actor, driving_actor, safety, driving_task=task_config_of(driving_file))


def film_supervisor(config: RolloutConfig, supervisor: Supervisor, progress: bool = True) -> dict:
    """Film the supervisor driving ``config.route`` of the town, with Q-values and which
    policy acted drawn on each frame. Returns what happened: video path, frames, steps,
    how it ended, and each frame's first overlay line."""
    config.validate()
    if config.scene != "town":
        raise ValueError("the supervisor drives the town's routes: use --scene town")
    # The task's own time limit lies past the filmed seconds, so the film ends the run, not a truncation.
    task_config = supervisor_task_config(supervisor.driving_task, config.traffic, config.pedestrians,
                                         config.seconds + 1.0)
    task_config = replace(task_config, scenery_seed=config.seed)
    env = make_env("driving", task_config, num_worlds=1, seed=config.seed)
    env.use_routes([config.route])
    world = env.tasks[0].world
    filmer = Filmer(world, config)
    total = int(round(config.seconds * config.fps))
    reason, steps, lines = RUNNING, 0, []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC), \
            VideoWriter(config.out, config.fps, filmer.size) as video, \
            tqdm(total=total, desc="rendering", unit="frame", disable=not progress) as bar:
        td = env.reset()
        next_frame = 0.0
        while video.frames_written < total:
            td = supervisor(td)
            if world.time + 1e-9 >= next_frame:
                status = _status(td, world)
                lines.append(status.splitlines()[0])
                video.write(filmer.frame(status))
                next_frame += 1.0 / config.fps
                bar.update(1)
            td = env.step(td)
            steps += 1
            reason = int(td.get(("next", "info", "reason"))[0])
            if reason != RUNNING:
                break
            td = td.get("next")
    filmer.close()
    env.close()
    return {"video": str(video.path), "frames": video.frames_written, "steps": steps,
            "ended": REASONS[reason] if reason != RUNNING else "filmed to the end", "lines": lines}


def _status(td, world) -> str:
    """Three overlay lines: time and speed; d_obs and the braking Q-values; the driving Q-values."""
    brake_q = td.get("braking_action_value")[0].tolist()
    drive_q = td.get("driving_action_value")[0].tolist()
    d_obs = float(td.get("braking_observation")[0, 0])
    action = int(td.get("action")[0])
    acting = ACTORS[int(td.get("acting")[0])]
    speed = world.car.speed(world.data)
    red_light = world.traffic is not None and abs(world.traffic.ego_stop_line() - d_obs) < 0.05
    return "\n".join([
        f"t {world.time:5.1f} s  v {3.6 * speed:4.1f} km/h  {acting}: {TABLE_I[action][0]}",
        (f"d_obs {d_obs:4.1f} m{' (red light)' if red_light else ''}  "
         f"braking Q: brake {brake_q[0]:.2f} drive {brake_q[1]:.2f}"),
        "driving Q: " + " ".join(f"{q:.2f}" for q in drive_q),
    ])
