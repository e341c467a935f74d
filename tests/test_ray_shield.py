"""The ray shield: the policy chooses only among the actions its planner keeps clear longest.

Actions: KEEP, RIGHT, LEFT = 0, 1, 2; clearances in s (the planner's horizon: 4 decisions of 0.4 s).
"""

from dataclasses import replace

import mujoco
import numpy as np
import pytest
import torch
from tensordict import TensorDict

from agents.evaluation.episodes import episode_seeds, run_episodes
from agents.evaluation.workers import EpisodeJob
from agents.learner.policies import Policy
from agents.rules.ray_shield import SHIELDED_KEY, RayShield, shielded_actions
from mjdrive.tasks import RayConfig, make_task
from mjdrive.tasks.rays import CLEARANCE_KEY, KEEP, LEFT, OBSERVATION_KEY, RIGHT, fan_angles

HORIZON = 1.6  # s


def test_the_policys_action_passes_where_none_stays_clear_longer():
    clearance = torch.tensor([[HORIZON, HORIZON, 0.4], [0.8, 0.8, 0.3]])
    values = torch.tensor([[0.0, 1.0, 2.0], [0.0, 1.0, 2.0]])
    assert shielded_actions(torch.tensor([KEEP, RIGHT]), clearance, values).tolist() == [KEEP, RIGHT]


def test_an_action_that_hits_sooner_gives_way_to_the_policys_best_valued_clear_one():
    clearance = torch.tensor([[0.4, HORIZON, HORIZON], [HORIZON, 0.7, 1.2]])
    values = torch.tensor([[3.0, 1.0, 2.0], [0.0, 5.0, 4.0]])
    assert shielded_actions(torch.tensor([KEEP, RIGHT]), clearance, values).tolist() == [LEFT, KEEP]
    # without values (uniform-random actions): the first of the longest-clear, in the actions' order
    assert shielded_actions(torch.tensor([KEEP, LEFT]), clearance).tolist() == [RIGHT, KEEP]


class Always(torch.nn.Module):
    """A policy that always takes ``action``, with Q-values preferring it."""

    def __init__(self, action: int):
        super().__init__()
        self.action = action

    def forward(self, td):
        td.set("action", torch.full(td.batch_size, self.action, dtype=torch.long))
        td.set("action_value", torch.nn.functional.one_hot(td.get("action"), 3).float())
        return td


def test_the_shield_steers_a_policy_that_keeps_on_round_a_cone_on_its_line():
    config = RayConfig(parked_cars=0, cones=1, guidance="route", progress="route", goal=(2, 1),
                       ray_angles=fan_angles(90.0, 3.0), scan_memory=6, clearance=True)
    task = make_task("rays", config)
    try:
        outcomes = {}
        for shielded in (False, True):
            shield = RayShield(Always(KEEP))
            task.reset(0)
            world = task.world
            world.set_cone_positions(np.array([[115.0, -1.95]]))  # 0.2 m right of the lane's centre
            world.car.place(world.data, 100.0, -1.75, 0.0, config.speed)  # east along the south street
            task._heading_command = 0.0
            task._distance = task._goal_distance()
            task._update_route()
            mujoco.mj_forward(world.model, world.data)
            observations = task.observe()
            assert observations[CLEARANCE_KEY].shape == (3,)
            blocked_ahead = False
            for _ in range(20):  # 24 m: past the cone
                clearance = observations[CLEARANCE_KEY]
                blocked_ahead |= clearance[KEEP] < clearance.max() - 0.01
                td = TensorDict({CLEARANCE_KEY: torch.as_tensor(clearance)[None]}, batch_size=[1])
                action = int(shield(td).get("action")[0]) if shielded else KEEP
                result = task.step(action)
                observations = result.observations
                if result.terminated:
                    break
            outcomes[shielded] = (task._hit, float(world.car.pose(world.data)[0]), shield.interventions)
            assert blocked_ahead  # the cone shortens keeping on's clearance before it is reached
        assert outcomes[False][0]  # keeping on hits the cone
        hit, x, interventions = outcomes[True]
        assert not hit and x > 120.0 and interventions > 0  # steered round it, and past it
    finally:
        task.close()


