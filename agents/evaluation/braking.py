"""Braking metrics of an episode: final gap, gap at standstill, time to collision at brake onset,
peak deceleration and jerk.

Each episode is given as three per-sample arrays of shape (T,): sample ``k``
is the state decision ``k`` was taken in (the last sample: the state the
episode ended in), ``period`` s apart:

* ``speed`` (m/s): the ego's speed;
* ``gap`` (m): the bumper-to-obstacle gap (as the policy perceived it);
* ``braking`` (bool): whether decision ``k`` braked (False for the last sample).

So the time to collision at an onset is the gap over the speed when braking
was chosen. :func:`agents.evaluation.episodes.episode_braking` builds the
arrays from an episode's record: seed 000's braking task (``period`` 0.2 s,
braking where the action is 0) and the supervisor in town (``period`` 0.05 s,
braking where the braking policy or the TTC brake acted with an obstacle in
sight).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from agents.evaluation.figures import figure, save

# Below this speed (m/s) the car counts as standing: a brake onset there is no braking manoeuvre.
MOVING_SPEED = 0.1


@dataclass(frozen=True)
class BrakingMetrics:
    """Braking metrics of one episode.

    final_gap: m, the gap at the episode's last sample.
    stop_gap: m, the gap where braking first brought the car to a standstill (speed at most
        ``MOVING_SPEED`` after a brake onset while moving); NaN if it never did.
    ttc_at_onset: s, gap / speed at the first brake onset while moving
        (faster than ``MOVING_SPEED``); NaN if the car never starts braking while
        moving. A gap <= 0 (already touching) gives a TTC <= 0.
    peak_decel: m/s^2, the largest deceleration -dv/dt between consecutive
        samples, >= 0; 0 if the car never slows (or T < 2).
    peak_jerk: m/s^3, the largest |da/dt| between consecutive acceleration
        estimates; NaN with fewer than 3 samples.
    """

    final_gap: float
    ttc_at_onset: float
    peak_decel: float
    peak_jerk: float
    stop_gap: float = float("nan")


class BrakingTrace(NamedTuple):
    """One episode's per-sample arrays, each of shape (T,): speed (m/s), gap (m), braking (bool)."""

    speed: np.ndarray
    gap: np.ndarray
    braking: np.ndarray


def braking_metrics(speed, gap, braking, period: float) -> BrakingMetrics:
    """Braking metrics of one episode.

    speed: (T,) m/s; gap: (T,) m; braking: (T,) bool; period: s between samples.
    Raises ValueError for arrays that are not 1-D, of unequal lengths or empty,
    and for a period that is not a finite number > 0.
    """
    speed, gap, braking = _validated(speed, gap, braking, period)
    acceleration = np.diff(speed) / period  # (T-1,) m/s^2, between samples k and k+1
    jerk = np.diff(acceleration) / period  # (T-2,) m/s^3
    onset = brake_onset(speed, braking)
    stops = [] if onset is None else np.flatnonzero(speed[onset:] <= MOVING_SPEED)
    return BrakingMetrics(
        stop_gap=float(gap[onset + stops[0]]) if len(stops) else float("nan"),
        final_gap=float(gap[-1]),
        ttc_at_onset=float("nan") if onset is None else float(gap[onset] / speed[onset]),
        peak_decel=float(max(0.0, -acceleration.min())) if acceleration.size else 0.0,
        peak_jerk=float(np.abs(jerk).max()) if jerk.size else float("nan"),
    )


def brake_onset(speed: np.ndarray, braking: np.ndarray) -> int | None:
    """Index of the first brake onset while moving, or None.

    An onset is a braking sample that starts the episode or follows a
    non-braking one; it counts only where ``speed`` (m/s, shape (T,)) exceeds
    ``MOVING_SPEED``. ``braking`` is a bool array of shape (T,).
    """
    braking = np.asarray(braking, dtype=bool)
    starts = braking & ~np.concatenate(([False], braking[:-1]))
    moving_starts = np.flatnonzero(starts & (np.asarray(speed) > MOVING_SPEED))
    return int(moving_starts[0]) if moving_starts.size else None


