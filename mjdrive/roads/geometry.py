"""Exact planar paths made of straight lines and circular arcs.

A :class:`Path` is the one geometric primitive of the road network: lane
centre lines, routes and road edges are all paths. Every query is vectorised
over many points with numpy, and exact (no polyline approximation).

Conventions: metres and radians; x east, y north; headings counter-clockwise
from +x; curvature positive for a left turn; lateral offset ``d`` positive to
the left of the direction of travel.

One-point queries (an ego's projection, a controller's goal point) take
scalar code paths in Python floats, several times faster than numpy on
arrays of one. They give the same bits as the vectorised code: the same
arithmetic in the same order, numpy's ``arctan2`` and ``hypot`` (whose last
bit differs from the ``math`` module's), and ``max(b, a)`` for
``np.maximum(a, b)`` (on a tie, 0.0 against -0.0, both return ``b``).
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass

import numpy as np


def wrap_angle(angle):
    """Wrap angles (rad) into [-pi, pi). Works on scalars (a float gives a float) and arrays."""
    if isinstance(angle, float):
        return (angle + math.pi) % (2.0 * math.pi) - math.pi
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class Segment:
    """A straight line (``curvature == 0``) or a circular arc.

    Attributes:
        x, y: start point (m).
        heading: direction of travel at the start (rad).
        length: arc length (m), > 0.
        curvature: 1 / radius (1/m); positive turns left.
    """

    x: float
    y: float
    heading: float
    length: float
    curvature: float = 0.0

    def __post_init__(self):
        if not (np.isfinite(self.length) and self.length > 0):
            raise ValueError(f"Segment.length must be a finite number > 0, got {self.length}")
        for name in ("x", "y", "heading", "curvature"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"Segment.{name} must be finite, got {getattr(self, name)}")

    @property
    def end_heading(self) -> float:
        return float(self.heading + self.curvature * self.length)

    @property
    def end(self) -> tuple[float, float]:
        """End point (m)."""
        xy = _positions(
            np.array([self.x]), np.array([self.y]), np.array([self.heading]),
            np.array([self.curvature]), np.array([self.length]),
        )
        return float(xy[0, 0]), float(xy[0, 1])

    @staticmethod
    def following(previous: "Segment", length: float, curvature: float = 0.0) -> "Segment":
        """A segment that starts where ``previous`` ends, tangent to it."""
        x, y = previous.end
        return Segment(x, y, previous.end_heading, length, curvature)


def _positions(x0, y0, h0, k, u):
    """Points at arc length ``u`` along segments; all arrays broadcast. Returns (..., 2)."""
    x, y = _SegmentTable(x0, y0, h0, k, np.ones_like(np.asarray(k, dtype=float))).points(u)
    return np.stack([x, y], axis=-1)


class _SegmentTable:
    """Per-segment constants for fast vectorised queries (arrays of shape (M,)).

    Straight segments and arcs share one formula set; ``k_safe`` stands in
    for zero curvature where a division needs it, and ``straight`` selects.
    """

    def __init__(self, x0, y0, h0, k, length):
        self.x0, self.y0, self.h0 = (np.asarray(a, dtype=float) for a in (x0, y0, h0))
        self.k, self.length = np.asarray(k, dtype=float), np.asarray(length, dtype=float)
        self.cos0, self.sin0 = np.cos(self.h0), np.sin(self.h0)
        self.straight = np.abs(self.k) < 1e-12
        self.k_safe = np.where(self.straight, 1.0, self.k)
        # An arc's centre lies on the left normal at distance 1/k (right for k < 0).
        self.cx = self.x0 - self.sin0 / self.k_safe
        self.cy = self.y0 + self.cos0 / self.k_safe
        self.start_angle = np.arctan2(self.y0 - self.cy, self.x0 - self.cx)
        self.turn = np.sign(self.k_safe)
        self.radius = 1.0 / np.abs(self.k_safe)
        self.half_sweep = 0.5 * self.length * np.abs(self.k_safe)
        self.inv_k = 1.0 / self.k_safe
        # Many paths are all lines (town lanes, straight roads): skip the arc formulas then.
        self.all_straight = bool(self.straight.all())

    @functools.cached_property
    def rows(self) -> list[tuple]:
        """Each segment's constants as Python floats, for the one-point queries."""
        columns = (self.x0, self.y0, self.h0, self.k, self.length, self.cos0, self.sin0, self.straight,
                   self.cx, self.cy, self.start_angle, self.turn, self.radius, self.half_sweep, self.inv_k)
        return list(zip(*(c.tolist() for c in columns)))

    def point_arclength(self, j: int, px: float, py: float) -> float:
        """:meth:`arclength` of one point (m) within segment ``j`` alone."""
        x0, y0, _, _, length, cos0, sin0, straight, cx, cy, start_angle, turn, radius, half_sweep, _ = self.rows[j]
        u = (px - x0) * cos0 + (py - y0) * sin0
        if not straight:
            angle = float(np.arctan2(py - cy, px - cx))
            swept = (angle - start_angle) * turn - half_sweep
            swept = (swept + math.pi) % (2.0 * math.pi) - math.pi + half_sweep
            u = swept * radius
        return min(length, max(0.0, u))

    def point(self, j: int, u: float) -> tuple[float, float]:
        """:meth:`points` of one arc length ``u`` (m) along segment ``j``: (x, y) m."""
        x0, y0, h0, k, _, cos0, sin0, straight, _, _, _, _, _, _, inv_k = self.rows[j]
        if straight:
            return x0 + u * cos0, y0 + u * sin0
        h = h0 + k * u
        return x0 + (math.sin(h) - sin0) * inv_k, y0 + (cos0 - math.cos(h)) * inv_k

    def subset(self, idx) -> "_SegmentTable":
        return _SegmentTable(self.x0[idx], self.y0[idx], self.h0[idx], self.k[idx], self.length[idx])

    def arclength(self, xy: np.ndarray) -> np.ndarray:
        """Arc length within each segment of the foot of each point (N, 2), clamped; (N, M)."""
        px, py = xy[:, 0:1], xy[:, 1:2]
        along = (px - self.x0) * self.cos0 + (py - self.y0) * self.sin0
        if self.all_straight:
            return np.minimum(np.maximum(along, 0.0), self.length)
        angle = np.arctan2(py - self.cy, px - self.cx)
        swept = (angle - self.start_angle) * self.turn - self.half_sweep
        swept = (swept + np.pi) % (2.0 * np.pi) - np.pi + self.half_sweep  # centred on the arc's middle
        u = np.where(self.straight, along, swept * self.radius)
        return np.minimum(np.maximum(u, 0.0), self.length)

    def points(self, u, idx=None) -> tuple[np.ndarray, np.ndarray]:
        """x and y (m) at arc lengths ``u`` along segments ``idx`` (all if None; broadcasting)."""
        if self.all_straight:  # the line formulas alone
            if idx is None:
                return self.x0 + u * self.cos0, self.y0 + u * self.sin0
            return self.x0[idx] + u * self.cos0[idx], self.y0[idx] + u * self.sin0[idx]
        if idx is None:
            x0, y0, h0, k, straight, inv_k = self.x0, self.y0, self.h0, self.k, self.straight, self.inv_k
            cos0, sin0 = self.cos0, self.sin0
        else:
            x0, y0, h0, k, straight, inv_k = (a[idx] for a in (self.x0, self.y0, self.h0, self.k,
                                                                self.straight, self.inv_k))
            cos0, sin0 = self.cos0[idx], self.sin0[idx]
        h = h0 + k * u
        dx = np.where(straight, u * cos0, (np.sin(h) - sin0) * inv_k)
        dy = np.where(straight, u * sin0, (cos0 - np.cos(h)) * inv_k)
        return x0 + dx, y0 + dy


