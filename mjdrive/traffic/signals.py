"""Traffic lights: each signalised junction serves its arms one at a time, then walkers.

Serving one arm at a time (protected phases) means no two vehicle movements
through a junction ever cross, and the all-red walk phase at the end of
each cycle (a "Barnes dance") lets pedestrians use every crosswalk of the
junction without meeting a turning car. Two-arm corners have no signal:
their two turns are concentric arcs that never meet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.roads import RoadNetwork

RED, YELLOW, GREEN = 0, 1, 2


@dataclass(frozen=True)
class SignalConfig:
    """Phase durations (s)."""

    green: float = 7.0
    yellow: float = 2.0
    walk: float = 12.0  # s: a 10 m crossing (road and two half sidewalks) at 1 m/s, with 2 s to start

    def validate(self) -> None:
        for name in ("green", "yellow", "walk"):
            if not (0.5 <= getattr(self, name) <= 120.0):
                raise ValueError(f"SignalConfig.{name} must be in [0.5, 120] s, got {getattr(self, name)}")


class Signals:
    """The state of every approach's light and every junction's walk phase at a time.

    Approaches are numbered in the order of ``network.junctions`` and their
    ``approaches``; :attr:`approach_junction` and :attr:`approach_arm_index`
    map an approach to its junction and its turn in the cycle.
    """

    def __init__(self, network: RoadNetwork, config: SignalConfig | None = None):
        self.config = config or SignalConfig()
        self.config.validate()
        self.junctions = network.junctions
        junction, arm_index, arms, signalised = [], [], [], []
        for j, junc in enumerate(self.junctions):
            for a, _ in enumerate(junc.approaches):
                junction.append(j)
                arm_index.append(a)
                arms.append(len(junc.approaches))
                signalised.append(junc.signalised)
        self.approach_junction = np.array(junction, dtype=int)
        self.approach_arm_index = np.array(arm_index, dtype=int)
        self._arms = np.array(arms, dtype=int)
        self._signalised = np.array(signalised, dtype=bool)
        cfg = self.config
        self._cycle = self._arms * (cfg.green + cfg.yellow) + cfg.walk
        # Junctions start their cycles staggered, deterministically.
        self._offset = (7.0 * self.approach_junction) % self._cycle
        self._last_lights: tuple[float, np.ndarray] | None = None  # (time, lights): asked several times a step

    def lights(self, time: float) -> np.ndarray:
        """RED/YELLOW/GREEN for every approach at ``time`` (s), shape (approaches,), read-only."""
        if self._last_lights is None or self._last_lights[0] != time:
            lights = self._lights(time)
            lights.flags.writeable = False
            self._last_lights = (time, lights)
        return self._last_lights[1]

    def _lights(self, time: float) -> np.ndarray:
        cfg = self.config
        t = (time + self._offset) % self._cycle
        slot = cfg.green + cfg.yellow
        own = self.approach_arm_index * slot
        into = t - own
        state = np.where((into >= 0) & (into < cfg.green), GREEN,
                         np.where((into >= cfg.green) & (into < slot), YELLOW, RED))
        return np.where(self._signalised, state, GREEN)

    def walking(self, time: float) -> np.ndarray:
        """Whether each junction is in its walk phase at ``time`` (s), shape (junctions,)."""
        cfg = self.config
        first = np.searchsorted(self.approach_junction, np.arange(len(self.junctions)))
        t = (time + self._offset[first]) % self._cycle[first]
        return self._signalised[first] & (t >= self._cycle[first] - cfg.walk)

    def walk_remaining(self, time: float) -> np.ndarray:
        """Seconds left in each junction's walk phase (0 outside it), shape (junctions,)."""
        first = np.searchsorted(self.approach_junction, np.arange(len(self.junctions)))
        t = (time + self._offset[first]) % self._cycle[first]
        return np.where(self.walking(time), self._cycle[first] - t, 0.0)
