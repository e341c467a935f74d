"""``mjdrive rollout``: a real video, a summary, and clean failures."""

import numpy as np
import pytest

import mjdrive  # noqa: F401
from agents.cli import main
from mjdrive.rollout import RolloutConfig, run_rollout
from mjdrive.video import read_video

pytestmark = pytest.mark.render


def test_rollout_writes_the_requested_frames_and_they_show_a_scene(tmp_path):
    out = tmp_path / "town.mp4"
    config = RolloutConfig(scene="town", route=1, seconds=3.0, out=str(out), width=160, height=96, fps=10)
    summary = run_rollout(config, progress=False)
    frames = read_video(out)
    assert frames.shape == (30, 96, 160, 3)
    assert summary.frames == 30
    # Not blank: each frame has structure (sky, road, buildings), and the view moves.
    assert (frames.reshape(30, -1).std(axis=1) > 20).all()
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 2
    assert summary.distance > 5.0 and summary.mean_abs_d < 0.3 and summary.collisions == 0
    assert list(tmp_path.iterdir()) == [out]


@pytest.mark.parametrize("args, message", [
    (["--scene", "moon"], "scene must be one of ['highway', 'town']"),
    (["--route", "7"], "route must be an integer in [0, 6]"),
    (["--size", "161x96"], "width must be an even number"),
    (["--seconds", "nan"], "seconds must be in (0, 3600]"),
    (["--fps", "60"], "fps must be in [1, 20]"),
    (["--ground-truth"], "it needs sensors"),
    (["--seconds", "0.2", "--fps", "2"], "must give at least one frame"),
])
def test_bad_arguments_fail_clearly_and_leave_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "v.mp4"
    assert main(["rollout", "--seconds", "1", "--size", "64x48", "--out", str(out), *args]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_fails_before_rendering(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["rollout", "--seconds", "1", "--size", "64x48", "--out", str(blocker / "v.mp4")]) == 2
    assert "is not a directory" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_interrupted_rollout_leaves_no_partial_file(tmp_path, monkeypatch):
    out = tmp_path / "v.mp4"
    calls = {"n": 0}
    from mjdrive import world as world_module

    original = world_module.World.step

    def step_then_interrupt(self, controls):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt
        original(self, controls)

    monkeypatch.setattr(world_module.World, "step", step_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        run_rollout(RolloutConfig(seconds=2.0, out=str(out), width=64, height=48), progress=False)
    assert list(tmp_path.iterdir()) == []


def test_sensor_rollout_tiles_the_sensor_panels_beside_the_chase_view(tmp_path):
    out = tmp_path / "sensors.mp4"
    run_rollout(RolloutConfig(seconds=1.0, out=str(out), width=160, height=96, fps=10, sensors=True),
                progress=False)
    frames = read_video(out)
    assert frames.shape == (10, 96, 160 + 96, 3)
    panels = frames[:, :, 160:]
    # The segmentation panel (top left of the grid) shows the road's purple (128, 64, 128).
    segmentation = panels[:, 20:48, :48].reshape(-1, 3).astype(int)
    assert (np.abs(segmentation - [128, 64, 128]).sum(axis=1) < 60).mean() > 0.1
    assert out.stat().st_mode & 0o044  # readable by others, like any new file (umask 022)


def test_rollouts_with_traffic_in_both_scenes_do_not_crash_the_ego(tmp_path):
    for scene, extra in (("town", dict(traffic=10, pedestrians=10)), ("highway", dict(traffic=20))):
        out = tmp_path / f"{scene}.mp4"
        summary = run_rollout(RolloutConfig(scene=scene, seconds=4.0, out=str(out), width=96, height=64,
                                            fps=5, **extra), progress=False)
        assert read_video(out).shape[0] == 20
        assert summary.collisions == 0 and summary.distance > 5.0
