"""Training and evaluation end to end: small runs learn, resume, and evaluate reproducibly through
the command line."""

import pytest
import torch
from torchrl.envs.utils import RandomPolicy

import mjdrive  # noqa: F401
from agents.cli import main
from agents.evaluation.episodes import episode_seeds, run_episodes, summarise
from agents.learner.checkpoints import load_state
from agents.learner.policies import POLICY_DIR, load_actor
from agents.learner.train import train
from mjdrive.envs import make_env
from mjdrive.tasks import BrakingConfig
from mjdrive.tasks.base import STOPPED

# d_obs from the poses keeps this test to about a minute; training from the
# cameras is the default (see docs/results.md for those runs).
FAST = {"task.ground_truth": "true", "run.eval_interval": "100000", "run.checkpoint_interval": "100000"}


@pytest.mark.learning  # about 5 minutes: python -m pytest -q -m learning
def test_small_braking_run_beats_the_random_policy(tmp_path):
    result = train("braking", "ddqn", 0, tmp_path / "run", {**FAST, "run.frames": "30000"}, progress=False)
    actor, policy = load_actor(tmp_path / "run" / "policy.pt", "braking")
    assert policy.frames == result.frames >= 30000

    def evaluate(actor_or_none):
        env = make_env("braking", BrakingConfig(ground_truth=True), num_worlds=4, seed=123)
        policy = actor_or_none or RandomPolicy(env.action_spec)
        summary = summarise(run_episodes(env, policy, episode_seeds(123, 20)), STOPPED)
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
    state = load_state(out / "state.pt")
    assert state["counters"]["frames"] == first.frames
    more = {**overrides, "run.frames": "3200"}
    with pytest.raises(ValueError, match="seed 3"):
        train("braking", "dqn", 4, out, more, resume=True, progress=False)
    second = train("braking", "dqn", 3, out, more, resume=True, progress=False)
    assert second.frames >= 3200 > first.frames
    resumed = load_state(out / "state.pt")
    assert resumed["counters"]["updates"] > state["counters"]["updates"]
    assert len(resumed["train_rows"]) >= len(state["train_rows"])


def test_in_training_evaluations_leave_the_training_unchanged(tmp_path):
    """Evaluating more often only adds picks for best.pt (the _select configurations rest on it):
    the evaluations draw nothing from the training's random streams, so the weights match exactly."""
    overrides = {**FAST, "run.frames": "1600", "run.init_random_frames": "512", "run.eval_episodes": "1"}
    plain = train("braking", "dqn", 5, tmp_path / "plain", overrides, progress=False)
    evaluated = train("braking", "dqn", 5, tmp_path / "evaluated", {**overrides, "run.eval_interval": "400"},
                      progress=False)
    assert len((tmp_path / "evaluated" / "eval.csv").read_text().splitlines()) - 1 >= 4 > \
        len((tmp_path / "plain" / "eval.csv").read_text().splitlines()) - 1
    assert plain.frames == evaluated.frames
    weights = [load_state(out / "state.pt")["loss"] for out in (tmp_path / "plain", tmp_path / "evaluated")]
    assert weights[0].keys() == weights[1].keys()
    for key in weights[0]:
        assert torch.equal(weights[0][key], weights[1][key]), key


@pytest.mark.render
def test_evaluation_with_one_seed_gives_the_same_table_twice(tmp_path, capsys, brake_within):
    brake_within(12.0).save(tmp_path / "braking.pt")
    tables = []
    for _ in range(2):
        assert main(["eval", "braking", "--checkpoint", str(tmp_path / "braking.pt"), "--episodes", "4",
                     "--seed", "5", "--plots", str(tmp_path / "plots")]) == 0
        tables.append(capsys.readouterr().out)
    assert tables[0] == tables[1]
    row = next(line for line in tables[0].splitlines() if line.startswith("| ddqn seed 0 (braking.pt) | 4 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    final_gap, ttc, median_decel, max_decel, jerk = (float(c) for c in cells[4:9])
    assert 0.0 < final_gap < 8.0 and 0.0 < ttc < 10.0        # m; s: it brakes 12 m short, under 8 m/s
    assert 0.0 < median_decel <= max_decel < 12.0 and jerk > 0.0  # m/s^2: within what the tyres give
    assert (tmp_path / "plots" / "braking_speed_gap.png").stat().st_size > 0


def test_eval_refuses_a_flag_of_another_task_and_names_its_owner(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "braking", "--latency"])
    assert "--latency (a flag of: pixels) does not apply to `mjdrive eval braking`" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["eval", "highway", "--routes", "2"])
    assert "--routes (a flag of: driving, supervisor) does not apply" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["eval", "braking", "--rand"])  # no abbreviations: --rand is not taken for --random
    assert "--rand does not apply to `mjdrive eval braking`" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["eval", "pixels", "--shield"])
    assert "--shield (a flag of: rays) does not apply to `mjdrive eval pixels`" in capsys.readouterr().err
    assert main(["rollout", "--policy", "pixels", "--shield"]) == 2
    assert "--shield does not apply to `mjdrive rollout --policy pixels`" in capsys.readouterr().err


