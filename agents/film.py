"""Filming any trained policy: one loop for every task.

:func:`film` runs a policy greedily in one world of its task and takes a frame
after control periods (through the task's ``on_control_step`` hook), at most
``fps`` a second: the chase view (with ``--sensors``, the sensor tiles beside
it), the task's overlay lines (time, speed, the decision being carried out,
the Q-values) and, for the pixel and ray policies, what the network reads
beside it (the grayscale frame, or a sketch of the beams and the bearing).

Each task says, in its record (:mod:`agents.registry`), how its config is set
for a film (``film_task``) and what its overlay shows (``film_overlay``);
the helpers for the seed tasks are here.
"""

from __future__ import annotations

import math
from contextlib import ExitStack
from dataclasses import replace

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from agents.learner.policies import Policy
from agents.rules.ray_shield import SHIELDED_KEY
from agents.rules.supervisor import ACTORS
from mjdrive.envs import make_env
from mjdrive.roads.town import STRAIGHT_ROUTES
from mjdrive.rollout import Filmer, RolloutConfig
from mjdrive.tasks import META_ACTIONS, RAY_ACTIONS, TABLE_I
from mjdrive.tasks.base import REASONS, RUNNING
from mjdrive.tasks.pixels import COMMAND_KEY, COMMANDS, IMAGE_INPUTS
from mjdrive.tasks.rays import MEMORY_SECTORS, memory_names
from mjdrive.tasks.rays import OBSERVATION_KEY as RAYS_OBSERVATION_KEY
from mjdrive.tasks.scan_memory import sector_centres
from mjdrive.video import VideoWriter
from mjdrive.visualize import camera_input_panel, rays_panel


def film(record, config: RolloutConfig, policy: Policy, progress: bool = True) -> dict:
    """Film ``policy`` in its task for ``config.seconds``. Returns the video path, frames, decisions,
    how it ended and each frame's overlay text (``overlays``)."""
    config.validate()
    if config.scene != record.film_scene:
        raise ValueError(f"the {record.name} policy drives the {record.film_scene}: use --scene {record.film_scene}")
    task_config, config = record.film_task(policy.config, config)
    env = make_env(policy.task, task_config, num_worlds=1, seed=config.seed)
    if record.routes:
        env.use_routes([config.route])
    total = int(round(config.seconds * config.fps))
    state = {"td": None, "next_frame": 0.0, "filmer": None, "video": None, "bar": None}
    overlays: list[str] = []
    reason, decisions = RUNNING, 0

    with ExitStack() as stack, torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        stack.callback(env.close)

        def take_frame(task) -> None:
            if frames_written() >= total or task.world.time + 1e-9 < state["next_frame"]:
                return
            if state["filmer"] is None:  # the first frame: the world is at hand
                state["filmer"] = Filmer(task.world, config)
                stack.callback(state["filmer"].close)
            text, panel = record.film_overlay(state["td"], task, config.height)
            frame = state["filmer"].frame(text)
            if panel is not None:
                frame = np.hstack([frame, panel])
            if state["video"] is None:  # the frame's size is known now
                state["video"] = stack.enter_context(VideoWriter(config.out, config.fps, frame.shape[1::-1]))
                state["bar"] = stack.enter_context(tqdm(total=total, desc="rendering", unit="frame",
                                                        disable=not progress))
            state["video"].write(frame)
            overlays.append(text)
            state["next_frame"] += 1.0 / config.fps
            state["bar"].update(1)

        def frames_written() -> int:
            return 0 if state["video"] is None else state["video"].frames_written

        env.set_control_step_hook(take_frame)
        actor = policy.actor_for(env)
        td = env.reset()
        while frames_written() < total:
            td = actor(td)
            state["td"] = td
            td = env.step(td)
            decisions += 1
            reason = int(td.get(("next", "info", "reason"))[0])
            if reason != RUNNING:
                break
            td = td.get("next")
        video = state["video"]
    return {"video": str(video.path) if video else config.out, "frames": frames_written(),
            "decisions": decisions, "ended": REASONS[reason] if reason != RUNNING else "filmed to the end",
            "overlays": overlays}


# --- film_task: a task's config for a film of config.seconds ----------------------------------

def as_configured(task_config, config: RolloutConfig):
    """A task filmed as configured, on the film's scenery seed."""
    if hasattr(task_config, "scenery_seed"):
        task_config = replace(task_config, scenery_seed=config.seed)
    return task_config, config


def town_film_task(task_config, config: RolloutConfig):
    """A town-route task on ``config.route`` from its start among the film's traffic, its time limit
    past the film's end."""
    return replace(task_config, random_start=False, traffic=config.traffic, pedestrians=config.pedestrians,
                   max_seconds=config.seconds + 1.0, scenery_seed=config.seed), config


def highway_film_task(task_config, config: RolloutConfig):
    """A highway task for ``config.seconds`` (the highway's traffic count ``config.traffic``), filmed
    at most at its control rate."""
    task_config = replace(task_config, seconds=config.seconds + 1.0, scenery_seed=config.seed)
    if hasattr(task_config, "vehicles"):
        task_config = replace(task_config, vehicles=(config.traffic,))
    return task_config, replace(config, fps=min(config.fps, 1.0 / task_config.control_period))


