"""Films of trained policies: one loop for every task, with stand-in or random policies."""

import pytest

import mjdrive  # noqa: F401
from agents.film import film
from agents.learner.policies import Policy
from agents.registry import record
from agents.rules.supervisor import load_supervisor
from mjdrive.rollout import RolloutConfig
from mjdrive.video import read_video


@pytest.mark.render
def test_supervisor_film_shows_which_policy_acted(tmp_path, policy_file, brake_within):
    brake_within(60.0).save(tmp_path / "braking.pt")  # brakes whenever anything is in range
    policy_file("driving").save(tmp_path / "driving.pt")
    supervisor = load_supervisor(tmp_path / "braking.pt", tmp_path / "driving.pt")
    config = RolloutConfig(scene="town", route=0, seconds=1.0, out=str(tmp_path / "v.mp4"), width=320, height=180,
                           traffic=3, sensors=True)
    result = film(record("supervisor"), config, supervisor, progress=False)
    frames = read_video(tmp_path / "v.mp4")
    assert result["frames"] == len(frames) == 20
    assert frames.shape[1:] == (180, 320 + 180, 3)  # chase view and the sensor tiles
    head = result["overlays"][-1].splitlines()[0]
    assert head.startswith("t ") and "braking policy: brake" in head


def test_supervisor_film_needs_the_town(tmp_path, policy_file, brake_within):
    brake_within(5.0).save(tmp_path / "braking.pt")
    policy_file("driving").save(tmp_path / "driving.pt")
    supervisor = load_supervisor(tmp_path / "braking.pt", tmp_path / "driving.pt")
    with pytest.raises(ValueError, match="--scene town"):
        film(record("supervisor"), RolloutConfig(scene="highway", out=str(tmp_path / "v.mp4")), supervisor,
             progress=False)


@pytest.mark.render
def test_highway_film_draws_each_decisions_meta_action(tmp_path):
    from mjdrive.tasks import META_ACTIONS, task_config

    policy = Policy.uniform_random("highway", task_config("highway"))
    config = RolloutConfig(scene="highway", seconds=3.0, out=str(tmp_path / "h.mp4"), width=320, height=180,
                           traffic=40)
    result = film(record("highway"), config, policy, progress=False)
    frames = read_video(tmp_path / "h.mp4")
    assert result["frames"] == len(frames) == 30                 # 10 fps: the controllers' rate
    assert result["decisions"] == 3
    chosen = [text.splitlines()[1] for text in result["overlays"]]
    assert all(line.startswith("action: ") and line[len("action: "):] in META_ACTIONS for line in chosen)
    assert all(chosen[k] == chosen[k - k % 10] for k in range(30))  # a decision's ten frames show its action
    with pytest.raises(ValueError, match="--scene highway"):
        film(record("highway"), RolloutConfig(scene="town", out=str(tmp_path / "t.mp4")), policy, progress=False)
