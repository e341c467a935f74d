"""Task speed: env steps per second of the sensor tasks, and the limits that bound them.

One core (the process is pinned to one CPU where the OS allows it), uniform-random
actions from a fixed seed, resetting on done (resets are counted in the time).
For each task, in the same run and on the same world:

  steps/s      whole decisions: controls, physics, traffic, judging, observing
  render /s    the task's camera alone at the task's size, rendered over and over
               without stepping (the pixel task's grayscale frame, the braking
               task's depth + segmentation pair; the ray task has no camera)
  physics /s   MuJoCo alone: the world stepped with fixed controls for the
               decision's number of physics steps

and what fraction of a step each takes (rate of steps / rate of the part; "rest"
is what is left: traffic, road queries, rewards, perception). Render and physics
together bound a step from above: the "bound" column is the steps/s they alone
would allow, and "of bound" how much of it the task reaches.

Target (the pixel task, seed 003's camera lane keeping among town traffic):
at least 350 env steps/s on one core, render included. The ray and braking
tasks are rows for context. Rerun with:

    python scripts/bench_tasks.py [--steps 1000] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from mjdrive.tasks import make_task
from mjdrive.vehicle import Controls

TASKS = ("pixels", "rays", "braking")
TARGET_TASK, TARGET_RATE = "pixels", 350.0  # env steps/s
WARM_UP = 20  # decisions (or frames) before each timing
PHYSICS_BLOCK = 100  # decisions of fixed controls between resets of the physics-only run


def pin_to_one_core() -> str:
    """Keep this process (and any renderer threads it starts later) on one CPU."""
    if not hasattr(os, "sched_setaffinity"):
        return "not pinned (no sched_setaffinity here)"
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    return f"pinned to CPU {core}"


def step_rate(task, steps: int, seed: int) -> float:
    """Env steps per second with uniform-random actions, resets on done counted in."""
    rng = np.random.default_rng(seed)
    task.reset(seed)

    def run(count: int) -> None:
        for _ in range(count):
            result = task.step(int(rng.integers(task.num_actions)))
            if result.terminated or result.truncated:
                task.reset(int(rng.integers(2**31)))

    run(WARM_UP)
    start = time.perf_counter()
    run(steps)
    return steps / (time.perf_counter() - start)


def camera_render(task):
    """The call that renders the task's camera alone, or None for a task without one."""
    if task.name == "pixels":
        return task.rig.render_gray
    if task.name == "braking" and task.rig is not None:
        return task.rig.render
    return None


def render_rate(task, frames: int, seed: int) -> float | None:
    """Frames per second of the task's camera on the reset world, nothing stepped."""
    render = camera_render(task)
    if render is None:
        return None
    task.reset(seed)
    for _ in range(WARM_UP):
        render()
    start = time.perf_counter()
    for _ in range(frames):
        render()
    return frames / (time.perf_counter() - start)


def physics_rate(task, decisions: int, seed: int) -> float:
    """Decisions per second of MuJoCo alone: fixed controls, the decision's physics steps.

    The world is reset (untimed) every ``PHYSICS_BLOCK`` decisions so the car stays in the scene.
    """
    world = task.world
    nstep = world.n_substeps * task.controls_per_decision
    controls = Controls(throttle=0.3, steer=0.0)
    elapsed, done = 0.0, 0
    while done < decisions:
        task.reset(seed)
        block = min(PHYSICS_BLOCK, decisions - done)
        start = time.perf_counter()
        for _ in range(block):
            world.car.apply(world.data, controls)
            mujoco.mj_step(world.model, world.data, nstep=nstep)
        elapsed += time.perf_counter() - start
        done += block
    return decisions / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000, help="decisions (and frames) timed per case")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    pinning = pin_to_one_core()
    print(f"{args.steps} decisions per case, seed {args.seed}, {pinning}, "
          f"LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', 'unset')}")
    print(f"{'task':>8s} {'periods':>8s} {'steps/s':>8s} {'render /s':>10s} {'physics /s':>11s} "
          f"{'render':>7s} {'physics':>8s} {'rest':>6s} {'bound /s':>9s} {'of bound':>9s}")
    rates = {}
    for name in TASKS:
        task = make_task(name)
        steps = step_rate(task, args.steps, args.seed)
        render = render_rate(task, args.steps, args.seed)
        physics = physics_rate(task, args.steps, args.seed)
        task.close()
        rates[name] = steps
        bound = 1.0 / (1.0 / physics + (0.0 if render is None else 1.0 / render))
        render_share = 0.0 if render is None else steps / render
        physics_share = steps / physics
        render_text = "-" if render is None else f"{render:.0f}"
        print(f"{name:>8s} {task.controls_per_decision:8d} {steps:8.0f} {render_text:>10s} {physics:11.0f} "
              f"{render_share:7.0%} {physics_share:8.0%} {1 - render_share - physics_share:6.0%} "
              f"{bound:9.0f} {steps / bound:9.2f}")
    achieved = rates[TARGET_TASK]
    verdict = "met" if achieved >= TARGET_RATE else "NOT met"
    print(f"target: the {TARGET_TASK} task >= {TARGET_RATE:.0f} env steps/s on one core (render included): "
          f"{achieved:.0f} steps/s, {achieved / TARGET_RATE:.2f} x target -> {verdict}")
    print(f"rerun: python scripts/bench_tasks.py --steps {args.steps} --seed {args.seed}")


if __name__ == "__main__":
    main()
