"""The supervisor at the wheel: the filmed rollout and its overlay, with stand-in policies."""

import pytest
from test_agents import brake_within, policy_file

import mjdrive  # noqa: F401
from agents.drive import film_supervisor, load_supervisor
from mjdrive.rollout import RolloutConfig
from mjdrive.video import read_video


@pytest.mark.render
def test_supervisor_rollout_films_which_policy_acted(tmp_path):
    brake_within(60.0).save(tmp_path / "braking.pt")  # brakes whenever anything is in range
    policy_file("driving").save(tmp_path / "driving.pt")
    supervisor = load_supervisor(tmp_path / "braking.pt", tmp_path / "driving.pt")
    config = RolloutConfig(scene="town", route=0, seconds=1.0, out=str(tmp_path / "v.mp4"), width=320, height=180,
                           traffic=3, sensors=True)
    result = film_supervisor(config, supervisor, progress=False)
    frames = read_video(tmp_path / "v.mp4")
    assert result["frames"] == len(frames) == 20
    assert frames.shape[1:] == (180, 320 + 180, 3)  # chase view and the sensor tiles
    assert result["lines"][-1].startswith("t ") and "braking policy: brake" in result["lines"][-1]


def test_supervisor_rollout_needs_the_town(tmp_path):
    brake_within(5.0).save(tmp_path / "braking.pt")
    policy_file("driving").save(tmp_path / "driving.pt")
    supervisor = load_supervisor(tmp_path / "braking.pt", tmp_path / "driving.pt")
    with pytest.raises(ValueError, match="--scene town"):
        film_supervisor(RolloutConfig(scene="highway", out=str(tmp_path / "v.mp4")), supervisor, progress=False)


@pytest.mark.render
def test_highway_film_draws_each_decisions_meta_action(tmp_path):
    from agents.film import film_highway
    from agents.highway_eval import HighwayPolicy
    from agents.safety import SafetyLayerConfig
    from mjdrive.tasks import META_ACTIONS

    policy = HighwayPolicy.load("highway", random=True)
    config = RolloutConfig(scene="highway", seconds=3.0, out=str(tmp_path / "h.mp4"), width=320, height=180,
                           traffic=40)
    result = film_highway(config, policy, SafetyLayerConfig(enabled=True), progress=False)
    frames = read_video(tmp_path / "h.mp4")
    assert result["frames"] == len(frames) == 30                 # 10 fps: the controllers' rate
    assert result["decisions"] == 3 and len(result["lines"]) == 3
    assert all(line.split(": ")[1].split("  ")[0] in META_ACTIONS for line in result["lines"])
    with pytest.raises(ValueError, match="--scene highway"):
        film_highway(RolloutConfig(scene="town", out=str(tmp_path / "t.mp4")), policy, progress=False)
