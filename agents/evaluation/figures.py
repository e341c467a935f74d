"""Matplotlib figures for PNG files: a headless figure, and saving it atomically."""

from __future__ import annotations

import io
from pathlib import Path

from mjdrive.files import write_bytes_atomically


def figure(width: float = 6.4, height: float = 4.0):
    """(pyplot, a new figure of ``width`` x ``height`` inches) on the headless Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt, plt.figure(figsize=(width, height), dpi=110)


def save(plt, figure, path: Path) -> None:
    """Write ``figure`` to ``path`` as PNG through a temporary name, and close it."""
    buffer = io.BytesIO()
    figure.tight_layout()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomically(path, buffer.getvalue())
