"""Test-wide settings and shared stand-ins.

Rendering is headless EGL, chosen before any test imports MuJoCo. Each test process uses one
torch thread: the suite runs in two processes (``pytest -n 2``) on two cores, and two processes
with two threads each were measured many times slower. The stand-in policy files are small
networks with known weights, so that tests can reason about what they choose.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)


def make_policy_file(task: str, seed: int = 0, hidden=(8, 8)):
    """A random policy file for seed 000's braking or driving task, with ``hidden`` widths."""
    from agents.learner.checkpoints import PolicyFile
    from agents.learner.networks import q_network

    torch.manual_seed(seed)
    if task == "braking":
        key, names, low, high, n = "braking_observation", ["d_obs", "v", "coll"], [0, 0, 0], [60, 40, 1], 2
    else:
        key, names, low, high, n = "driving_observation", ["coll", "d", "phi"], [0, -10, -3.14], [1, 10, 3.14], 5
    network = q_network(low, high, n, hidden)
    return PolicyFile(task=task, algo="ddqn", observation_key=key, observation_names=names, low=low, high=high,
                      num_actions=n, hidden=list(hidden), state_dict=network.state_dict(), config={},
                      command="test", seed=seed, frames=0, episodes=0)


def make_brake_within(distance: float):
    """A linear braking policy file that brakes when d_obs < ``distance`` (m): the network sees
    d_obs scaled to (d_obs - 30) / 30 and Q(brake) - Q(drive) = (distance - 30) / 30 - that."""
    policy = make_policy_file("braking", hidden=())
    weight = torch.tensor([[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    bias = torch.tensor([(distance - 30.0) / 30.0, 0.0])
    policy.state_dict = dict(policy.state_dict)
    policy.state_dict["1.0.weight"], policy.state_dict["1.0.bias"] = weight, bias
    return policy


@pytest.fixture
def policy_file():
    """``policy_file(task, seed=0, hidden=(8, 8))``: a random braking or driving policy file."""
    return make_policy_file


@pytest.fixture
def brake_within():
    """``brake_within(distance)``: a braking policy file that brakes when d_obs < distance (m)."""
    return make_brake_within


def place_along_route(task, s_end: float, speed: float) -> None:
    """Put ``task``'s car on its route's lane centre at ``s_end`` (m) and ``speed`` (m/s), moving it
    there 2 m at a time from the start so that the Frenet state, which tracks progress from its
    last reading, follows it."""
    world = task.world
    for s in np.arange(0.0, s_end, 2.0):
        x, y, yaw = world.route.start_pose(s)
        world.car.place(world.data, x, y, yaw, speed)
        task.measure()


@pytest.fixture
def walk_to():
    """``walk_to(task, s_end, speed)``: the car on its route at ``s_end``, reached 2 m at a time."""
    return place_along_route
