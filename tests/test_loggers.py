"""Where a run's scalars go: the CSV record always, with only the columns that apply to the task, and
torchrl's loggers when asked (offline), each refused with the extra to install when its package is missing."""

import csv
import importlib.util

import pytest

import mjdrive  # noqa: F401
from agents.cli import main
from agents.learner.train import train

FAST = {"run.eval_interval": "100000", "run.checkpoint_interval": "100000", "run.eval_episodes": "1"}


def _rows(path):
    with open(path) as file:
        return list(csv.DictReader(file))


def test_the_csv_record_has_only_the_columns_that_apply(tmp_path):
    highway = train("highway", "ddqn", 0, tmp_path / "highway", {**FAST, "run.frames": "200"}, progress=False)
    rays = train("rays", "dqn", 0, tmp_path / "rays", {**FAST, "run.frames": "200"}, progress=False)
    highway_rows, ray_rows = _rows(highway.out / "train.csv"), _rows(rays.out / "train.csv")
    assert highway_rows and ray_rows
    assert "epsilon" in highway_rows[0]          # epsilon-greedy
    assert "epsilon" not in ray_rows[0]          # seed 001's softmax sampling has no epsilon
    assert sorted(p.name for p in highway.out.iterdir()) == [  # csv: nothing but the record
        "best.pt", "config.json", "eval.csv", "policy.pt", "state.pt", "train.csv"]


def test_a_logger_is_checked_and_a_missing_package_names_its_extra(tmp_path, capsys):
    assert main(["train", "braking", "--frames", "100", "--out", str(tmp_path / "a"), "run.logger=neptune"]) == 2
    assert "run.logger must be one of csv, tensorboard, wandb, mlflow, got 'neptune'" in capsys.readouterr().err
    if importlib.util.find_spec("wandb") is None:
        assert main(["train", "braking", "--frames", "100", "--logger", "wandb", "--out", str(tmp_path / "b")]) == 2
        assert "pip install -c constraints.txt -e '.[wandb]'" in capsys.readouterr().err


def test_tensorboard_gets_the_same_scalars_as_the_csv_record(tmp_path):
    pytest.importorskip("tensorboard", reason="tensorboard is optional: pip install -e '.[tensorboard]'")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out = tmp_path / "run"
    train("highway", "ddqn", 0, out, {**FAST, "run.frames": "300", "run.logger": "tensorboard"}, progress=False)
    events = EventAccumulator(str(out / "tensorboard" / "highway_ddqn_seed0"))
    events.Reload()
    logged = {e.step: e.value for e in events.Scalars("train/episode_return")}
    rows = _rows(out / "train.csv")
    assert len(logged) == len(rows) > 0
    for row in rows:
        assert logged[int(row["frames"])] == pytest.approx(float(row["episode_return"]))
