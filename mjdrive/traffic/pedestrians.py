"""Pedestrians: walkers on the town's sidewalk loops who cross at crosswalks.

Each walker goes round a block's sidewalk loop (``network.walkways``) at 1 to
1.5 m/s. On reaching a crosswalk that leads to another block, it may decide
to cross: it waits at the curb for the junction's walk phase (when every
car has a red light, see :mod:`mjdrive.traffic.signals`), walks straight
over, and carries on round the other block. Nobody steps on the road
anywhere else.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.checks import check_interval, check_range
from mjdrive.roads import RoadNetwork

WALKING, WAITING, CROSSING = 0, 1, 2


@dataclass(frozen=True)
class PedestrianConfig:
    """Walker settings (SI units)."""

    count: int = 10
    speed: tuple[float, float] = (1.0, 1.5)  # m/s, drawn per walker
    cross_probability: float = 0.5           # chance to cross at each crosswalk reached

    def validate(self) -> None:
        check_range("PedestrianConfig.count", self.count, 0, 200, integer=True)
        check_interval("PedestrianConfig.speed", self.speed, 0.0, 3.0, "m/s")
        check_range("PedestrianConfig.cross_probability", self.cross_probability, 0.0, 1.0)


@dataclass(frozen=True)
class Crossing:
    """A crosswalk joining two sidewalk loops: from loop ``a`` at ``s_a`` to loop ``b`` at ``s_b``."""

    junction: int
    a: int
    s_a: float
    start: tuple[float, float]
    b: int
    s_b: float
    end: tuple[float, float]


def find_crossings(network: RoadNetwork, tolerance: float = 0.05) -> list[Crossing]:
    """Every crosswalk whose two ends lie on sidewalk loops, in both directions."""
    loops = network.walkways
    crossings = []
    for j, junction in enumerate(network.junctions):
        for approach in junction.approaches:
            walk = approach.crosswalk
            across = np.array([-np.sin(walk.yaw), np.cos(walk.yaw)])
            half = 0.5 * walk.width + 0.5 * network.layout.sidewalk_width  # to the sidewalks' middle
            ends = [np.array([walk.x, walk.y]) + side * half * across for side in (-1, 1)]
            found = []
            for end in ends:
                for k, loop in enumerate(loops):
                    s, d, dist = loop.project(end[None])
                    if dist[0] < tolerance:
                        found.append((k, float(s[0]), (float(end[0]), float(end[1]))))
                        break
            if len(found) == 2:
                (ka, sa, pa), (kb, sb, pb) = found
                crossings.append(Crossing(j, ka, sa, pa, kb, sb, pb))
                crossings.append(Crossing(j, kb, sb, pb, ka, sa, pa))
    return crossings


class Pedestrians:
    """All walkers, updated once per control period (numpy over walkers)."""

    def __init__(self, network: RoadNetwork, config: PedestrianConfig, signals):
        config.validate()
        if not network.walkways:
            raise ValueError(f"pedestrians need sidewalk loops; {network.name!r} has none")
        self.network, self.config, self.signals = network, config, signals
        self.loops = network.walkways
        self.crossings = find_crossings(network)
        n = config.count
        self.mode = np.zeros(n, dtype=int)
        self.loop = np.zeros(n, dtype=int)
        self.s = np.zeros(n)
        self.direction = np.ones(n)
        self.speed = np.zeros(n)
        self.crossing = np.full(n, -1)
        self.progress = np.zeros(n)  # m along the crossing
        self.rng = np.random.default_rng(0)
        self._loop_lengths = np.array([loop.length for loop in self.loops])
        self._crossing_loop = np.array([c.a for c in self.crossings], dtype=int)
        self._crossing_s = np.array([c.s_a for c in self.crossings])
        longest = max((float(np.hypot(c.end[0] - c.start[0], c.end[1] - c.start[1])) for c in self.crossings),
                      default=0.0)
        slowest = config.speed[0]
        if config.count and signals.config.walk * slowest < longest:
            raise ValueError(f"SignalConfig.walk must be at least {longest / slowest:.1f} s for walkers at "
                             f"{slowest} m/s to cross {longest:.1f} m, got {signals.config.walk} s")

    def reset(self, seed: int | None = None) -> None:
        n = self.config.count
        self.rng = np.random.default_rng(seed)
        self.mode[:] = WALKING
        self.loop[:] = self.rng.integers(0, len(self.loops), n)
        self.s[:] = self.rng.uniform(0.0, self._loop_lengths[self.loop])
        self.direction[:] = self.rng.choice([-1.0, 1.0], n)
        self.speed[:] = self.rng.uniform(*self.config.speed, n)
        self.crossing[:] = -1

    def advance(self, dt: float, time: float) -> None:
        """Walk, wait or cross for ``dt`` seconds at signal time ``time`` (s)."""
        walking = self.mode == WALKING
        old_s = self.s.copy()
        self.s[walking] += self.direction[walking] * self.speed[walking] * dt
        self._reach_crosswalks(np.flatnonzero(walking), old_s)
        self.s %= self._loop_lengths[self.loop]
        self._start_crossing(time)
        self._cross(dt)

    def _reach_crosswalks(self, walkers: np.ndarray, old_s: np.ndarray) -> None:
        """Walkers who passed a crosswalk's end this step may stop there to cross."""
        for i in walkers:
            on_loop = np.flatnonzero(self._crossing_loop == self.loop[i])
            length = self._loop_lengths[self.loop[i]]
            at = self._crossing_s[on_loop][:, None] + np.array([-length, 0.0, length])  # wrapped copies
            # Passed this step, not counting where the walker started (it may just have arrived there).
            if self.direction[i] > 0:
                passed = ((at > old_s[i]) & (at <= self.s[i])).any(axis=1)
            else:
                passed = ((at < old_s[i]) & (at >= self.s[i])).any(axis=1)
            for c in on_loop[passed]:
                if self.rng.random() < self.config.cross_probability:
                    self.mode[i], self.crossing[i], self.s[i] = WAITING, c, self._crossing_s[c]
                    break

    def _start_crossing(self, time: float) -> None:
        waiting = np.flatnonzero(self.mode == WAITING)
        if len(waiting) == 0:
            return
        remaining = self.signals.walk_remaining(time)
        for i in waiting:
            c = self.crossings[self.crossing[i]]
            length = float(np.hypot(c.end[0] - c.start[0], c.end[1] - c.start[1]))
            if remaining[c.junction] * self.speed[i] >= length:  # starts only if it can finish
                self.mode[i], self.progress[i] = CROSSING, 0.0

    def _cross(self, dt: float) -> None:
        crossing = np.flatnonzero(self.mode == CROSSING)
        for i in crossing:
            c = self.crossings[self.crossing[i]]
            length = float(np.hypot(c.end[0] - c.start[0], c.end[1] - c.start[1]))
            self.progress[i] += self.speed[i] * dt
            if self.progress[i] >= length:
                self.mode[i], self.loop[i], self.s[i] = WALKING, c.b, c.s_b
                self.direction[i] = self.rng.choice([-1.0, 1.0])
                self.crossing[i] = -1

    def poses(self) -> np.ndarray:
        """World poses [x, y, yaw] of every walker, shape (count, 3)."""
        out = np.zeros((self.config.count, 3))
        on_loops = self.mode != CROSSING
        for k in np.unique(self.loop[on_loops]):  # only the loops someone walks
            on = np.flatnonzero((self.loop == k) & on_loops)
            xy, heading = self.loops[k].pose_at(self.s[on])
            out[on, :2] = xy
            out[on, 2] = heading + np.where(self.direction[on] < 0, np.pi, 0.0)
        for i in np.flatnonzero(self.mode == CROSSING):
            c = self.crossings[self.crossing[i]]
            start, end = np.array(c.start), np.array(c.end)
            length = float(np.linalg.norm(end - start))
            out[i, :2] = start + (end - start) * min(self.progress[i] / length, 1.0)
            out[i, 2] = np.arctan2(*(end - start)[::-1])
        return out
