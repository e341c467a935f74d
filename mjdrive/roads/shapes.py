"""Flat shapes on the ground that a road layout is drawn with and queried against.

The same shapes become MuJoCo geoms in the scene builder and answer
"is this point on the road?" here, so what is drawn is what is computed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.roads.geometry import Path


@dataclass(frozen=True)
class Rect:
    """A rectangle on the ground: centre (m), yaw (rad), length along yaw and width (m)."""

    x: float
    y: float
    yaw: float
    length: float
    width: float

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Whether each point (shape (N, 2)) lies inside; returns (N,) bool."""
        dx = xy[:, 0] - self.x
        dy = xy[:, 1] - self.y
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        along = c * dx + s * dy
        across = -s * dx + c * dy
        return (np.abs(along) <= 0.5 * self.length) & (np.abs(across) <= 0.5 * self.width)


@dataclass(frozen=True)
class Disc:
    """A disc on the ground: centre and radius (m)."""

    x: float
    y: float
    radius: float

    def contains(self, xy: np.ndarray) -> np.ndarray:
        return np.hypot(xy[:, 0] - self.x, xy[:, 1] - self.y) <= self.radius


@dataclass(frozen=True)
class Strip:
    """The band between lateral offsets ``-right`` and ``+left`` (m) of a path."""

    path: Path
    left: float
    right: float

    def contains(self, xy: np.ndarray) -> np.ndarray:
        s, d, dist = self.path.project(xy)
        inside_ends = (dist - np.abs(d) <= 1e-6)  # foot is not clamped at an end
        return inside_ends & (d <= self.left) & (d >= -self.right)

    def pieces(self, max_length: float) -> list[Rect]:
        """Rectangles that tile the strip: one per line, chords of at most ``max_length`` on arcs.

        Chords on arcs are lengthened slightly so their outer corners overlap
        rather than leave wedge-shaped gaps.
        """
        rects = []
        centre_offset = 0.5 * (self.left - self.right)
        width = self.left + self.right
        for seg in self.path.segments:
            one = Path([seg])
            count = 1 if seg.curvature == 0 else max(1, int(np.ceil(seg.length / max_length)))
            edges = np.linspace(0.0, seg.length, count + 1)
            mids = 0.5 * (edges[:-1] + edges[1:])
            centres = one.frame_at(mids, np.full(len(mids), centre_offset))
            headings = one.heading(mids)
            piece = seg.length / count * (1.0 - seg.curvature * centre_offset)
            overlap = abs(seg.curvature) * piece * 0.5 * width
            for (x, y), h in zip(centres, headings):
                rects.append(Rect(float(x), float(y), float(h), piece + overlap, width))
        return rects


Shape = Rect | Disc | Strip


def inside_any(shapes, xy: np.ndarray) -> np.ndarray:
    """Whether each point (N, 2) lies inside at least one of ``shapes``; (N,) bool."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(shapes) == 1:
        return shapes[0].contains(xy)
    result = np.zeros(len(xy), dtype=bool)
    for shape in shapes:
        result |= shape.contains(xy)
    return result
