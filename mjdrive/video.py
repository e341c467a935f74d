"""Write and read MP4 videos of RGB frames.

:class:`VideoWriter` encodes H.264 (libx264, pixel format yuv420p) through
PyAV, which plays in browsers, Jupyter notebooks and VLC. If PyAV cannot be
imported or has no libx264 encoder, it falls back to OpenCV's ``mp4v`` codec
(MPEG-4 Part 2) and warns once that the file may not play in browsers.

Writes are atomic: frames go to a hidden temporary file next to the target,
``.<stem>.<random>.partial<suffix>``, which is renamed onto the target only
when :meth:`VideoWriter.close` succeeds. An error inside the ``with`` block,
or :meth:`VideoWriter.abort`, deletes the temporary file, so an interrupted
run leaves neither a half-written video nor a stray temporary file (and an
existing file at the target is left untouched).

Missing parent directories of the target are created (like ``mkdir -p``);
a path whose parent cannot be created or written (for example because a
component is a regular file) raises :class:`OSError` naming the path, in the
constructor, before any frame is rendered.

Frames are ``numpy.uint8`` arrays of shape ``(height, width, 3)`` in RGB
order. Sizes are in pixels, frame rates in frames per second.
"""

from __future__ import annotations

import errno
import math
import os
import tempfile
import warnings
import weakref
from fractions import Fraction
from pathlib import Path
from types import ModuleType

import numpy as np

from mjdrive.files import publish

__all__ = ["VideoWriter", "read_video", "BACKEND_PYAV", "BACKEND_OPENCV"]

BACKEND_PYAV = "pyav-h264"
BACKEND_OPENCV = "opencv-mp4v"

DEFAULT_CRF = 21
"""libx264 constant rate factor: 0 is lossless, 51 worst; 18-23 looks good."""

_FALLBACK_WARNED = False


# --------------------------------------------------------------------------
# Backend selection
# --------------------------------------------------------------------------


def _load_pyav() -> ModuleType | None:
    """Return the ``av`` module if it imports and has a libx264 encoder."""
    try:
        import av
    except ImportError:
        return None
    try:
        av.codec.Codec("libx264", "w")
    except Exception:  # av raises UnknownCodecError / ValueError by version
        return None
    return av


def _warn_fallback_once() -> None:
    """Warn, once per process, that videos fall back to OpenCV's mp4v."""
    global _FALLBACK_WARNED
    if _FALLBACK_WARNED:
        return
    _FALLBACK_WARNED = True
    warnings.warn(
        "PyAV with the libx264 encoder is unavailable; writing videos with "
        "OpenCV's 'mp4v' codec instead. These files may not play in web "
        "browsers or notebooks; install PyAV ('pip install av') for H.264.",
        RuntimeWarning,
        stacklevel=4,  # point at the code that called VideoWriter(...)
    )


# --------------------------------------------------------------------------
# Argument checks
# --------------------------------------------------------------------------


def _check_size(size: tuple[int, int]) -> tuple[int, int]:
    """Return ``(width, height)`` as ints, or raise ValueError."""
    try:
        width, height = size
    except (TypeError, ValueError):
        raise ValueError(
            f"size must be (width, height) in pixels, got {size!r}"
        ) from None
    if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool)
               for v in (width, height)):
        raise ValueError(
            f"size must be two integers (width, height), got {size!r}"
        )
    width, height = int(width), int(height)
    if width <= 0 or height <= 0:
        raise ValueError(
            f"size (width, height) must be positive, got ({width}, {height})"
        )
    if width % 2 or height % 2:
        raise ValueError(
            "yuv420p video needs even width and height, got size "
            f"(width, height) = ({width}, {height}); crop or pad the frames "
            f"to e.g. ({width + width % 2}, {height + height % 2})"
        )
    return width, height


def _check_fps(fps: float) -> Fraction:
    """Return the frame rate as a Fraction (e.g. 30000/1001), or raise."""
    try:
        value = float(fps)
    except (TypeError, ValueError):
        raise ValueError(f"fps must be a number, got {fps!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"fps must be positive and finite, got {fps!r}")
    return Fraction(value).limit_denominator(1001)


def _non_directory_ancestor(directory: Path) -> Path | None:
    """The nearest existing ancestor of ``directory`` if it is not a directory."""
    for candidate in (directory, *directory.parents):
        if candidate.exists():
            return None if candidate.is_dir() else candidate
    return None


def _prepare_temp(path: Path) -> Path:
    """Create the parent of ``path`` and an empty temporary file beside it.

    Raises OSError (its subclass follows the errno, e.g. NotADirectoryError,
    PermissionError) with a message naming ``path``.
    """
    if path.is_dir():
        raise IsADirectoryError(
            errno.EISDIR, f"cannot write video to {path}: it is a directory"
        )
    if not path.suffix:
        raise ValueError(
            f"video path {path} has no extension; use e.g. '{path}.mp4'"
        )
    blocker = _non_directory_ancestor(path.parent)
    if blocker is not None:
        raise NotADirectoryError(
            errno.ENOTDIR,
            f"cannot write video to {path}: {blocker} is not a directory",
        )
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.stem}.", suffix=f".partial{path.suffix}"
        )
    except OSError as err:
        raise OSError(
            err.errno,
            f"cannot write video to {path}: output directory {path.parent} "
            f"cannot be created or written ({err.strerror})",
        ) from err
    os.close(fd)
    return Path(tmp)


