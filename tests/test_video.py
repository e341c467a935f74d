"""Tests for mjdrive.video: H.264 encoding, content, atomicity, validation, fallback."""

from __future__ import annotations

import gc
import os
import sys
import warnings

import av
import numpy as np
import pytest

from mjdrive import video
from mjdrive.video import BACKEND_OPENCV, BACKEND_PYAV, VideoWriter, read_video

WIDTH, HEIGHT = 64, 48
COLOURS = np.array(
    [[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 0],
     [0, 255, 255], [255, 0, 255], [128, 128, 128], [30, 60, 90]],
    dtype=np.uint8,
)


def solid_frames(colours=COLOURS, width=WIDTH, height=HEIGHT) -> np.ndarray:
    """(N, H, W, 3) uint8 frames, frame i filled with colours[i]."""
    return np.broadcast_to(colours[:, None, None, :], (len(colours), height, width, 3)).copy()


def write_all(path, frames, fps=30) -> VideoWriter:
    with VideoWriter(path, fps, (frames.shape[2], frames.shape[1])) as writer:
        for frame in frames:
            writer.write(frame)
    return writer


@pytest.fixture
def no_pyav(monkeypatch):
    """Make `import av` fail inside mjdrive.video and re-arm the one-time warning."""
    monkeypatch.setitem(sys.modules, "av", None)
    monkeypatch.setattr(video, "_FALLBACK_WARNED", False)


# --- encoding -----------------------------------------------------------


def test_decodes_to_requested_frame_count_and_size(tmp_path):
    path = tmp_path / "out.mp4"
    writer = write_all(path, solid_frames())
    assert writer.backend == BACKEND_PYAV
    assert writer.frames_written == len(COLOURS)
    decoded = read_video(path)
    assert decoded.dtype == np.uint8
    assert decoded.shape == (len(COLOURS), HEIGHT, WIDTH, 3)


def test_stream_is_h264_yuv420p_at_requested_rate(tmp_path):
    path = tmp_path / "out.mp4"
    write_all(path, solid_frames(), fps=25)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        assert stream.codec_context.pix_fmt == "yuv420p"
        assert (stream.codec_context.width, stream.codec_context.height) == (WIDTH, HEIGHT)
        assert stream.average_rate == 25


def test_mp4_has_faststart_moov_before_mdat(tmp_path):
    path = tmp_path / "out.mp4"
    write_all(path, solid_frames())
    data = path.read_bytes()
    assert 0 <= data.find(b"moov") < data.find(b"mdat")


def test_solid_colours_survive(tmp_path):
    path = tmp_path / "out.mp4"
    write_all(path, solid_frames())
    means = read_video(path).reshape(len(COLOURS), -1, 3).mean(axis=1)
    np.testing.assert_allclose(means, COLOURS, atol=6)


def test_gradient_survives(tmp_path):
    ramp = np.linspace(0, 255, WIDTH).astype(np.uint8)  # left dark, right bright
    frame = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
    frame[..., 0] = ramp[None, :]
    frame[..., 2] = 255 - ramp[None, :]
    path = tmp_path / "grad.mp4"
    write_all(path, np.stack([frame] * 4))
    decoded = read_video(path).astype(float)
    error = np.abs(decoded - frame)  # chroma is subsampled 2x2: allow edge blur
    assert error.mean() < 3
    assert np.percentile(error, 99) <= 12
    column_means = decoded.mean(axis=(0, 1))  # (W, 3)
    assert np.corrcoef(column_means[:, 0], ramp)[0, 1] > 0.99
    assert np.corrcoef(column_means[:, 2], 255 - ramp.astype(float))[0, 1] > 0.99


def test_non_contiguous_frames_are_accepted(tmp_path):
    big = solid_frames(width=2 * WIDTH)
    path = tmp_path / "strided.mp4"
    with VideoWriter(path, 30, (WIDTH, HEIGHT)) as writer:
        for frame in big:
            writer.write(frame[:, ::2])
    assert read_video(path).shape[0] == len(COLOURS)


# --- atomic writes and paths -------------------------------------------------


def test_only_temp_file_exists_until_close(tmp_path):
    path = tmp_path / "out.mp4"
    writer = VideoWriter(path, 30, (WIDTH, HEIGHT))
    writer.write(solid_frames()[0])
    assert not path.exists()
    assert writer.temp_path.exists() and writer.temp_path.parent == tmp_path
    assert writer.temp_path.name.startswith(".out.")
    assert writer.temp_path.name.endswith(".partial.mp4")
    writer.close()
    writer.close()  # idempotent
    assert [p.name for p in tmp_path.iterdir()] == ["out.mp4"]