def test_the_shield_goes_behind_any_ray_policy_and_no_other_tasks():
    policy = Policy.uniform_random("rays", RayConfig(parked_cars=0, cones=0, guide="route"))  # no planner of its own
    env, actor = EpisodeJob(policy, shield=True).build(1)
    try:
        assert CLEARANCE_KEY in env.reset().keys() and isinstance(actor, RayShield)
    finally:
        env.close()
    with pytest.raises(ValueError, match="ray task"):
        EpisodeJob(Policy.uniform_random("braking"), shield=True).build(1)


def test_an_evaluation_behind_the_shield_marks_its_interventions():
    policy = Policy.uniform_random("rays", replace(RayConfig(), ray_angles=fan_angles(90.0, 3.0), max_decisions=40))
    env, actor = EpisodeJob(policy, shield=True).build(1)
    try:
        episode = run_episodes(env, actor, episode_seeds(7, 1), keys=(SHIELDED_KEY, "action"))[0]
    finally:
        env.close()
    assert isinstance(actor, RayShield) and actor.decisions == episode.length
    assert int(episode.trace[SHIELDED_KEY].sum()) == actor.interventions


def test_a_ray_run_trained_behind_the_shield_explores_only_what_it_lets_through(tmp_path):
    from agents.learner.train import Learner, collector_action_spec, start_or_resume
    from mjdrive.tasks.rays import RayTask

    overrides = {"task.clearance": "true", "shield.enabled": "true", "dqn.exploration": "egreedy",
                 "dqn.eps_init": "1.0", "dqn.eps_end": "1.0"}  # uniform-random exploration: every action drawn
    run, _ = start_or_resume("rays", "dqn", 0, tmp_path / "run", overrides, "", False)
    learner = Learner(run, collector_action_spec(run))
    size = RayTask.policy_specs(run.config.task)[OBSERVATION_KEY].size
    worlds = run.config.run.num_worlds  # the batch the collector acts on
    td = TensorDict({OBSERVATION_KEY: torch.zeros(worlds, size),
                     CLEARANCE_KEY: torch.tensor([[0.2, HORIZON, HORIZON]]).expand(worlds, 3)}, batch_size=[worlds])
    explored = torch.cat([learner.policy(td.clone()).get("action").reshape(-1) for _ in range(64)])
    assert set(explored.tolist()) == {RIGHT, LEFT}  # keeping on, which hits sooner, never passes
    assert set(learner.greedy(td.clone()).get("action").tolist()) <= {RIGHT, LEFT}
    with pytest.raises(ValueError, match="task.clearance=true"):
        start_or_resume("rays", "dqn", 0, tmp_path / "other", {"shield.enabled": "true"}, "", False)


def test_the_policy_may_observe_the_clearances_the_shield_reads():
    config = RayConfig(parked_cars=0, cones=1, guidance="route", progress="route", goal=(2, 1),
                       ray_angles=fan_angles(90.0, 3.0), clearance=True, observe_clearance=True)
    task = make_task("rays", config)
    try:
        names = task.observation_specs[OBSERVATION_KEY].names
        assert names[-3:] == ("clearance.keep", "clearance.right", "clearance.left")
        task.reset(0)
        world = task.world
        world.set_cone_positions(np.array([[104.5, -1.95]]))  # 2.2 m ahead of the bumper, 0.2 m off its line
        world.car.place(world.data, 100.0, -1.75, 0.0, config.speed)
        task._heading_command = 0.0
        mujoco.mj_forward(world.model, world.data)
        observations = task.observe()
        observed = observations[OBSERVATION_KEY][-3:]
        assert observed == pytest.approx(observations[CLEARANCE_KEY])
        assert observed[KEEP] < observed.max()  # keeping on reaches the cone sooner than a turn
    finally:
        task.close()