class Path:
    """A continuous sequence of segments, queried by arc length ``s`` in [0, length].

    Attributes (arrays of shape (M,), M = number of segments): ``x0``, ``y0``,
    ``h0`` (start heading), ``k`` (curvature), ``seg_length`` and ``s0``
    (arc length at each segment's start).
    """

    def __init__(self, segments: list[Segment] | tuple[Segment, ...]):
        if not segments:
            raise ValueError("Path needs at least one segment")
        self.segments = tuple(segments)
        self.x0 = np.array([s.x for s in segments])
        self.y0 = np.array([s.y for s in segments])
        self.h0 = np.array([s.heading for s in segments])
        self.k = np.array([s.curvature for s in segments])
        self.seg_length = np.array([s.length for s in segments])
        self.s0 = np.concatenate([[0.0], np.cumsum(self.seg_length)[:-1]])
        self.length = float(self.seg_length.sum())
        self._table = _SegmentTable(self.x0, self.y0, self.h0, self.k, self.seg_length)
        self.straight = self._table.all_straight
        """Whether every segment is a straight line (curvature 0 everywhere)."""
        self._s0_list = self.s0.tolist()  # for bisect in the one-point queries

    def __repr__(self) -> str:
        return f"Path({len(self.segments)} segments, {self.length:.1f} m)"

    # --- evaluation along the path -------------------------------------------------

    def segment_index(self, s) -> np.ndarray:
        """Index of the segment containing arc length ``s`` (clamped to the path)."""
        s = np.minimum(np.maximum(np.asarray(s, dtype=float), 0.0), self.length)
        return np.maximum(np.searchsorted(self.s0, s, side="right") - 1, 0)

    def _clamped_segment(self, s: float) -> tuple[float, int]:
        """One arc length (m) clamped to the path, and the index of its segment."""
        s = min(self.length, max(0.0, s))
        return s, max(bisect.bisect_right(self._s0_list, s) - 1, 0)

    def point_at(self, s: float) -> tuple[float, float]:
        """:meth:`position` of one arc length ``s`` (m): (x, y) m."""
        s, i = self._clamped_segment(s)
        return self._table.point(i, s - self._s0_list[i])

    def heading_at(self, s: float) -> float:
        """:meth:`heading` of one arc length ``s`` (m): rad, wrapped."""
        s, i = self._clamped_segment(s)
        _, _, h0, k, *_ = self._table.rows[i]
        return wrap_angle(h0 + k * (s - self._s0_list[i]))

    def position(self, s) -> np.ndarray:
        """Points at arc lengths ``s`` (shape (N,)), clamped to the path; returns (N, 2)."""
        s = np.minimum(np.maximum(np.asarray(s, dtype=float), 0.0), self.length)
        i = self.segment_index(s)
        return np.stack(self._table.points(s - self.s0[i], i), axis=-1)

    def heading(self, s) -> np.ndarray:
        """Direction of travel (rad, wrapped) at arc lengths ``s``, shape (N,)."""
        s = np.minimum(np.maximum(np.asarray(s, dtype=float), 0.0), self.length)
        i = self.segment_index(s)
        return wrap_angle(self.h0[i] + self.k[i] * (s - self.s0[i]))

    def curvature(self, s) -> np.ndarray:
        """Curvature (1/m) at arc lengths ``s``, shape (N,)."""
        return self.k[self.segment_index(s)]

    def frame_at(self, s, d=0.0) -> np.ndarray:
        """Points offset laterally by ``d`` (m, left positive) at arc lengths ``s``; (N, 2)."""
        return self.pose_at(s, d)[0]

    def pose_at(self, s, d=0.0) -> tuple[np.ndarray, np.ndarray]:
        """Points (N, 2) offset laterally by ``d`` (m) at arc lengths ``s``, and the
        path's heading (N,) rad there, with one segment lookup."""
        s = np.minimum(np.maximum(np.asarray(s, dtype=float), 0.0), self.length)
        i = np.maximum(np.searchsorted(self.s0, s, side="right") - 1, 0)  # segment_index of clamped s
        u = s - self.s0[i]
        heading = self.h0[i] + self.k[i] * u
        x, y = self._table.points(u, i)
        d = np.asarray(d, dtype=float)
        xy = np.empty(np.broadcast_shapes(x.shape, d.shape) + (2,))
        xy[..., 0] = x - d * np.sin(heading)
        xy[..., 1] = y + d * np.cos(heading)
        return xy, wrap_angle(heading)

    @property
    def start(self) -> np.ndarray:
        return self.position(np.array([0.0]))[0]

    @property
    def end(self) -> np.ndarray:
        return self.position(np.array([self.length]))[0]

    # --- projection -------------------------------------------------------------------

    def project(self, xy, s_min: float | None = None, s_max: float | None = None):
        """Closest point of the path to each query point.

        Args:
            xy: query points, shape (N, 2).
            s_min, s_max: optional window of arc length (scalars or (N,)) to search in, so a
                route that passes the same place twice is not confused.

        Returns:
            ``(s, d, distance)``, each shape (N,): arc length of the closest
            point, signed lateral offset (left positive; beyond the ends it is
            measured against the end tangent) and Euclidean distance to it.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if len(xy) == 1 and s_min is None and s_max is None:
            s, d, distance = self.project_point(float(xy[0, 0]), float(xy[0, 1]))
            return np.array([s]), np.array([d]), np.array([distance])
        u = self._table.arclength(xy)  # (N, M), clamped to each segment
        if s_min is not None or s_max is not None:
            lo = -np.inf if s_min is None else np.reshape(s_min, (-1, 1))
            hi = np.inf if s_max is None else np.reshape(s_max, (-1, 1))
            u = np.minimum(np.maximum(u, lo - self.s0), hi - self.s0)
            outside = (u < 0.0) | (u > self.seg_length)  # the window misses the segment
            u = np.minimum(np.maximum(u, 0.0), self.seg_length)
        else:
            outside = None
        fx, fy = self._table.points(u)  # (N, M) each
        dx, dy = xy[:, 0:1] - fx, xy[:, 1:2] - fy
        dist = np.hypot(dx, dy)
        if outside is not None:
            dist = np.where(outside, np.inf, dist)
        best = np.argmin(dist, axis=1)
        rows = np.arange(len(xy))
        u_best = u[rows, best]
        h = self.h0[best] + self.k[best] * u_best
        d = np.cos(h) * dy[rows, best] - np.sin(h) * dx[rows, best]
        return self.s0[best] + u_best, d, dist[rows, best]

    def project_point(self, x: float, y: float, s_min: float = -math.inf,
                      s_max: float = math.inf) -> tuple[float, float, float]:
        """:meth:`project` of one point (x, y) m, searching arc lengths [s_min, s_max]:
        (s, d, distance), floats.

        Only the segments the window reaches are looked at (a bisection finds
        them), so a route's progress hint makes this a local search.
        """
        s0_list, rows = self._s0_list, self._table.rows
        # One spare segment below the window's first: its end may round either side of s_min.
        first = max(bisect.bisect_right(s0_list, s_min) - 2, 0)
        last = bisect.bisect_right(s0_list, s_max)  # the later segments start past s_max
        feet = []  # (squared distance, segment, u, dx, dy)
        for j in range(first, last):
            s0, length = s0_list[j], rows[j][4]
            if (s_min - s0 > length and s_max - s0 > length) or s_max - s0 < 0.0:
                continue  # the window misses the segment
            feet.append(self._foot_on(j, x, y, s_min, s_max))
        if not feet:  # the window misses the path: segment 0, as argmin over all-infinite distances
            _, j, u, dx, dy = self._foot_on(0, x, y, s_min, s_max)
            return self._road_coordinates(j, u, dx, dy, math.inf)
        # The argmin is over np.hypot's distances: settle near ties of the squares (within their
        # rounding) with those, the first segment winning an exact tie, as np.argmin does.
        nearest = min(feet)[0]
        distance, j, u, dx, dy = min((float(np.hypot(dx, dy)), j, u, dx, dy)
                                     for square, j, u, dx, dy in feet if square <= nearest * (1.0 + 1e-12))
        return self._road_coordinates(j, u, dx, dy, distance)

    def _foot_on(self, j: int, x: float, y: float, s_min: float, s_max: float) -> tuple:
        """The foot of (x, y) on segment ``j``, within the window: (squared distance, j, u, dx, dy)."""
        table, s0 = self._table, self._s0_list[j]
        u = min(s_max - s0, max(s_min - s0, table.point_arclength(j, x, y)))
        u = min(table.rows[j][4], max(0.0, u))
        fx, fy = table.point(j, u)
        dx, dy = x - fx, y - fy
        return dx * dx + dy * dy, j, u, dx, dy

    def _road_coordinates(self, j: int, u: float, dx: float, dy: float,
                          distance: float) -> tuple[float, float, float]:
        """(s, d, distance) of a point (dx, dy) m from the foot ``u`` m along segment ``j``."""
        _, _, h0, k, *_ = self._table.rows[j]
        h = h0 + k * u
        return self._s0_list[j] + u, math.cos(h) * dy - math.sin(h) * dx, distance

    def offsets_per_segment(self, xy, segments=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Each point against each segment on its own: (u, d, distance, heading), each (N, M).

        ``u`` is the clamped arc length of the foot within the segment, ``d``
        the signed lateral offset, ``distance`` the Euclidean distance to the
        foot (equal to |d| where the foot is not clamped at an end) and
        ``heading`` the segment's direction at the foot (rad). ``segments``
        (index array) restricts the columns to those segments.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        table = self._table if segments is None else self._table.subset(np.asarray(segments))
        u = table.arclength(xy)
        fx, fy = table.points(u)
        dx, dy = xy[:, 0:1] - fx, xy[:, 1:2] - fy
        heading = table.h0 + table.k * u
        d = np.cos(heading) * dy - np.sin(heading) * dx
        return u, d, np.hypot(dx, dy), heading

    # --- derived paths ------------------------------------------------------------------

    def offset(self, d: float) -> "Path":
        """The parallel path at lateral offset ``d`` (m, left positive).

        Raises ValueError if an arc would shrink to a radius <= 0.
        """
        segments = []
        for seg in self.segments:
            scale = 1.0 - seg.curvature * d
            if scale <= 0:
                raise ValueError(
                    f"offset d={d} m is beyond the centre of an arc of radius {1 / seg.curvature:.2f} m"
                )
            x = seg.x - d * np.sin(seg.heading)
            y = seg.y + d * np.cos(seg.heading)
            segments.append(Segment(x, y, seg.heading, seg.length * scale, seg.curvature / scale))
        return Path(segments)

    def sample(self, spacing: float) -> tuple[np.ndarray, np.ndarray]:
        """Waypoints every ``spacing`` m including both ends: (s (K,), xy (K, 2))."""
        count = max(2, int(np.ceil(self.length / spacing)) + 1)
        s = np.linspace(0.0, self.length, count)
        return s, self.position(s)

    @staticmethod
    def concatenate(paths: list["Path"]) -> "Path":
        """One path running through ``paths`` in order (their segments joined)."""
        return Path([seg for p in paths for seg in p.segments])
