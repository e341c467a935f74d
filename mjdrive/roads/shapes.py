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


class ShapeSet:
    """A fixed collection of shapes, tested against many points in a few numpy operations.

    Rectangles and discs are packed into arrays and tested all at once, with the
    same arithmetic as their ``contains`` (so the answers are identical); other
    shapes (strips) are tested one by one. The town's road and raised areas are
    ~80 rectangles and discs, which one-by-one tests would cost ~80 Python calls
    per query.
    """

    def __init__(self, shapes):
        rects = [shape for shape in shapes if isinstance(shape, Rect)]
        discs = [shape for shape in shapes if isinstance(shape, Disc)]
        self.others = [shape for shape in shapes if not isinstance(shape, (Rect, Disc))]
        # Per rectangle, shape (R,): centre (m), cos and sin of the yaw (as Rect.contains
        # computes them), half length and half width (m).
        self.rect_x = np.array([r.x for r in rects], dtype=float)
        self.rect_y = np.array([r.y for r in rects], dtype=float)
        self.rect_cos = np.array([np.cos(r.yaw) for r in rects], dtype=float)
        self.rect_sin = np.array([np.sin(r.yaw) for r in rects], dtype=float)
        self.rect_half_length = np.array([0.5 * r.length for r in rects], dtype=float)
        self.rect_half_width = np.array([0.5 * r.width for r in rects], dtype=float)
        # Per disc, shape (D,): centre and radius (m).
        self.disc_x = np.array([d.x for d in discs], dtype=float)
        self.disc_y = np.array([d.y for d in discs], dtype=float)
        self.disc_radius = np.array([d.radius for d in discs], dtype=float)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Whether each point (shape (N, 2), m) lies inside at least one shape; (N,) bool."""
        result = np.zeros(len(xy), dtype=bool)
        if len(xy) == 0:
            return result
        x, y = xy[:, 0:1], xy[:, 1:2]  # (N, 1), against (R,) or (D,) shapes
        if len(self.rect_x):
            dx, dy = x - self.rect_x, y - self.rect_y
            along = self.rect_cos * dx + self.rect_sin * dy
            across = -self.rect_sin * dx + self.rect_cos * dy
            inside = (np.abs(along) <= self.rect_half_length) & (np.abs(across) <= self.rect_half_width)
            result |= inside.any(axis=1)
        if len(self.disc_x):
            result |= (np.hypot(x - self.disc_x, y - self.disc_y) <= self.disc_radius).any(axis=1)
        for shape in self.others:
            result |= shape.contains(xy)
        return result


# Packed sets of the shape tuples queried so far, by the tuple's id. Each entry keeps
# its tuple alive, so no other tuple can take that id while the entry stands. A layout's
# tuples are few and live as long as the layout: the bound only stops a stream of
# throwaway tuples from growing the cache.
_SETS: dict[int, tuple[tuple, ShapeSet]] = {}
_MAX_SETS = 64


def shape_set(shapes) -> ShapeSet:
    """The :class:`ShapeSet` of ``shapes``: cached for a tuple (its shapes are frozen), new for a list."""
    if not isinstance(shapes, tuple):
        return ShapeSet(shapes)
    entry = _SETS.get(id(shapes))
    if entry is None:
        if len(_SETS) >= _MAX_SETS:
            del _SETS[next(iter(_SETS))]  # the oldest
        entry = _SETS[id(shapes)] = (shapes, ShapeSet(shapes))
    return entry[1]


def inside_any(shapes, xy: np.ndarray) -> np.ndarray:
    """Whether each point (N, 2) lies inside at least one of ``shapes``; (N,) bool."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return shape_set(shapes).contains(xy)
