"""Following the gap: the free heading nearest the way to go, read from a rangefinder scan.

A reactive rule of the kind mobile robots and F1TENTH cars drive by (follow the gap): each
beam's hit is a point in the car's frame; a heading is free when no point lies within
``half_width`` of the line from the bumper along it for ``clearance`` metres; of the free
headings the one nearest the wanted bearing is taken, and where none is free, the heading
that runs freest. The ray task's ``guide="gap"`` pays its policy for turning as this rule
would, on the same beams the policy reads (the rule sees nothing the policy does not).

Angles are in radians in the car's frame, + = left; distances in metres.
"""

from __future__ import annotations

import numpy as np

from mjdrive.tasks.scan_memory import hit_points

CANDIDATE_HEADINGS = np.radians(np.arange(-60.0, 60.5, 2.0))  # rad: the headings the rule weighs


def free_lengths(ranges: np.ndarray, angles: np.ndarray, headings: np.ndarray, max_range: float,
                 half_width: float) -> np.ndarray:
    """How far (m) the car could run along each of ``headings`` (shape (H,)) before a beam's hit
    lies within ``half_width`` of its line: ``max_range`` where nothing does. ``ranges`` (shape
    (B,), m) are the beams' readings at ``angles`` (shape (B,)); a reading of ``max_range`` hit
    nothing."""
    x, y = hit_points(ranges, angles, max_range, origin_x=0.0).T  # (P,) each: the hits, from the bumper
    cos, sin = np.cos(headings)[:, None], np.sin(headings)[:, None]
    along = x[None, :] * cos + y[None, :] * sin          # (H, P): each point along each heading
    across = np.abs(-x[None, :] * sin + y[None, :] * cos)
    blocking = np.where((across < half_width) & (along > 0.0), along, max_range)
    return blocking.min(axis=1, initial=max_range)


def gap_heading(ranges: np.ndarray, angles: np.ndarray, bearing: float, max_range: float,
                half_width: float, clearance: float, headings: np.ndarray = CANDIDATE_HEADINGS) -> float:
    """The heading (rad, car frame) to drive: of ``headings`` free for ``clearance`` m (see
    :func:`free_lengths`), the one nearest ``bearing`` (rad, the way to go); with none free, the
    one that runs freest."""
    free = free_lengths(ranges, angles, headings, max_range, half_width)
    clear = free >= clearance
    if clear.any():
        return float(headings[clear][np.argmin(np.abs(headings[clear] - bearing))])
    return float(headings[np.argmax(free)])
