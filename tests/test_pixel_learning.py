"""Seed 003's task learns from the camera: a short fixed-seed pixel run beats random steering.

The run is ``PIXEL_CONFIGS["quick40"]`` (road, lane-marking and obstacle masks at 40 x 40,
5 Hz decisions, empty streets, 6000 decisions: under two minutes on one core), and the policy
tested is its best.pt, the best of its three in-training evaluations (episodes of its own
seeds, not the test's). Its last policy is a coin toss: a short DQN run swings between
evaluations, and the sums of another CPU's kernels draw another run (the last policy passed
where this test was written; on an AMD EPYC it reached 7 of 10 route ends, 1.33 m from the lane
centre on average, and the same run's best.pt 10 of 10, 0.49 m). The longer runs of docs/results.md, among traffic, are in scripts/pixels_dqn_ddqn.py.
"""

import mjdrive  # noqa: F401
from agents.evaluation.episodes import episode_seeds, run_episodes, summarise
from agents.learner.config import PIXEL_CONFIGS, PIXEL_STAGES
from agents.learner.policies import Policy
from agents.learner.train import train
from agents.registry import record, train_config
from mjdrive.configs import parse_overrides
from mjdrive.envs import make_env

EVALUATION_SEED = 4321  # the test's own episodes; no training run or document uses it


def test_a_short_pixel_run_reaches_the_route_end_where_random_steering_departs(tmp_path):
    result = train("pixels", "dqn", 0, tmp_path / "run", parse_overrides(list(PIXEL_CONFIGS["quick40"])),
                   progress=False)
    trained = Policy.load("pixels", tmp_path / "run" / "best.pt")
    assert trained.config.image == "masks" and result.frames >= 6000

    def evaluate(policy: Policy):
        env = make_env("pixels", policy.config, 1, EVALUATION_SEED)
        try:
            episodes = run_episodes(env, policy.actor_for(env), episode_seeds(EVALUATION_SEED, 10))
        finally:
            env.close()
        return summarise(episodes, record("pixels").success)

    learned, random = evaluate(trained), evaluate(Policy.uniform_random("pixels", trained.config))
    assert random.success == 0.0 and random.departures >= 0.8  # random steering leaves the lane
    assert learned.success >= 0.7
    assert learned.mean_abs_d < random.mean_abs_d - 0.2


def test_a_curriculum_stage_can_start_from_the_weights_of_the_stage_before_it():
    """A stage's run starts from the earlier stage's best.pt (scripts/pixels_dqn_ddqn.py), which
    only fits if both see the same input through the same network; the stage sets no file itself."""
    def config(name):
        return train_config("pixels", parse_overrides(list(PIXEL_CONFIGS[name])))

    assert PIXEL_STAGES
    for stage, before in PIXEL_STAGES.items():
        later, earlier = config(stage), config(before)
        assert later.run.init_policy == ""
        for field in ("image", "image_size", "frame_stack", "command", "steering_bins", "max_steer"):
            assert getattr(later.task, field) == getattr(earlier.task, field), field
        assert (later.dqn.network, later.dqn.hidden) == (earlier.dqn.network, earlier.dqn.hidden)
        assert later.task.traffic > earlier.task.traffic == 0  # the later stage brings the traffic back
