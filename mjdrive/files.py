"""Writing files so that an interrupted run leaves nothing half-written.

Write to a temporary file in the destination's directory, then rename it over
the destination in one step (``os.replace`` is atomic on one filesystem).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def publish(temp: str | os.PathLike, path: str | os.PathLike) -> None:
    """Give ``temp`` the usual permissions of a new file and rename it onto ``path``.

    ``tempfile.mkstemp`` creates files readable by their owner only (0600);
    a finished video or scene file should be as readable as any other.
    """
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(temp, 0o666 & ~umask)
    os.replace(temp, path)


def write_bytes_atomically(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    handle, temp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    try:
        with os.fdopen(handle, "wb") as f:
            f.write(data)
        publish(temp, path)
    except BaseException:
        os.unlink(temp)
        raise


def write_text_atomically(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename."""
    write_bytes_atomically(path, text.encode("utf-8"))


def write_png(path: str | os.PathLike, rgb) -> None:
    """Write an RGB uint8 image (H, W, 3) as a PNG file, atomically."""
    import cv2  # local: only pictures need OpenCV here

    ok, encoded = cv2.imencode(".png", rgb[..., ::-1])
    if not ok:
        raise ValueError(f"could not encode an image of shape {rgb.shape} as PNG for {path}")
    write_bytes_atomically(path, encoded.tobytes())
