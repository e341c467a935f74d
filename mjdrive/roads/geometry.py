"""Exact planar paths made of straight lines and circular arcs.

A :class:`Path` is the one geometric primitive of the road network: lane
centre lines, routes and road edges are all paths. Every query is vectorised
over many points with numpy, and exact (no polyline approximation).

Conventions: metres and radians; x east, y north; headings counter-clockwise
from +x; curvature positive for a left turn; lateral offset ``d`` positive to
the left of the direction of travel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def wrap_angle(angle):
    """Wrap angles (rad) into [-pi, pi). Works on scalars and arrays."""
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
    h = h0 + k * u
    straight = np.abs(k) < 1e-12
    k_safe = np.where(straight, 1.0, k)
    dx = np.where(straight, u * np.cos(h0), (np.sin(h) - np.sin(h0)) / k_safe)
    dy = np.where(straight, u * np.sin(h0), (np.cos(h0) - np.cos(h)) / k_safe)
    return np.stack([x0 + dx, y0 + dy], axis=-1)


def _local_arclength(xy, x0, y0, h0, k, length) -> np.ndarray:
    """Arc length within each segment (arrays (M,)) of the foot of each point (N, 2), clamped; (N, M)."""
    px = xy[:, 0:1] - x0[None, :]
    py = xy[:, 1:2] - y0[None, :]
    cos_h, sin_h = np.cos(h0), np.sin(h0)
    along = px * cos_h + py * sin_h
    straight = np.abs(k) < 1e-12
    k_safe = np.where(straight, 1.0, k)
    # Arc: centre on the left normal at distance 1/k (right for k < 0).
    cx = -sin_h / k_safe
    cy = cos_h / k_safe
    start_angle = np.arctan2(-cy, -cx)
    point_angle = np.arctan2(py - cy, px - cx)
    swept = (point_angle - start_angle) * np.sign(k_safe)
    half_sweep = 0.5 * length * np.abs(k_safe)
    swept = wrap_angle(swept - half_sweep) + half_sweep  # centred on the arc's middle
    arc_u = swept / np.abs(k_safe)
    u = np.where(straight[None, :], along, arc_u)
    return np.clip(u, 0.0, length[None, :])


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

    def __repr__(self) -> str:
        return f"Path({len(self.segments)} segments, {self.length:.1f} m)"

    # --- evaluation along the path -------------------------------------------------

    def segment_index(self, s) -> np.ndarray:
        """Index of the segment containing arc length ``s`` (clamped to the path)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        return np.clip(np.searchsorted(self.s0, s, side="right") - 1, 0, len(self.segments) - 1)

    def position(self, s) -> np.ndarray:
        """Points at arc lengths ``s`` (shape (N,)), clamped to the path; returns (N, 2)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        i = self.segment_index(s)
        return _positions(self.x0[i], self.y0[i], self.h0[i], self.k[i], s - self.s0[i])

    def heading(self, s) -> np.ndarray:
        """Direction of travel (rad, wrapped) at arc lengths ``s``, shape (N,)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        i = self.segment_index(s)
        return wrap_angle(self.h0[i] + self.k[i] * (s - self.s0[i]))

    def curvature(self, s) -> np.ndarray:
        """Curvature (1/m) at arc lengths ``s``, shape (N,)."""
        return self.k[self.segment_index(s)]

    def frame_at(self, s, d=0.0) -> np.ndarray:
        """Points offset laterally by ``d`` (m, left positive) at arc lengths ``s``; (N, 2)."""
        h = self.heading(s)
        normal = np.stack([-np.sin(h), np.cos(h)], axis=-1)
        return self.position(s) + np.asarray(d, dtype=float)[..., None] * normal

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
        u = self._local_arclength(xy)  # (N, M), clamped to each segment
        outside = np.zeros(u.shape, dtype=bool)
        if s_min is not None or s_max is not None:
            lo = np.full(len(xy), -np.inf) if s_min is None else np.broadcast_to(s_min, len(xy))
            hi = np.full(len(xy), np.inf) if s_max is None else np.broadcast_to(s_max, len(xy))
            seg_end = self.s0 + self.seg_length
            u = np.clip(u, np.clip(lo[:, None] - self.s0, 0.0, self.seg_length),
                        np.clip(hi[:, None] - self.s0, 0.0, self.seg_length))
            outside = (seg_end[None, :] < lo[:, None]) | (self.s0[None, :] > hi[:, None])
        foot = _positions(self.x0, self.y0, self.h0, self.k, u)  # (N, M, 2)
        delta = xy[:, None, :] - foot
        dist = np.hypot(delta[..., 0], delta[..., 1])
        dist = np.where(outside, np.inf, dist)
        best = np.argmin(dist, axis=1)
        rows = np.arange(len(xy))
        u_best = u[rows, best]
        h = self.h0[best] + self.k[best] * u_best
        dx, dy = delta[rows, best, 0], delta[rows, best, 1]
        d = np.cos(h) * dy - np.sin(h) * dx
        return self.s0[best] + u_best, d, dist[rows, best]

    def offsets_per_segment(self, xy, segments=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Each point against each segment on its own: (u, d, distance, heading), each (N, M).

        ``u`` is the clamped arc length of the foot within the segment, ``d``
        the signed lateral offset, ``distance`` the Euclidean distance to the
        foot (equal to |d| where the foot is not clamped at an end) and
        ``heading`` the segment's direction at the foot (rad). ``segments``
        (index array) restricts the columns to those segments.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        idx = slice(None) if segments is None else np.asarray(segments)
        x0, y0, h0, k, length = self.x0[idx], self.y0[idx], self.h0[idx], self.k[idx], self.seg_length[idx]
        u = _local_arclength(xy, x0, y0, h0, k, length)
        foot = _positions(x0, y0, h0, k, u)
        delta = xy[:, None, :] - foot
        heading = h0 + k * u
        d = np.cos(heading) * delta[..., 1] - np.sin(heading) * delta[..., 0]
        return u, d, np.hypot(delta[..., 0], delta[..., 1]), heading

    def _local_arclength(self, xy: np.ndarray) -> np.ndarray:
        """Arc length within each segment of the foot of each point, clamped; (N, M)."""
        return _local_arclength(xy, self.x0, self.y0, self.h0, self.k, self.seg_length)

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