def pixels_film_task(task_config, config: RolloutConfig):
    """The pixel policy on ``config.route`` from its start, among ``config.traffic`` cars: a straight
    route, or any town route for a policy told the junction command (``task.command``)."""
    if not task_config.command and config.route not in STRAIGHT_ROUTES:
        raise ValueError(f"the pixel policy drives the straight routes {STRAIGHT_ROUTES} (any town route with the "
                         f"junction command, task.command), got --route {config.route}")
    # The task's own limit lies past the film's end, so the film ends the run, not a truncation.
    steps = math.ceil(config.seconds / (task_config.control_period * task_config.action_repeat)) + 2
    return replace(task_config, routes=(config.route,), random_start=False, max_steps=steps,
                   traffic=config.traffic, scenery_seed=config.seed), config


def rays_film_task(task_config, config: RolloutConfig):
    """The ray policy from the town's corner, for ``config.seconds``."""
    decisions = math.ceil(config.seconds / task_config.decision_period) + 2
    return replace(task_config, max_decisions=decisions, scenery_seed=config.seed), config


# --- film_overlay: (text lines, side panel or None) from the decision's td and the task now ----

def generic_overlay(td, task, side: int):
    """Time and speed; the action; its Q-values (or 'random policy')."""
    action = int(td.get("action")[0])
    return "\n".join([_head(task), f"action {action} of {task.num_actions}", _q_values(td)]), None


def supervisor_overlay(td, task, side: int):
    """Time, speed and who acted; d_obs and the braking Q-values; the driving Q-values."""
    world = task.world
    brake_q = td.get("braking_action_value")[0].tolist()
    drive_q = td.get("driving_action_value")[0].tolist()
    d_obs = float(td.get("braking_observation")[0, 0])
    action = int(td.get("action")[0])
    acting = ACTORS[int(td.get("acting")[0])]
    red_light = world.traffic is not None and abs(world.traffic.ego_stop_line() - d_obs) < 0.05
    return "\n".join([
        f"{_head(task)}  {acting}: {TABLE_I[action][0]}",
        (f"d_obs {d_obs:4.1f} m{' (red light)' if red_light else ''}  "
         f"braking Q: brake {brake_q[0]:.2f} drive {brake_q[1]:.2f}"),
        "driving Q: " + " ".join(f"{q:.2f}" for q in drive_q),
    ]), None


def meta_action_overlay(td, task, side: int):
    """Time, speed, target speed and lane; the meta-action (and whether seed 004's layer overruled
    it); the Q-values."""
    action = int(td.get("action")[0])
    overruled = "avoidance_intervened" in td.keys() and bool(td.get("avoidance_intervened")[0])
    head = f"{_head(task)}  target {3.6 * task.driver.target_speed:3.0f} km/h  lane {int(task.ego.lane[0])}"
    chosen = f"action: {META_ACTIONS[action]}" + ("  (carried out by the avoidance layer, overruling the policy)" if overruled else "")
    if "action_value" not in td.keys():
        return "\n".join([head, chosen, "random policy"]), None
    q = td.get("action_value")[0].tolist()
    values = "Q: " + "  ".join(f"{name.split()[-1]} {v:.2f}" for name, v in zip(META_ACTIONS, q))
    return "\n".join([head, chosen, values]), None


def pixels_overlay(td, task, side: int):
    """The steering bin and the Q-values, beside the network's camera input (its newest frame)."""
    action = int(td.get("action")[0])
    chosen = f"steer {task.steers[action]:+.3f} (bin {action} of {task.num_actions})"
    panel = camera_input_panel(td.get("pixels")[0].numpy(), IMAGE_INPUTS[task.config.image], side)
    if task.config.command:
        chosen += f"\ncommand: {COMMANDS[int(td.get(COMMAND_KEY)[0].argmax())].replace('_', ' ')}"
    return "\n".join([_head(task), chosen, _q_values(td)]), panel


def rays_overlay(td, task, side: int):
    """The heading change and the Q-values, beside a sketch of the beams, the remembered hits
    (with ``task.scan_memory``) and the bearing."""
    action = int(td.get("action")[0])
    names = task.observation_specs[RAYS_OBSERVATION_KEY].names
    values = dict(zip(names, td.get(RAYS_OBSERVATION_KEY)[0].numpy().tolist(), strict=True))
    beams = len(task.rig.config.ray_angles)
    route = task.config.guidance == "route"  # "both" draws the goal's pair
    memory = None
    if task.config.scan_memory:
        ring = np.array([values[name] for name in memory_names()])
        memory = (ring, sector_centres(MEMORY_SECTORS), task.world.ego_front)
    panel = rays_panel(np.array([values[n] for n in names[:beams]]), task.rig.config.ray_angles, task.config.ray_range,
                       values["route_bearing" if route else "bearing"], values["route_distance" if route else "distance"],
                       side, "route" if route else "goal", memory=memory)
    shielded = " (shield)" if bool(td.get(SHIELDED_KEY, torch.zeros(1, dtype=torch.bool))[0]) else ""
    return "\n".join([_head(task), f"action: {RAY_ACTIONS[action]}{shielded}", _q_values(td)]), panel


def _head(task) -> str:
    world = task.world
    return f"t {world.time:5.1f} s  v {3.6 * world.car.speed(world.data):5.1f} km/h"


def _q_values(td) -> str:
    if "action_value" not in td.keys():
        return "random policy"
    q = td.get("action_value")[0]
    if len(q) > 5:
        return f"Q max {float(q.max()):.2f}  min {float(q.min()):.2f}"
    return "Q: " + "  ".join(f"{v:.2f}" for v in q.tolist())
