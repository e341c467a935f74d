"""A short memory of the rangefinder's hits: what passed behind the bumper is still known.

The beams look forward from the front bumper, so a cone the car is passing leaves the scan
while the car's body, 4.5 m long, still has it beside it; and at a few metres a 0.14 m cone
can fall between beams 3 degrees apart for a decision or two. :class:`ScanMemory` keeps the
hits of the last few scans in the world frame (the car's own pose places them, exact as the
simulator gives it: no odometry drift) and
gives them back in the car's frame now; :func:`polar_ranges` folds them into a ring of ranges
around the car (the nearest point per sector of a full turn), the fixed-size input a policy
reads. A local map of the kind mobile robots keep from a lidar's scans.

Distances in metres, angles in radians (+ = left), the car frame's origin at the chassis
origin, x forward.
"""

from __future__ import annotations

from collections import deque

import numpy as np


def hit_points(ranges: np.ndarray, angles: np.ndarray, max_range: float, origin_x: float) -> np.ndarray:
    """The points (shape (P, 2), car frame) where the beams (``ranges`` and ``angles``, shape (B,))
    hit something: those reading less than ``max_range``; the beams start ``origin_x`` m ahead of
    the chassis origin (the front bumper). Each hit is placed on its beam's centre line: for a
    wide beam (``beam_width``) the ray that read it may lie up to half the width aside."""
    hit = ranges < max_range - 1e-6
    return np.stack([origin_x + ranges[hit] * np.cos(angles[hit]), ranges[hit] * np.sin(angles[hit])], axis=-1)


def to_world(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``points`` (shape (P, 2)) from the frame of a car at ``pose`` (x, y, yaw) into the world's."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return pose[:2] + points @ np.array([[c, s], [-s, c]])


def to_car(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``points`` (shape (P, 2)) from the world's frame into that of a car at ``pose`` (x, y, yaw)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return (points - pose[:2]) @ np.array([[c, -s], [s, c]])


class ScanMemory:
    """The hit points of the last ``scans`` scans, kept in the world frame."""

    def __init__(self, scans: int):
        if scans < 1:
            raise ValueError(f"ScanMemory needs at least one scan, got {scans}")
        self._scans: deque[np.ndarray] = deque(maxlen=scans)

    def clear(self) -> None:
        self._scans.clear()

    def add(self, points: np.ndarray, pose: np.ndarray) -> None:
        """Remember one scan's hit ``points`` (shape (P, 2), the frame of the car at ``pose``),
        forgetting the oldest scan beyond ``scans``."""
        self._scans.append(to_world(points, pose))

    def points(self, pose: np.ndarray) -> np.ndarray:
        """Every remembered point in the frame of the car at ``pose``, shape (P, 2)."""
        if not self._scans:
            return np.zeros((0, 2))
        return to_car(np.concatenate(self._scans), pose)


def polar_ranges(points: np.ndarray, sectors: int, max_range: float) -> np.ndarray:
    """The distance (m) from the car frame's origin to the nearest of ``points`` (shape (P, 2))
    in each of ``sectors`` equal sectors of a full turn, the first centred just above -pi
    (behind, on the right) and counting to the left; ``max_range`` where a sector holds none
    nearer (so a hit ahead beyond ``max_range`` from the origin, though read by a beam from
    the bumper, drops out of the ring). Shape (sectors,)."""
    ranges = np.full(sectors, float(max_range))
    if len(points):
        sector = np.floor((np.arctan2(points[:, 1], points[:, 0]) + np.pi) / (2 * np.pi) * sectors).astype(int)
        np.minimum.at(ranges, sector % sectors, np.hypot(points[:, 0], points[:, 1]))
    return np.minimum(ranges, max_range)


def sector_centres(sectors: int) -> np.ndarray:
    """The angle (rad) at the middle of each of :func:`polar_ranges`' sectors, shape (sectors,)."""
    return -np.pi + (np.arange(sectors) + 0.5) * 2 * np.pi / sectors