def test_exception_in_with_block_leaves_nothing(tmp_path):
    path = tmp_path / "out.mp4"
    with pytest.raises(KeyError):
        with VideoWriter(path, 30, (WIDTH, HEIGHT)) as writer:
            writer.write(solid_frames()[0])
            raise KeyError("simulated crash mid-episode")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_existing_target(tmp_path):
    path = tmp_path / "out.mp4"
    path.write_bytes(b"previous video")
    with pytest.raises(RuntimeError):
        with VideoWriter(path, 30, (WIDTH, HEIGHT)) as writer:
            writer.write(solid_frames()[0])
            raise RuntimeError("boom")
    assert path.read_bytes() == b"previous video"
    assert [p.name for p in tmp_path.iterdir()] == ["out.mp4"]


def test_successful_write_replaces_existing_target(tmp_path):
    path = tmp_path / "out.mp4"
    path.write_bytes(b"previous video")
    write_all(path, solid_frames())
    assert read_video(path).shape[0] == len(COLOURS)


def test_abort_deletes_temp_and_blocks_writes(tmp_path):
    writer = VideoWriter(tmp_path / "out.mp4", 30, (WIDTH, HEIGHT))
    writer.write(solid_frames()[0])
    writer.abort()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError, match="closed"):
        writer.write(solid_frames()[0])
    writer.close()  # no-op after abort, does not resurrect the file
    assert list(tmp_path.iterdir()) == []


def test_closing_with_no_frames_raises_and_leaves_nothing(tmp_path):
    path = tmp_path / "empty.mp4"
    with pytest.raises(RuntimeError, match="no frames"):
        with VideoWriter(path, 30, (WIDTH, HEIGHT)):
            pass
    assert list(tmp_path.iterdir()) == []


def test_missing_parent_directories_are_created(tmp_path):
    path = tmp_path / "runs" / "ep1" / "out.mp4"
    write_all(path, solid_frames())
    assert read_video(path).shape[0] == len(COLOURS)


def test_parent_is_a_file_fails_in_constructor(tmp_path):
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("x")
    path = blocker / "sub" / "out.mp4"
    with pytest.raises(NotADirectoryError, match=r"out\.mp4.*not_a_dir is not a directory"):
        VideoWriter(path, 30, (WIDTH, HEIGHT))
    assert [p.name for p in tmp_path.iterdir()] == ["not_a_dir"]


def test_target_is_a_directory_fails(tmp_path):
    (tmp_path / "out.mp4").mkdir()
    with pytest.raises(IsADirectoryError, match="out.mp4"):
        VideoWriter(tmp_path / "out.mp4", 30, (WIDTH, HEIGHT))


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root ignores directory permissions")
def test_read_only_directory_fails_in_constructor(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    try:
        with pytest.raises(PermissionError, match="locked"):
            VideoWriter(locked / "out.mp4", 30, (WIDTH, HEIGHT))
    finally:
        locked.chmod(0o700)


def test_writer_dropped_without_close_deletes_temp(tmp_path):
    writer = VideoWriter(tmp_path / "out.mp4", 30, (WIDTH, HEIGHT))
    writer.write(solid_frames()[0])
    del writer
    gc.collect()
    assert list(tmp_path.iterdir()) == []


def test_unknown_extension_is_rejected_naming_path(tmp_path):
    with pytest.raises(ValueError, match=r"out\.xyz"):
        VideoWriter(tmp_path / "out.xyz", 30, (WIDTH, HEIGHT))
    assert list(tmp_path.iterdir()) == []


def test_path_without_extension_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="extension"):
        VideoWriter(tmp_path / "out", 30, (WIDTH, HEIGHT))


# --- validation ----------------------------------------------------------------


@pytest.mark.parametrize("size", [(63, 48), (64, 47), (1, 1)])
def test_odd_size_is_rejected_before_any_file(tmp_path, size):
    with pytest.raises(ValueError, match=r"even width and height.*\(%d, %d\)" % size):
        VideoWriter(tmp_path / "out.mp4", 30, size)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("size", [(0, 48), (-2, 48), (64,), "64x48", (64.0, 48)])
