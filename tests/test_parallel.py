"""Past one process: evaluation episodes give the same numbers in one world, in several, in worker
processes and on Ray, and training collects through torchrl's multi-process and Ray collectors with
the same frame accounting, checkpoints and resume."""

import csv
import json

import numpy as np
import pytest

import mjdrive  # noqa: F401
from agents.cli import main
from agents.cluster import ray_init_options
from agents.evaluation.episodes import episode_seeds, run_episodes
from agents.evaluation.workers import EpisodeJob, EpisodeRunner
from agents.learner.checkpoints import load_state
from agents.learner.policies import Policy
from agents.learner.train import train
from mjdrive.envs import make_env
from mjdrive.tasks import BrakingConfig

FAST = {"task.ground_truth": "true", "run.eval_interval": "100000", "run.checkpoint_interval": "100000",
        "run.eval_episodes": "2"}


def _table(capsys, argv) -> str:
    assert main(argv) == 0
    return capsys.readouterr().out


def _signature(episodes):
    return [(e.index, e.reason, e.length, round(e.ret, 9), tuple(np.round(e.trace["speed"], 9))) for e in episodes]


def test_an_episode_depends_on_its_seed_alone_not_on_the_world_that_runs_it():
    policy = Policy.uniform_random("braking", BrakingConfig(ground_truth=True))
    seeds = episode_seeds(5, 7)
    by_worlds = {}
    for worlds in (1, 3):
        env = make_env("braking", policy.config, worlds)
        by_worlds[worlds] = run_episodes(env, policy.actor_for(env), seeds)
        env.close()
    assert [e.index for e in by_worlds[1]] == list(range(7))
    assert _signature(by_worlds[1]) == _signature(by_worlds[3])
    assert len({e.length for e in by_worlds[1]}) > 1  # different episodes, not one repeated


def test_eval_in_two_workers_prints_the_same_table_as_in_one_process(capsys, tmp_path):
    argv = ["eval", "braking", "--episodes", "6", "--seed", "31", "--plots", str(tmp_path)]
    one = _table(capsys, argv)
    two = _table(capsys, [*argv, "--workers", "2"])
    assert "| 6 |" in one
    assert one == two
    # Uniform-random actions are drawn per episode from its seed, so they replay in any worker too.
    argv = ["eval", "pixels", "--random", "--episodes", "4", "--seed", "31"]
    assert _table(capsys, argv) == _table(capsys, [*argv, "--workers", "2"])


def test_the_runner_returns_episodes_in_plan_order_from_workers():
    job = EpisodeJob(Policy.uniform_random("braking", BrakingConfig(ground_truth=True)), keys=("action",))
    seeds = episode_seeds(8, 5)
    local = EpisodeRunner().run(job, seeds, progress=False)
    with EpisodeRunner(workers=2) as runner:
        parallel = runner.run(job, seeds, progress=False)
    assert _signature(parallel) == _signature(local)
    assert all(np.array_equal(a.trace["action"], b.trace["action"]) for a, b in zip(local, parallel))


def test_training_in_two_collector_processes_counts_frames_and_resumes(tmp_path):
    out = tmp_path / "run"
    first = train("braking", "ddqn", 0, out, {**FAST, "run.frames": "1600", "run.workers": "2"}, progress=False)
    assert 1600 <= first.frames < 1600 + 16  # whole batches of run.frames_per_batch (16)
    state = load_state(out / "state.pt")
    assert state["counters"]["frames"] == first.frames and state["counters"]["updates"] > 0
    assert first.episodes >= 5  # both workers' worlds ended episodes (braking: ~100 steps each)
    # Epsilon decays linearly with the frames collected, wherever they were collected: each logged
    # row's epsilon is the schedule's value at that row's frame count.
    config = json.loads((out / "config.json").read_text())["config"]
    start, end, span = config["dqn.eps_init"], config["dqn.eps_end"], config["dqn.eps_decay_frames"]
    rows = list(csv.DictReader(open(out / "train.csv")))
    assert rows and 0 < int(rows[0]["frames"]) < int(rows[-1]["frames"]) < span  # decay still under way
    for row in rows:
        expected = max(end, start - (start - end) * int(row["frames"]) / span)
        assert abs(float(row["epsilon"]) - expected) < 1e-4, row  # float32 sums; one batch is 5e-4
    # Resumed in one process, the run goes on from its frames.
    resumed = train("braking", "ddqn", 0, out, {**FAST, "run.frames": "2400"}, resume=True, progress=False)
    assert 2400 <= resumed.frames < 2400 + 16 and resumed.episodes > first.episodes


def test_worker_collectors_act_with_the_weights_and_epsilon_of_the_last_update(tmp_path):
    import torch

    from agents.learner.train import Learner, collector_action_spec, make_collector, start_or_resume

    run, _ = start_or_resume("braking", "ddqn", 0, tmp_path / "run",
                             {"task.ground_truth": "true", "run.workers": "2", "run.init_random_frames": "0"}, "", False)
    learner = Learner(run, collector_action_spec(run))
    collector = make_collector(run, learner.policy, 0)
    batches = iter(collector)
    try:
        before = torch.cat([next(batches)["action"].reshape(-1) for _ in range(4)])
        assert set(before.tolist()) == {0, 1}  # epsilon 0.7: both actions drawn
        # Greedy (epsilon 0) towards action 1 (brake), whatever the observation.
        with torch.no_grad():
            learner.exploration.eps.fill_(0.0)
            last = [m for m in learner.policy.modules() if isinstance(m, torch.nn.Linear)][-1]
            last.weight.zero_()
            last.bias.copy_(torch.tensor([0.0, 10.0]))
        collector.update_policy_weights_()
        # Each of the 2 workers may still hand over a queued batch and one begun before the update
        # (4 at most); every later batch acts with the new weights.
        after = [next(batches)["action"].reshape(-1) for _ in range(8)]
        assert all(batch.tolist() == [1] * batch.numel() for batch in after[4:])
    finally:
        collector.shutdown()


def test_the_learner_device_is_checked_and_cpu_trains(tmp_path, capsys):
    import torch

    result = train("braking", "ddqn", 0, tmp_path / "cpu", {**FAST, "run.frames": "400", "run.device": "cpu"},
                   progress=False)
    assert result.frames >= 400
    if not torch.cuda.is_available():
        code = main(["train", "braking", "--frames", "100", "--device", "cuda", "--out", str(tmp_path / "gpu")])
        assert code == 2
        assert "run.device is 'cuda'" in capsys.readouterr().err
    code = main(["train", "braking", "--frames", "100", "--workers", "3", "--out", str(tmp_path / "odd")])
    assert code == 2
    assert "run.num_worlds (4) must be a multiple of run.workers (3)" in capsys.readouterr().err


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray", reason="ray is an optional extra: pip install -e '.[ray]'")
    ray.init(**ray_init_options(2), include_dashboard=False)
    yield ray
    ray.shutdown()


def test_ray_runs_the_same_evaluation_and_collects_for_training(local_ray, capsys, tmp_path):
    argv = ["eval", "braking", "--episodes", "4", "--seed", "32", "--plots", str(tmp_path)]
    assert _table(capsys, argv) == _table(capsys, [*argv, "--ray"])
    result = train("braking", "ddqn", 0, tmp_path / "ray", {**FAST, "run.frames": "800", "run.workers": "2",
                                                              "run.ray": "true"}, progress=False)
    assert 800 <= result.frames < 816 and result.episodes >= 2
    assert load_state(tmp_path / "ray" / "state.pt")["counters"]["frames"] == result.frames
