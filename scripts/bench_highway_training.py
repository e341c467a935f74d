"""Seed 002's training cost: 20000 decisions, mjdrive against highway-env, in the same run.

A DQN training step is one decision of the environment plus one gradient step
of the learner. Both sides take turns here on the same machine:

- mjdrive: ``HighwayTask`` (the physical car, 10 Hz control, IDM + MOBIL traffic,
  the kinematics table), uniform-random meta-actions;
- highway-env (``pip install -c constraints.txt -e '.[bench]'``): ``highway-v0``
  with seed 002's Table 2 (3 lanes, 40 s, policy frequency 1 Hz, simulation
  frequency 15 Hz), uniform-random meta-actions;

at 20, 40, 60 and 80 vehicles, timed with ``time.process_time()``. The learner's
step (torchrl ``DQNLoss``, Double DQN, the [256, 256] MLP, batch 32, Adam) is
timed once and added to both, which gives the estimated time of 20000 training
steps on each side and their ratio. The issue asks for at most a third of
highway-env's (its SB3 run took about 1000 s here). Rerun with:

    python scripts/bench_highway_training.py [--decisions 60] [--counts 20 40 60 80]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

import mjdrive  # noqa: E402,F401  (first: sets MUJOCO_GL)
from mjdrive.tasks import HighwayTask, HighwayTaskConfig  # noqa: E402

STEPS = 20_000  # seed 002 Table 3's timesteps


def mjdrive_rate(count: int, decisions: int, rng) -> float:
    """Decisions per CPU second of mjdrive's highway task with ``count`` vehicles."""
    task = HighwayTask(HighwayTaskConfig(vehicles=(count,)))
    task.reset(0)
    spent, done = 0.0, 0
    while done < decisions:
        start = time.process_time()
        result = task.step(int(rng.integers(5)))
        if result.terminated or result.truncated:
            task.reset(done)
        spent += time.process_time() - start
        done += 1
    return done / spent


def highway_env_rate(count: int, decisions: int, rng) -> float:
    import gymnasium as gym
    import highway_env  # noqa: F401

    env = gym.make("highway-v0", config={"lanes_count": 3, "vehicles_count": count, "duration": 40,
                                         "policy_frequency": 1, "simulation_frequency": 15})
    env.reset(seed=0)
    spent, done = 0.0, 0
    while done < decisions:
        start = time.process_time()
        _, _, terminated, truncated, _ = env.step(int(rng.integers(5)))
        if terminated or truncated:
            env.reset(seed=done)
        spent += time.process_time() - start
        done += 1
    env.close()
    return done / spent


def learner_step_seconds(updates: int = 300) -> float:
    """CPU seconds of one Double DQN gradient step on a batch of 32 highway transitions."""
    from tensordict import TensorDict
    from torchrl.data import Categorical

    from agents.learner.dqn import make_actor, make_loss, make_optimizer
    from agents.registry import train_config
    from mjdrive.tasks.highway import OBSERVATION_KEY

    config = train_config("highway")
    spec = HighwayTask.policy_specs(config.task)[OBSERVATION_KEY]  # known without building a world
    action_spec = Categorical(5)
    actor = make_actor([spec], (OBSERVATION_KEY,), action_spec, config.dqn)
    loss = make_loss(actor, action_spec, config.dqn, "ddqn")
    optimizer = make_optimizer(loss, config.dqn)
    b = 32
    batch = TensorDict({
        OBSERVATION_KEY: torch.randn(b, spec.size), "action": torch.randint(0, 5, (b,)),
        ("next", OBSERVATION_KEY): torch.randn(b, spec.size), ("next", "reward"): torch.rand(b, 1),
        ("next", "done"): torch.zeros(b, 1, dtype=torch.bool), ("next", "terminated"): torch.zeros(b, 1, dtype=torch.bool),
    }, [b])
    start = time.process_time()
    for _ in range(updates):
        value = loss(batch.clone())["loss"]
        optimizer.zero_grad()
        value.backward()
        optimizer.step()
    return (time.process_time() - start) / updates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--decisions", type=int, default=60, help="timed decisions per side and count")
    parser.add_argument("--counts", type=int, nargs="+", default=[20, 40, 60, 80])
    args = parser.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    update = learner_step_seconds()
    print(f"learner step (Double DQN, [256, 256], batch 32): {1000 * update:.2f} ms")
    print("| vehicles | mjdrive decisions/s | highway-env decisions/s | mjdrive 20000 steps (s) | "
          "highway-env 20000 steps (s) | mjdrive / highway-env time |")
    print("|---|---|---|---|---|---|")
    for count in args.counts:
        ours = mjdrive_rate(count, args.decisions, rng)
        theirs = highway_env_rate(count, args.decisions, rng)
        ours_s, theirs_s = STEPS * (1 / ours + update), STEPS * (1 / theirs + update)
        print(f"| {count} | {ours:.1f} | {theirs:.1f} | {ours_s:.0f} | {theirs_s:.0f} | {ours_s / theirs_s:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
