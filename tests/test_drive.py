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
