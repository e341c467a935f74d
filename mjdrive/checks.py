"""Checks of user-facing settings, with errors that name the field and the allowed range."""

from __future__ import annotations

import math
import numbers


def check_range(field: str, value, low: float, high: float, unit: str = "", integer: bool = False) -> None:
    """Raise ValueError unless ``low <= value <= high`` (finite, and a whole number if
    ``integer``); ``field`` names it, e.g. ``"TownConfig.pitch"``."""
    try:
        ok = math.isfinite(value) and low <= value <= high
    except TypeError:
        ok = False
    if integer and not (isinstance(value, numbers.Integral) and not isinstance(value, bool)):
        raise ValueError(f"{field} must be an integer in [{low:g}, {high:g}], got {value!r}")
    if not ok:
        suffix = f" {unit}" if unit else ""
        raise ValueError(f"{field} must be in [{low:g}, {high:g}]{suffix}, got {value!r}")


def check_interval(field: str, interval, low: float, high: float, unit: str = "") -> None:
    """Raise ValueError unless ``interval`` = (a, b) with ``low < a <= b <= high``."""
    try:
        a, b = interval
        ok = math.isfinite(a) and math.isfinite(b) and low < a <= b <= high
    except (TypeError, ValueError):
        ok = False
    if not ok:
        suffix = f" {unit}" if unit else ""
        raise ValueError(f"{field} must be (low, high) with {low:g} < low <= high <= {high:g}{suffix}, "
                         f"got {interval!r}")
