"""Planning over the ray task's own turns: the car's footprint swept along each sequence of actions.

The gap-following rule (:mod:`mjdrive.tasks.gap_follow`) weighs straight corridors from the
bumper, while the car follows arcs (the heading command turns 20 degrees per decision and the
car steers after it), and its body, 4.5 m long, sweeps where no beam from the bumper looks.
This planner rolls the task's own controller forward instead: for every sequence of
``horizon`` actions (3^horizon of them) it predicts the car's poses with a kinematic bicycle
model driven as the task drives it (the command's lead, the steering gain, the speed held),
sweeps the car's footprint, grown by ``margin``, along them, and keeps the sequences whose
footprint covers none of the obstacle points. Of those, it takes the one that ends with the
bumper nearest the goal point (the route's look-ahead point), a small cost per turn breaking
ties towards keeping the heading; where none is clear, the one that stays clear longest.
Only the first action is driven; the next decision plans again (receding horizon).
:meth:`ArcPlanner.clearance` gives, for each first action, how long the best sequence
beginning with it stays clear: what a shield over a learned policy checks.

Everything is in the car's frame at the moment of planning: origin at the chassis origin,
x forward, y to the left (m); angles in radians, + = left.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ArcModel:
    """How the ray task drives, as the planner predicts it (SI units).

    ``turns`` (rad, one per action) is how much each action turns the heading command;
    ``rear_axle`` (m, x in the car frame) is the point the bicycle model moves; ``front``,
    ``rear`` and ``half_width`` (m) bound the footprint in the car frame."""

    turns: tuple[float, ...]   # rad per action
    speed: float               # m/s, held fixed
    decision_period: float     # s per action
    steer_gain: float          # steer (of [-1, 1]) per rad of the command's lead
    max_heading_lead: float    # rad
    wheelbase: float           # m
    max_steer: float           # rad: the road wheels' angle at |steer| = 1
    rear_axle: float           # m, x in the car frame (negative: behind the origin)
    front: float               # m, x of the footprint's front
    rear: float                # m, x of its rear (negative)
    half_width: float          # m


def plan_horizon_time(horizon: int, decision_period: float) -> float:
    """How far ahead (s) a planner of ``horizon`` decisions of ``decision_period`` s looks: the
    largest clearance it gives. A function of the configuration alone, so observation bounds can
    be stated before any planner is built."""
    return float(horizon * decision_period)


class ArcPlanner:
    """Receding-horizon planning over ``model.turns``; see the module docstring.

    ``horizon`` decisions are looked ahead (3 actions: 27 sequences at 3, 81 at 4);
    ``margin`` (m) grows the footprint on every side; ``step`` (s) is the model's
    integration step and the spacing of the poses checked."""

    TURN_COST = 0.02  # m of goal distance one turn is worth: ties go to keeping the heading

    def __init__(self, model: ArcModel, horizon: int = 4, margin: float = 0.3, step: float = 0.1):
        self.model = model
        self.margin = margin
        self.sequences = np.array(list(itertools.product(range(len(model.turns)), repeat=horizon)))  # (S, horizon)
        self._turns = np.asarray(model.turns)[self.sequences]  # (S, horizon) rad
        self._steps_per_decision = max(1, int(round(model.decision_period / step)))
        self._dt = model.decision_period / self._steps_per_decision
        self._turning = (self._turns != 0.0).sum(axis=1)  # (S,) turns per sequence

    def poses(self, lead: float) -> np.ndarray:
        """The chassis origin's poses (x, y, yaw) along every sequence, shape (S, T, 3), from the
        origin with the command ``lead`` rad ahead of the heading now: one pose per ``step`` s
        from ``step`` s on (the pose now is not among them), T = horizon x steps per decision."""
        m = self.model
        count = len(self.sequences)
        x, y, yaw = np.full(count, m.rear_axle), np.zeros(count), np.zeros(count)  # the rear axle's pose
        leads = np.full(count, lead)
        poses = []
        for decision in range(self._turns.shape[1]):
            leads = np.clip(leads + self._turns[:, decision], -m.max_heading_lead, m.max_heading_lead)
            for _ in range(self._steps_per_decision):
                steer = np.clip(m.steer_gain * leads, -1.0, 1.0)
                yaw_rate = m.speed * np.tan(steer * m.max_steer) / m.wheelbase
                x = x + m.speed * np.cos(yaw) * self._dt
                y = y + m.speed * np.sin(yaw) * self._dt
                yaw = yaw + yaw_rate * self._dt
                leads = leads - yaw_rate * self._dt
                poses.append(np.stack([x - m.rear_axle * np.cos(yaw), y - m.rear_axle * np.sin(yaw), yaw], axis=-1))
        return np.stack(poses, axis=1)

    def clear_steps(self, poses: np.ndarray, points: np.ndarray, margin: float | None = None) -> np.ndarray:
        """How many of each sequence's poses (:meth:`poses`, shape (S, T, 3), every sequence's)
        come before its footprint, grown by ``margin`` (m; the planner's own by default), first
        covers one of ``points`` (shape (P, 2)): T where none does. Shape (S,).

        Sequences that begin alike share their first poses, so each decision's poses are checked
        once per distinct beginning (3 + 9 + 27 + 81 of them over four decisions, not 4 x 81)."""
        count, steps = poses.shape[:2]
        if len(points) == 0:
            return np.full(count, steps)
        margin = self.margin if margin is None else margin
        horizon, per = self.sequences.shape[1], self._steps_per_decision
        covered = []
        for decision in range(horizon):
            block = len(self.model.turns) ** (horizon - decision - 1)  # sequences sharing a beginning
            shared = poses[::block, decision * per:(decision + 1) * per]
            covered.append(np.repeat(self._covers(shared, points, margin), block, axis=0))
        covered = np.concatenate(covered, axis=1)  # (S, T)
        return np.where(covered.any(axis=1), covered.argmax(axis=1), steps)

    def _covers(self, poses: np.ndarray, points: np.ndarray, margin: float) -> np.ndarray:
        """Whether the footprint grown by ``margin`` (m) at each of ``poses`` (shape (N, K, 3))
        covers any of ``points`` (shape (P, 2)). Shape (N, K)."""
        m = self.model
        dx = points[None, None, :, 0] - poses[..., 0:1]  # (N, K, P)
        dy = points[None, None, :, 1] - poses[..., 1:2]
        cos, sin = np.cos(poses[..., 2:3]), np.sin(poses[..., 2:3])
        along = cos * dx + sin * dy
        across = np.abs(cos * dy - sin * dx)
        return ((along < m.front + margin) & (along > m.rear - margin)
                & (across < m.half_width + margin)).any(axis=2)

    def plan(self, points: np.ndarray, goal: np.ndarray, lead: float) -> int:
        """The first action of the best sequence: clear of ``points`` (shape (P, 2), the
        obstacles' points) all the way and ending with the bumper nearest ``goal`` (shape
        (2,)), for a command ``lead`` rad ahead of the heading (see the module docstring)."""
        poses = self.poses(lead)
        clear = self.clear_steps(poses, self._near(points, self.margin))
        end = poses[:, -1]
        bumper = end[:, :2] + self.model.front * np.stack([np.cos(end[:, 2]), np.sin(end[:, 2])], axis=-1)
        cost = np.hypot(*(goal[None, :] - bumper).T) + self.TURN_COST * self._turning
        whole = clear == poses.shape[1]
        if whole.any():
            best = np.argmin(np.where(whole, cost, np.inf))
        else:  # nothing is clear: the sequence that stays clear longest, the goal breaking ties
            best = np.lexsort((cost, -clear))[0]
        return int(self.sequences[best, 0])

    def clearance(self, points: np.ndarray, lead: float, margin: float | None = None) -> np.ndarray:
        """How long (s) the car stays clear of ``points`` (shape (P, 2)) after each first action,
        along the sequence beginning with it that stays clear longest, with the footprint grown
        by ``margin`` (m; the planner's own by default): shape (A,), one per ``model.turns``;
        :attr:`horizon_time` where some sequence beginning with it is clear all the way."""
        margin = self.margin if margin is None else margin
        clear = self.clear_steps(self.poses(lead), self._near(points, margin), margin)
        # itertools.product's order: the sequences beginning with action a are the a-th block
        return clear.reshape(len(self.model.turns), -1).max(axis=1) * self._dt

    @property
    def horizon_time(self) -> float:
        """How far ahead (s) the planner looks: the clearance of an action clear all the way."""
        return plan_horizon_time(self.sequences.shape[1], self.model.decision_period)

    def _near(self, points: np.ndarray, margin: float) -> np.ndarray:
        """The points some sequence's footprint, grown by ``margin`` (m), might reach: within the
        distance the car drives over the horizon plus the footprint's farthest corner from the origin."""
        m = self.model
        corner = np.hypot(m.front + margin, m.half_width + margin)
        reach = m.speed * m.decision_period * self.sequences.shape[1] + corner
        keep = ((points[:, 0] > m.rear - margin) & (points[:, 0] < reach)
                & (np.abs(points[:, 1]) < reach))
        return points[keep]
