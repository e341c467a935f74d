"""The registries: every task goes through the same commands, and a new task is one task class, one
``TASKS`` entry and one record, trained, evaluated and filmed through ``mjdrive``'s command line."""

from dataclasses import dataclass, field

import numpy as np
import pytest

import mjdrive  # noqa: F401
from agents.cli import main
from agents.evaluation.commands import EpisodesEvaluation
from agents.learner.checkpoints import load_policy_file
from agents.learner.config import DQNConfig, RunConfig, TrainConfig
from agents.registry import REGISTRY, TaskRecord, register, trainable
from mjdrive.checks import check_range
from mjdrive.tasks import TASKS, register_task
from mjdrive.tasks.base import COLLISION, RUNNING, TIME_LIMIT, ObservationSpec, TaskBase, decisions_in, summed
from mjdrive.vehicle import Controls
from mjdrive.world import World

# Seed 000's two actions and Table I's five (six for the supervisor), highway-env's five meta-actions,
# seed 003's thirteen steering bins, seed 001's three turns.
ACTIONS = {"braking": 2, "driving": 5, "supervisor": 6, "highway": 5, "multilane": 5, "pixels": 13, "rays": 3}


def test_both_registries_name_the_same_tasks_and_train_names_match_eval_names():
    assert set(REGISTRY) == set(TASKS)
    assert set(trainable()) == set(TASKS) - {"supervisor"}  # the supervisor combines two trained policies
    for name, (task_class, config_class) in TASKS.items():
        assert task_class.name == name
        assert task_class.policy_keys[0] == task_class.observation_key
        specs = task_class.policy_specs(config_class())
        assert list(specs) == list(task_class.policy_keys)  # the policy's inputs, in its order, without a world
        assert task_class.action_count(config_class()) == ACTIONS[name]


# --- a new task, written as a user would -------------------------------------------------------

@dataclass(frozen=True)
class CruiseConfig:
    """Hold ``target_speed`` on the highway's middle lane (SI units)."""

    target_speed: float = 10.0      # m/s
    seconds: float = 8.0            # s per episode
    decision_period: float = 0.5    # s
    scenery_seed: int = 0

    def validate(self) -> None:
        check_range("CruiseConfig.target_speed", self.target_speed, 1.0, 30.0, "m/s")


class CruiseTask(TaskBase):
    """Brake (0), coast (1) or throttle (2) to hold a speed; reward 1 - |v - target| / target."""

    name = "cruise"
    observation_key = "cruise_observation"
    policy_keys = ("cruise_observation",)
    info_keys = ("reason", "speed")
    num_actions = 3

    def __init__(self, config: CruiseConfig | None = None):
        self.config = config or CruiseConfig()
        self.config.validate()
        self.observation_specs = self.policy_specs(self.config)
        self.world = World("highway")
        self.controls_per_decision = int(round(self.config.decision_period / self.world.control_period))
        self.max_decisions = decisions_in(self.config.seconds, self.config.decision_period)
        self._controls = Controls()

    @classmethod
    def policy_specs(cls, config):
        return {"cruise_observation": ObservationSpec(("v",), (0.0,), (40.0,))}

    def begin_episode(self, rng, route):
        self.world.reset(1, s=20.0, speed=float(rng.uniform(0.0, 2.0 * self.config.target_speed)))

    def apply(self, action):
        self._controls = (Controls(brake=1.0), Controls(), Controls(throttle=0.6))[action]

    def controls(self):
        return self._controls

    def end_reason(self):
        return COLLISION if self.world.contacts.collided else RUNNING

    def reward(self, reason):
        speed = self.world.car.speed(self.world.data)
        return summed({"speed": 1.0 - abs(speed - self.config.target_speed) / self.config.target_speed})

    def observe(self):
        return {"cruise_observation": np.array([self.world.car.speed(self.world.data)], np.float32)}

    def info(self):
        return {"speed": self.world.car.speed(self.world.data)}


@dataclass(frozen=True)
class CruiseTrainConfig(TrainConfig):
    task: CruiseConfig = field(default_factory=CruiseConfig)
    dqn: DQNConfig = field(default_factory=lambda: DQNConfig(lr=1e-3, hidden=(16,), reward_scale=1.0))
    run: RunConfig = field(default_factory=lambda: RunConfig(frames=300, num_worlds=2, frames_per_batch=4,
                                                             init_random_frames=64, eval_episodes=2))


@pytest.fixture
def cruise():
    register_task("cruise", CruiseTask, CruiseConfig)
    register(TaskRecord("cruise", CruiseTrainConfig, TIME_LIMIT, ("runs", "success", "mean_return"),
                        EpisodesEvaluation(episodes=3), film_scene="highway"))
    yield
    TASKS.pop("cruise")
    REGISTRY.pop("cruise")


@pytest.mark.render
def test_a_new_task_trains_evaluates_and_films_through_the_same_commands(tmp_path, capsys, cruise):
    run = tmp_path / "run"
    assert main(["train", "cruise", "--algo", "dqn", "--seed", "1", "--out", str(run)]) == 0
    policy = load_policy_file(run / "policy.pt", task="cruise")
    assert policy.frames >= 300 and policy.observation_names == ["v"] and policy.num_actions == 3
    assert policy.config["run.frames"] == 300  # its own training config made it
    # The in-training evaluation logs only what applies to the task: its table's measures.
    assert (run / "eval.csv").read_text().splitlines()[0] == "frames,episodes,success,mean_return"
    capsys.readouterr()

    assert main(["eval", "cruise", "--checkpoint", str(run / "policy.pt"), "--episodes", "3"]) == 0
    table = capsys.readouterr().out
    row = next(line for line in table.splitlines() if line.startswith("| dqn seed 1 (policy.pt)"))
    episodes, success = row.split(" | ")[1:3]
    # Nothing stands on the road: every episode drives its 16 decisions to the time limit, the
    # success reason its record names.
    assert (episodes, success) == ("3", "100 %")

    video = tmp_path / "cruise.mp4"
    assert main(["rollout", "--policy", "cruise", "--checkpoint", str(run / "policy.pt"), "--seconds", "2",
                 "--size", "160x90", "--out", str(video)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert f"video        {video}" in printed and "frames       40" in printed  # 2 s at 20 fps
    with pytest.raises(ValueError, match="already registered"):
        register_task("cruise", CruiseTask, CruiseConfig)
