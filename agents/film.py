"""Filming trained policies that the supervisor does not drive: highway, pixels and rays.

The highway task decides once a second and its controllers act ten times a
second; the film takes a frame after control periods (``fps`` at most the
control rate), each with the decision that is being carried out, the
policy's Q-values, and whether the safety layer overruled it.

The pixel and ray films put what the network reads beside the chase view:
the 128 x 128 grayscale frame, or a sketch of the three beams and the
bearing to the destination.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from agents.highway_eval import HighwayPolicy
from agents.safety import SafetyLayerConfig
from agents.sensor_eval import SensorPolicy
from mjdrive.envs import make_env
from mjdrive.render import CameraView
from mjdrive.roads.town import STRAIGHT_ROUTES
from mjdrive.rollout import Filmer, RolloutConfig, overlay
from mjdrive.scene import CHASE_CAMERA
from mjdrive.tasks import META_ACTIONS, RAY_ACTIONS
from mjdrive.tasks.base import REASONS, RUNNING
from mjdrive.video import VideoWriter
from mjdrive.visualize import image_panel, rays_panel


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
    filmer = Filmer(env.tasks[0].world, config)
    lines = []

    def decided(td, task):
        text = _status(td, task)
        lines.append(text.splitlines()[1])
        return lambda: filmer.frame(text)

    try:
        result = _film(config, env, policy.actor_for(env, safety), filmer.size, decided, progress)
    finally:
        filmer.close()
        env.close()
    return {**result, "lines": lines}


def _film(config: RolloutConfig, env, actor, size: tuple[int, int], decided, progress: bool) -> dict:
    """Run ``actor`` greedily in ``env`` (one world) and film it: after each decision,
    ``decided(td, task)`` gives the function that draws a frame while the decision is carried
    out; a frame is taken after each control period, at most ``config.fps`` a second."""
    task = env.tasks[0]
    total = int(round(config.seconds * config.fps))
    state = {"draw": None, "next_frame": 0.0}
    reason, decisions = RUNNING, 0
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC), \
            VideoWriter(config.out, config.fps, size) as video, \
            tqdm(total=total, desc="rendering", unit="frame", disable=not progress) as bar:

        def take_frame(task) -> None:
            if video.frames_written < total and task.world.time + 1e-9 >= state["next_frame"]:
                video.write(state["draw"]())
                state["next_frame"] += 1.0 / config.fps
                bar.update(1)

        task.on_control_step = take_frame
        try:
            td = env.reset()
            while video.frames_written < total:
                td = actor(td)
                state["draw"] = decided(td, task)
                td = env.step(td)
                decisions += 1
                reason = int(td.get(("next", "info", "reason"))[0])
                if reason != RUNNING:
                    break
                td = td.get("next")
        finally:
            task.on_control_step = None
    return {"video": str(video.path), "frames": video.frames_written, "decisions": decisions,
            "ended": REASONS[reason] if reason != RUNNING else "filmed to the end"}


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


def film_sensor_policy(config: RolloutConfig, policy: SensorPolicy, progress: bool = True) -> dict:
    """Film a pixel or ray policy for ``config.seconds``, the network's input beside the chase
    view. Pixels drive ``config.route`` (a straight route, 3-6) among ``config.traffic`` cars;
    rays start at the town's corner. Returns the video path, frames, decisions and how it ended."""
    if config.scene != "town":
        raise ValueError(f"the {policy.task} policy drives the town: use --scene town")
    if policy.task == "pixels":
        if config.route not in STRAIGHT_ROUTES:
            raise ValueError(f"the pixel policy drives the straight routes {STRAIGHT_ROUTES}, "
                             f"got --route {config.route}")
        steps = int(round(config.seconds / (policy.config.control_period * policy.config.action_repeat))) + 1
        task_config = replace(policy.config, routes=(config.route,), random_start=False, max_steps=steps,
                              traffic=config.traffic, scenery_seed=config.seed)
    else:
        decisions = int(round(config.seconds / policy.config.decision_period)) + 1
        task_config = replace(policy.config, max_decisions=decisions, scenery_seed=config.seed)
    config.validate()
    env = make_env(policy.task, task_config, num_worlds=1, seed=config.seed)
    camera = CameraView(env.tasks[0].world.model, config.width, config.height, CHASE_CAMERA, config.shadows)

    def decided(td, task):
        text, panel = _sensor_status(td, task, config.height)
        return lambda: np.hstack([overlay(camera.render(task.world.data), text), panel])

    try:
        return _film(config, env, policy.actor_for(env), (config.width + config.height, config.height), decided,
                     progress)
    finally:
        camera.close()
        env.close()


def _sensor_status(td, task, side: int) -> tuple[str, np.ndarray]:
    """The overlay lines (time, speed, action, Q-values) and the network-input panel."""
    action = int(td.get("action")[0])
    world = task.world
    head = f"t {world.time:4.1f} s  v {3.6 * world.car.speed(world.data):5.1f} km/h"
    if task.observation_key == "pixels":
        chosen = f"steer {task.steers[action]:+.3f} (bin {action} of {task.num_actions})"
        panel = image_panel(td.get("pixels")[0, 0].numpy(), side)
    else:
        chosen = f"action: {RAY_ACTIONS[action]}"
        observation = td.get("rays_observation")[0].numpy()
        panel = rays_panel(observation[:3], task.rig.config.ray_angles, task.config.ray_range,
                           float(observation[3]), float(observation[4]), side)
    if "action_value" not in td.keys():
        return "\n".join([head, chosen, "random policy"]), panel
    q = td.get("action_value")[0]
    values = f"Q max {float(q.max()):.2f}  min {float(q.min()):.2f}" if len(q) > 5 else \
        "Q: " + "  ".join(f"{v:.2f}" for v in q.tolist())
    return "\n".join([head, chosen, values]), panel
