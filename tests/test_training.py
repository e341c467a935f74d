"""Training and evaluation end to end: a small braking run learns, resumes, and evaluates reproducibly."""

import pytest
import torch
from torchrl.envs.utils import RandomPolicy

import mjdrive  # noqa: F401
from agents.evaluate import evaluate_policy, run_episodes, summarise
from agents.policies import load_actor
from agents.report import table
from agents.train import train
from mjdrive.envs import make_env
from mjdrive.tasks import BrakingConfig

# d_obs from the poses keeps this test to about a minute; training from the
# cameras is the default (see docs/results.md for those runs).
FAST = {"task.ground_truth": "true", "run.eval_interval": "100000", "run.checkpoint_interval": "100000"}


@pytest.mark.slow
def test_small_braking_run_beats_the_random_policy(tmp_path):
    result = train("braking", "ddqn", 0, tmp_path / "run", {**FAST, "run.frames": "30000"}, progress=False)
    actor, policy = load_actor(tmp_path / "run" / "policy.pt", "braking")
    assert policy.frames == result.frames >= 30000

    def evaluate(actor_or_none):
        env = make_env("braking", BrakingConfig(ground_truth=True), num_worlds=4, seed=123)
        policy = actor_or_none or RandomPolicy(env.action_spec)
        summary = summarise("braking", run_episodes(env, policy, 20))
        env.close()
        return summary

    trained, random = evaluate(actor), evaluate(None)
    assert trained.success >= random.success + 0.4      # random: about 40 % (it stalls, brakes, creeps)
    assert trained.collisions <= random.collisions
    assert trained.mean_return > random.mean_return + 1000.0
    assert 1.0 < trained.median_final_gap < 8.0


def test_training_resumes_where_it_stopped(tmp_path):
    out = tmp_path / "run"
    overrides = {**FAST, "run.frames": "1600", "run.init_random_frames": "512", "run.eval_episodes": "1"}
    first = train("braking", "dqn", 3, out, overrides, progress=False)
    with pytest.raises(FileExistsError, match="--resume"):
        train("braking", "dqn", 3, out, overrides, progress=False)
    state = torch.load(out / "state.pt", weights_only=False)
    assert state["counters"]["frames"] == first.frames
    more = {**overrides, "run.frames": "3200"}
    with pytest.raises(ValueError, match="seed 3"):
        train("braking", "dqn", 4, out, more, resume=True, progress=False)
    second = train("braking", "dqn", 3, out, more, resume=True, progress=False)
    assert second.frames >= 3200 > first.frames
    resumed = torch.load(out / "state.pt", weights_only=False)
    assert resumed["counters"]["updates"] > state["counters"]["updates"]
    assert len(resumed["train_rows"]) >= len(state["train_rows"])


@pytest.mark.render
def test_evaluation_with_one_seed_gives_the_same_table_twice(tmp_path):
    from test_agents import brake_within

    brake_within(12.0).save(tmp_path / "braking.pt")
    tables = []
    for _ in range(2):
        task, results, _, _ = evaluate_policy("braking", runs=4, seed=5, braking_path=tmp_path / "braking.pt",
                                              progress=False)
        tables.append(table([(label, summarise(task, eps)) for label, eps in results], task))
    assert tables[0] == tables[1]
    assert "random placements | 4 |" in tables[0]


@pytest.mark.slow
def test_short_highway_run_outlasts_the_random_policy(tmp_path):
    from agents.highway_eval import HighwayPolicy, run_highway

    # At 6000 decisions the policy did not outlast random yet; at 12000 it drove 34.0 s against 26.8.
    overrides = {"run.frames": "12000", "run.eval_interval": "100000", "run.checkpoint_interval": "100000",
                 "task.vehicles": "[60]"}
    train("highway", "ddqn", 0, tmp_path / "run", overrides, progress=False)
    trained = HighwayPolicy.load("highway", tmp_path / "run" / "policy.pt")
    random = HighwayPolicy.load("highway", random=True)
    survival = {}
    for label, policy in (("trained", trained), ("random", random)):
        episodes, _ = run_highway(policy, 12, seed=7, vehicles=60, progress=False)
        survival[label] = summarise("highway", episodes).mean_duration
    assert survival["trained"] > survival["random"] + 4.0, survival   # seconds of 40


@pytest.mark.slow
def test_short_ray_run_reaches_the_destination_more_often_than_random(tmp_path):
    from agents.sensor_eval import SensorPolicy, SensorRow, run_policy

    # Seed 001's agent (softmax sampling, 30 units) on a near destination: 50-60 m east of the start,
    # past cones and parked cars. At 3000 decisions it reached it in 10 of 10 episodes (at 6000, in 8),
    # random in none.
    overrides = {"run.frames": "3000", "run.eval_interval": "100000", "run.checkpoint_interval": "100000",
                 "task.goal": "[1, 0]", "task.start": "corner", "task.parked_cars": "2", "task.cones": "4"}
    train("rays", "dqn", 0, tmp_path / "run", overrides, progress=False)
    trained = SensorPolicy.load("rays", tmp_path / "run" / "policy.pt")
    random = SensorPolicy("rays", None, trained.config, "random")
    rows = {p.label: SensorRow.of("rays", p.label, run_policy(p, 10, seed=7, progress=False)) for p in (trained, random)}
    assert rows[trained.label].success >= rows["random"].success + 0.3, rows
    assert rows[trained.label].mean_return > rows["random"].mean_return + 2.0, rows