def summarise_braking(metrics: list[BrakingMetrics]) -> dict[str, float]:
    """Summary over episodes (all NaN for an empty list).

    median_final_gap_m: m, median final gap;
    median_stop_gap_m: m, median gap at standstill over the episodes that stopped;
    median_ttc_at_onset_s: s, median TTC at onset over the episodes where it is finite;
    max_peak_decel_m_s2, median_peak_decel_m_s2: m/s^2, max and median peak deceleration;
    median_peak_jerk_m_s3: m/s^3, median peak jerk over the episodes where it is finite.
    """
    decels = [m.peak_decel for m in metrics]
    return {
        "median_final_gap_m": _median([m.final_gap for m in metrics]),
        "median_stop_gap_m": _median_of_finite([m.stop_gap for m in metrics]),
        "median_ttc_at_onset_s": _median_of_finite([m.ttc_at_onset for m in metrics]),
        "max_peak_decel_m_s2": float(max(decels)) if decels else float("nan"),
        "median_peak_decel_m_s2": _median(decels),
        "median_peak_jerk_m_s3": _median_of_finite([m.peak_jerk for m in metrics]),
    }


def plot_braking(path: Path, traces: list[BrakingTrace], period: float, title: str, count: int = 5) -> None:
    """PNG of speed (km/h) and gap (m) against time (s) for the first ``count`` episodes.

    ``traces`` holds one :class:`BrakingTrace` (or plain (speed, gap, braking)
    triple of (T,) arrays) per episode; ``period`` is the s between samples.
    Two stacked axes share the time axis; each episode's first brake onset
    while moving is a dashed vertical line in its colour. The file is written
    atomically; its parent folder is created.
    """
    plt, fig = figure(6.4, 5.0)
    ax_speed = fig.add_subplot(2, 1, 1)
    ax_gap = fig.add_subplot(2, 1, 2, sharex=ax_speed)
    for k, (speed, gap, braking) in enumerate(traces[:count]):
        speed, gap, braking = _validated(speed, gap, braking, period)
        t = period * np.arange(1, speed.size + 1)
        colour = f"C{k % 10}"
        ax_speed.plot(t, 3.6 * speed, lw=0.9, color=colour)
        ax_gap.plot(t, gap, lw=0.9, color=colour)
        onset = brake_onset(speed, braking)
        if onset is not None:
            for ax in (ax_speed, ax_gap):
                ax.axvline(t[onset], color=colour, lw=0.8, ls="--", alpha=0.8)
    ax_speed.set_ylabel("speed (km/h)")
    ax_gap.set_ylabel("gap (m)")
    ax_gap.set_xlabel("t (s)")
    ax_speed.set_title(title)
    for ax in (ax_speed, ax_gap):
        ax.grid(alpha=0.3)
    save(plt, fig, Path(path))


def _validated(speed, gap, braking, period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three arrays as float, float and bool numpy arrays of one shape (T,), T >= 1."""
    if not (np.isfinite(period) and period > 0):
        raise ValueError(f"period must be a finite number of seconds > 0, got {period!r}")
    arrays = {"speed": np.asarray(speed, dtype=float), "gap": np.asarray(gap, dtype=float),
              "braking": np.asarray(braking, dtype=bool)}
    for name, array in arrays.items():
        if array.ndim != 1:
            raise ValueError(f"{name} must be 1-D of shape (T,), got shape {array.shape}")
    if arrays["speed"].size < 1:
        raise ValueError("speed must hold at least 1 sample (T >= 1), got 0")
    for name in ("gap", "braking"):
        if arrays[name].size != arrays["speed"].size:
            raise ValueError(f"{name} must have the length of speed ({arrays['speed'].size}), "
                             f"got {arrays[name].size}")
    return arrays["speed"], arrays["gap"], arrays["braking"]


def _median(values: list[float]) -> float:
    """Median of the values; NaN if there are none."""
    return float(np.median(values)) if values else float("nan")


def _median_of_finite(values: list[float]) -> float:
    """Median of the finite values; NaN if there are none."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return float(np.median(finite)) if finite.size else float("nan")