# --------------------------------------------------------------------------
# Backends: write(frame, index), finish() (valid file), discard() (no-throw)
# --------------------------------------------------------------------------


class _PyAVBackend:
    """H.264 / yuv420p encoder muxing into the container named by the suffix."""

    def __init__(self, av: ModuleType, tmp: Path, fps: Fraction,
                 width: int, height: int, crf: int, target: Path):
        self._av = av
        options = {}
        if tmp.suffix.lower() in (".mp4", ".mov", ".m4v"):
            options["movflags"] = "+faststart"  # moov atom first: streamable
        try:
            self._container = av.open(str(tmp), mode="w", options=options)
        except ValueError as err:  # "Could not determine output format"
            raise ValueError(
                f"cannot write video to {target}: FFmpeg has no container for "
                f"the extension {target.suffix!r} ({err}); use '.mp4'"
            ) from err
        try:
            stream = self._container.add_stream("libx264", rate=fps)
            stream.width, stream.height = width, height
            stream.pix_fmt = "yuv420p"
            stream.options = {"crf": str(crf), "preset": "medium"}
        except Exception:
            self._container.close()
            raise
        self._stream = stream

    def write(self, frame: np.ndarray, index: int) -> None:
        video_frame = self._av.VideoFrame.from_ndarray(frame, format="rgb24")
        video_frame.pts = index
        self._container.mux(self._stream.encode(video_frame))

    def finish(self) -> None:
        """Flush the encoder and write the trailer."""
        self._container.mux(self._stream.encode(None))
        self._container.close()

    def discard(self) -> None:
        """Release the file without caring whether it is valid."""
        try:
            self._container.close()
        except Exception:
            pass


class _OpenCVBackend:
    """MPEG-4 Part 2 ('mp4v') writer through cv2.VideoWriter."""

    def __init__(self, tmp: Path, fps: Fraction, width: int, height: int,
                 target: Path):
        import cv2

        self._cv2 = cv2
        fourcc = cv2.VideoWriter_fourcc(*"mp4v")
        self._writer = cv2.VideoWriter(str(tmp), fourcc, float(fps), (width, height))
        if not self._writer.isOpened():
            raise ValueError(
                f"cannot write video to {target}: OpenCV cannot open an 'mp4v' "
                f"writer for the extension {target.suffix!r}; use '.mp4'"
            )

    def write(self, frame: np.ndarray, index: int) -> None:
        self._writer.write(self._cv2.cvtColor(frame, self._cv2.COLOR_RGB2BGR))

    def finish(self) -> None:
        self._writer.release()

    def discard(self) -> None:
        self._writer.release()


# --------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------