def test_bad_size_is_rejected(tmp_path, size):
    with pytest.raises(ValueError, match="size"):
        VideoWriter(tmp_path / "out.mp4", 30, size)


@pytest.mark.parametrize("fps", [0, -30, float("nan"), float("inf"), "fast"])
def test_bad_fps_is_rejected(tmp_path, fps):
    with pytest.raises(ValueError, match="fps"):
        VideoWriter(tmp_path / "out.mp4", fps, (WIDTH, HEIGHT))
    assert list(tmp_path.iterdir()) == []


def test_fractional_fps(tmp_path):
    path = tmp_path / "ntsc.mp4"
    writer = write_all(path, solid_frames(), fps=30000 / 1001)
    assert writer.fps == pytest.approx(29.97, abs=1e-2)
    with av.open(str(path)) as container:
        assert float(container.streams.video[0].average_rate) == pytest.approx(29.97, abs=1e-2)


@pytest.mark.parametrize(
    "frame, got",
    [
        (np.zeros((HEIGHT, WIDTH, 3), np.float32), "dtype float32"),
        (np.zeros((HEIGHT, WIDTH, 3), np.uint16), "dtype uint16"),
        (np.zeros((WIDTH, HEIGHT, 3), np.uint8), r"shape \(64, 48, 3\)"),
        (np.zeros((HEIGHT, WIDTH, 4), np.uint8), r"shape \(48, 64, 4\)"),
        (np.zeros((HEIGHT, WIDTH), np.uint8), r"shape \(48, 64\)"),
    ],
)
def test_wrong_frame_is_rejected_naming_expected_and_got(tmp_path, frame, got):
    with VideoWriter(tmp_path / "out.mp4", 30, (WIDTH, HEIGHT)) as writer:
        with pytest.raises(ValueError, match=r"shape \(48, 64, 3\).*uint8") as info:
            writer.write(frame)
        assert info.match(got)
        writer.write(solid_frames()[0])  # a bad frame does not spoil the video
    assert writer.frames_written == 1
    assert read_video(tmp_path / "out.mp4").shape == (1, HEIGHT, WIDTH, 3)


# --- OpenCV fallback ---------------------------------------------------------------


def test_opencv_fallback_when_pyav_missing(tmp_path, no_pyav):
    path = tmp_path / "cv.mp4"
    with pytest.warns(RuntimeWarning, match="browsers"):
        writer = write_all(path, solid_frames())
    assert writer.backend == BACKEND_OPENCV
    assert [p.name for p in tmp_path.iterdir()] == ["cv.mp4"]
    decoded = read_video(path)  # decoded by OpenCV: `import av` still fails
    assert decoded.shape == (len(COLOURS), HEIGHT, WIDTH, 3)
    means = decoded.reshape(len(COLOURS), -1, 3).mean(axis=1)
    np.testing.assert_allclose(means, COLOURS, atol=12)


def test_opencv_fallback_when_libx264_missing(tmp_path, monkeypatch):
    monkeypatch.setattr(video, "_FALLBACK_WARNED", False)

    def no_encoder(name, mode="r"):
        raise av.codec.codec.UnknownCodecError(name)

    monkeypatch.setattr(av.codec, "Codec", no_encoder)
    with pytest.warns(RuntimeWarning, match="mp4v"):
        writer = write_all(tmp_path / "cv.mp4", solid_frames())
    assert writer.backend == BACKEND_OPENCV
    monkeypatch.undo()
    with av.open(str(tmp_path / "cv.mp4")) as container:
        assert container.streams.video[0].codec_context.name == "mpeg4"
    assert read_video(tmp_path / "cv.mp4").shape[0] == len(COLOURS)


def test_fallback_warns_only_once(tmp_path, no_pyav):
    with pytest.warns(RuntimeWarning):
        write_all(tmp_path / "a.mp4", solid_frames())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_all(tmp_path / "b.mp4", solid_frames())


def test_fallback_aborts_cleanly(tmp_path, no_pyav):
    with pytest.warns(RuntimeWarning), pytest.raises(KeyError):
        with VideoWriter(tmp_path / "cv.mp4", 30, (WIDTH, HEIGHT)) as writer:
            writer.write(solid_frames()[0])
            raise KeyError("crash")
    assert list(tmp_path.iterdir()) == []


def test_read_video_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.mp4"):
        read_video(tmp_path / "nope.mp4")