@pytest.mark.learning  # about 90 s in the suite: python -m pytest -q -m learning
def test_short_ray_run_reaches_the_destination_more_often_than_random(tmp_path, capsys):
    # Seed 001's agent (softmax sampling, 30 units) on a near destination: 50-60 m east of the start,
    # past cones and parked cars. At 3000 decisions it reached it in 10 of 10 episodes (at 6000, in 8),
    # random in none.
    out = tmp_path / "run"
    assert main(["train", "rays", "--algo", "dqn", "--seed", "0", "--frames", "3000", "--out", str(out),
                 "run.eval_interval=100000", "run.checkpoint_interval=100000", "task.goal=[1, 0]",
                 "task.start=corner", "task.parked_cars=2", "task.cones=4"]) == 0
    capsys.readouterr()
    assert main(["eval", "rays", "--checkpoint", str(out / "policy.pt"), "--episodes", "10", "--seed", "7"]) == 0
    rows = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in capsys.readouterr().out.splitlines()
            if line.startswith("| ") and "episodes" not in line}
    trained, random = rows["dqn seed 0 (policy.pt)"], rows["uniform random"]
    success = {label: float(cells[2].rstrip(" %")) for label, cells in (("trained", trained), ("random", random))}
    returns = {label: float(cells[6].rstrip(" |").split(" ± ")[0])
               for label, cells in (("trained", trained), ("random", random))}
    assert success["trained"] >= success["random"] + 30.0, rows   # percentage points of 10 episodes
    assert returns["trained"] > returns["random"] + 2.0, rows


def test_a_run_can_start_from_another_runs_policy_and_refuses_one_that_does_not_fit(tmp_path):
    """run.init_policy: the Q-network and its target start from the file's weights (a curriculum:
    empty streets first, then traffic); a file of another network or task is refused by name."""
    from agents.learner.checkpoints import CheckpointError, load_policy_file
    from agents.learner.train import Learner, collector_action_spec, start_or_resume

    overrides = {**FAST, "run.frames": "600", "run.init_random_frames": "300", "run.eval_episodes": "1"}
    train("braking", "dqn", 0, tmp_path / "first", overrides, progress=False)
    weights = load_policy_file(tmp_path / "first" / "policy.pt").state_dict

    def learner(**more):
        run, _ = start_or_resume("braking", "dqn", 1, tmp_path / "second", {**overrides, **more}, "", False)
        return Learner(run, collector_action_spec(run))

    fresh, started = learner(), learner(**{"run.init_policy": str(tmp_path / "first" / "policy.pt")})
    online = started.actor.module[0].module.state_dict()
    assert all(torch.equal(online[k], weights[k]) for k in weights)
    assert not all(torch.equal(fresh.actor.module[0].module.state_dict()[k], weights[k]) for k in weights)
    targets = list(started.loss.target_value_network_params.values(True, True))
    weight = next(v for k, v in weights.items() if k.endswith("weight"))
    assert any(t.shape == weight.shape and torch.equal(t, weight) for t in targets)  # the target starts there too
    with pytest.raises(CheckpointError, match="run.init_policy .*weights do not fit"):
        learner(**{"run.init_policy": str(tmp_path / "first" / "policy.pt"), "dqn.hidden": "32,32"})
    with pytest.raises(CheckpointError, match="run.init_policy: .*task is 'pixels', expected 'braking'"):
        learner(**{"run.init_policy": str(POLICY_DIR / "pixels_masks64_ddqn_seed0.pt")})
    with pytest.raises(ValueError, match="run.init_policy must be a policy file"):
        learner(**{"run.init_policy": str(tmp_path / "missing.pt")})