class VideoWriter:
    """Atomically write RGB frames to an H.264 MP4 (or mp4v as a fallback).

    Args:
        path: output file; its extension picks the container (``.mp4``
            recommended). Missing parent directories are created.
        fps: frame rate in frames per second (> 0; e.g. 30 or 30000/1001).
        size: ``(width, height)`` of every frame in pixels; both must be even
            (a yuv420p requirement), odd sizes raise ValueError.
        crf: libx264 quality, 0 (lossless) .. 51 (worst); ignored by the
            OpenCV fallback.

    Attributes:
        path: the final output path.
        fps: the frame rate as a Fraction.
        width, height: frame size in pixels.
        backend: ``"pyav-h264"`` or ``"opencv-mp4v"``.
        frames_written: number of frames accepted by :meth:`write`.

    Use as a context manager: the file appears at ``path`` only when the
    ``with`` block finishes without an exception.

    Raises:
        ValueError: bad fps, size or crf, or a path whose extension names no
            container the backend can write (use ``.mp4``).
        OSError: the output directory cannot be created or written (the
            message names the path); raised before any frame is written.
    """

    def __init__(self, path: str | os.PathLike, fps: float,
                 size: tuple[int, int], *, crf: int = DEFAULT_CRF):
        self.path = Path(path)
        self.fps = _check_fps(fps)
        self.width, self.height = _check_size(size)
        if not isinstance(crf, (int, np.integer)) or not 0 <= crf <= 51:
            raise ValueError(f"crf must be an integer in [0, 51], got {crf!r}")
        self.frames_written = 0
        self._closed = False
        self._tmp = _prepare_temp(self.path)
        try:
            self._backend, self.backend = self._open_backend(int(crf))
        except BaseException:
            self._tmp.unlink(missing_ok=True)
            raise
        # Deletes the temporary file if the writer is dropped or the
        # interpreter exits without close(); abort() calls it, close() detaches it.
        self._discard = weakref.finalize(self, _discard, self._backend, self._tmp)

    def _open_backend(self, crf: int):
        size = (self.width, self.height)
        av = _load_pyav()
        if av is not None:
            backend = _PyAVBackend(av, self._tmp, self.fps, *size, crf, self.path)
            return backend, BACKEND_PYAV
        _warn_fallback_once()
        return _OpenCVBackend(self._tmp, self.fps, *size, self.path), BACKEND_OPENCV

    @property
    def temp_path(self) -> Path:
        """The hidden file frames are written to until :meth:`close`."""
        return self._tmp

    @property
    def closed(self) -> bool:
        """True once :meth:`close` or :meth:`abort` has run."""
        return self._closed

    def _check_frame(self, frame) -> np.ndarray:
        """Return ``frame`` as a C-contiguous uint8 (H, W, 3) array or raise."""
        array = np.asarray(frame)
        expected = (self.height, self.width, 3)
        if array.shape != expected or array.dtype != np.uint8:
            raise ValueError(
                f"expected an RGB frame of shape {expected} (height, width, 3) "
                f"and dtype uint8, got shape {array.shape} and dtype {array.dtype}"
            )
        return np.ascontiguousarray(array)

    def write(self, frame: np.ndarray) -> None:
        """Append one RGB uint8 frame of shape ``(height, width, 3)``.

        A frame of the wrong shape or dtype raises ValueError and is not
        written (the video stays usable). An encoder error aborts the video.
        """
        if self._closed:
            raise RuntimeError(f"VideoWriter for {self.path} is already closed")
        array = self._check_frame(frame)
        try:
            self._backend.write(array, self.frames_written)
        except BaseException:
            self.abort()
            raise
        self.frames_written += 1

    def close(self) -> None:
        """Finish the file and move it onto :attr:`path`. Idempotent.

        If no frame was written (an empty MP4 is not a valid video) or
        finishing fails, the temporary file is deleted and RuntimeError (or
        the backend's error) propagates; :attr:`path` is then left as it was.
        """
        if self._closed:
            return
        if self.frames_written == 0:
            self.abort()
            raise RuntimeError(
                f"no frames were written to the video {self.path}; it was not created"
            )
        self._closed = True
        try:
            self._backend.finish()
            publish(self._tmp, self.path)
        except BaseException:
            self._discard()
            raise
        self._discard.detach()

    def abort(self) -> None:
        """Stop writing and delete the temporary file; :attr:`path` is untouched."""
        self._closed = True
        self._discard()  # runs at most once

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return (f"VideoWriter({str(self.path)!r}, fps={self.fps}, "
                f"size=({self.width}, {self.height}), backend={self.backend!r}, "
                f"frames_written={self.frames_written}, {state})")


def _discard(backend, tmp: Path) -> None:
    """Release ``backend`` and delete ``tmp``; never leaves the file behind."""
    try:
        backend.discard()
    finally:
        tmp.unlink(missing_ok=True)


def read_video(path: str | os.PathLike) -> np.ndarray:
    """Decode a video into an array of RGB frames.

    Args:
        path: a video file (any format FFmpeg or OpenCV can read).

    Returns:
        ``numpy.uint8`` array of shape ``(frames, height, width, 3)``, RGB.
        Decoded with PyAV if it imports, else with OpenCV.

    Raises:
        FileNotFoundError: ``path`` does not exist.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no video file at {path}")
    try:
        import av
    except ImportError:
        return _read_opencv(path)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
        shape = (stream.codec_context.height, stream.codec_context.width, 3)
    return _stack(frames, shape)


def _read_opencv(path: Path) -> np.ndarray:
    """OpenCV fallback for :func:`read_video`."""
    import cv2

    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise OSError(f"OpenCV cannot open video {path}")
    frames = []
    try:
        while True:
            ok, bgr = capture.read()
            if not ok:
                break
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        shape = (int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)),
                 int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)), 3)
    finally:
        capture.release()
    return _stack(frames, shape)


def _stack(frames: list[np.ndarray], shape: tuple[int, int, int]) -> np.ndarray:
    """Stack frames into (N, H, W, 3); an empty video gives (0, H, W, 3)."""
    if not frames:
        return np.empty((0, *shape), dtype=np.uint8)
    return np.stack(frames).astype(np.uint8, copy=False)
