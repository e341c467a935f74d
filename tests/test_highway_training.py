"""Seed 002's highway policy learns: a short Double DQN run outlasts uniform-random meta-actions.

Its own file, the suite's longest test (4-10 minutes), so that ``pytest -n 2 --dist loadfile``
runs it beside the braking learning check. Both are left out of the default run (marker
``learning``, deselected in pyproject.toml's addopts) to keep it under 8 minutes:
``python -m pytest -q -m learning`` runs them.
"""

import pytest

import mjdrive  # noqa: F401
from agents.evaluation.episodes import summarise
from agents.evaluation.highway import run_highway
from agents.learner.policies import Policy
from agents.learner.train import train
from mjdrive.tasks import task_config
from mjdrive.tasks.base import TIME_LIMIT


@pytest.mark.learning  # about 5 minutes: python -m pytest -q -m learning
def test_short_highway_run_outlasts_the_random_policy(tmp_path):
    # At 6000 decisions the policy did not outlast random yet; at 12000 it drove 34.0 s against 26.8.
    overrides = {"run.frames": "12000", "run.eval_interval": "100000", "run.checkpoint_interval": "100000",
                 "task.vehicles": "[60]"}
    train("highway", "ddqn", 0, tmp_path / "run", overrides, progress=False)
    trained = Policy.load("highway", tmp_path / "run" / "policy.pt")
    random = Policy.uniform_random("highway", task_config("highway"))
    survival = {}
    for label, policy in (("trained", trained), ("random", random)):
        episodes, _ = run_highway(policy, 12, seed=7, vehicles=60, progress=False)
        survival[label] = summarise(episodes, TIME_LIMIT).mean_duration
    assert survival["trained"] > survival["random"] + 4.0, survival   # seconds of 40
