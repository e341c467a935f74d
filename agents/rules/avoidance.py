"""Seed 004's collision-avoidance layer: a rule outside learning, put after any policy of a
meta-action task, that slows the car when the vehicle ahead is too close and keeps it in its lane
when a lane change would be unsafe.

Ahead: it reads the task's ``leader`` observation ([gap m, ego speed m/s, leader speed m/s]) and
replaces the policy's action with "slower" when the gap is under ``min_gap + time_headway * v`` or
the time to reach the leader at the current closing speed is under ``ttc`` (:func:`too_close`).

Lane changes, where the task also gives ``lane_gaps`` (the multilane task:
:data:`~mjdrive.tasks.multilane.LANE_GAPS_KEY`: the lane the ego is in or changing into, and
the lanes beside it). A lane is unsafe to move into (:func:`unsafe_lanes`) by MOBIL's safety
criterion and the rule above: the new follower, an IDM car as the traffic is, would have to brake
harder than ``safe_decel`` with the ego as its leader, or the new leader is too close. The layer

* replaces "lane left" or "lane right" with "idle" when the lane there is unsafe (a lane that
  does not exist is let through: the task ignores the change);
* abandons a change under way (the ego more than ``abort_offset`` lane widths from its target
  lane's centre) when the target lane has become unsafe, say a car from the lane beyond moving
  into it beside the ego: it steers back with "lane left" or "lane right", if the lane it came
  from is safe;
* applies the rule ahead to the target lane's leader too, which sees a car cutting in, or the
  leader of a lane being entered, before the ego's own lane does.

Every overruled decision counts once, by what it put in place: ``slowed`` ("slower", the rule
ahead) or ``kept_lane`` ("idle" for an unsafe change, or the way back from one); each is marked in
``avoidance_intervened``. In training, the replay buffer stores the action that was carried out,
so DQN learns from what the car did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from mjdrive.checks import check_range
from mjdrive.tasks.highway import LEADER_KEY
from mjdrive.tasks.meta_actions import IDLE, LANE_LEFT, LANE_RIGHT, SLOWER
from mjdrive.tasks.multilane import LANE_GAPS_KEY
from mjdrive.tasks.neighbours import LANE_FIELDS, LANES
from mjdrive.traffic.idm import IDMConfig, MOBILConfig, idm_acceleration


@dataclass(frozen=True)
class AvoidanceConfig:
    """When the layer steps in (SI units)."""

    enabled: bool = False
    min_gap: float = 5.0        # m, bumper to bumper
    time_headway: float = 1.0   # s: the gap wanted grows by this much per m/s
    ttc: float = 4.0            # s: time to collision below which it slows
    # b_safe: MOBIL's safety criterion, the hardest braking a change may impose on the new
    # follower (m/s^2); 4 is MOBIL's usual value (Kesting et al. 2007) and the traffic's own.
    safe_decel: float = MOBILConfig().safe_decel
    lane_changes: bool = True   # also watch lane changes, where the task gives the lane gaps
    abort_offset: float = 0.2   # lane widths from the target lane's centre: a change still under way

    def validate(self) -> None:
        check_range("avoidance.min_gap", self.min_gap, 0.0, 100.0, "m")
        check_range("avoidance.time_headway", self.time_headway, 0.0, 10.0, "s")
        check_range("avoidance.ttc", self.ttc, 0.0, 30.0, "s")
        check_range("avoidance.safe_decel", self.safe_decel, 0.1, 20.0, "m/s^2")
        check_range("avoidance.abort_offset", self.abort_offset, 0.0, 1.0, "lane widths")


def too_close(leader: torch.Tensor, config: AvoidanceConfig) -> torch.Tensor:
    """Whether the rule holds for ``leader`` observations (..., 3) -> (...,) bool."""
    gap, speed, leader_speed = leader[..., 0], leader[..., 1], leader[..., 2]
    closing = speed - leader_speed
    near = gap < config.min_gap + config.time_headway * speed
    ttc = torch.where(closing > 0.1, gap / closing.clamp(min=0.1), torch.full_like(gap, float("inf")))
    return near | (ttc < config.ttc)


_FIELD = {name: i for i, name in enumerate(LANE_FIELDS)}
LEFT, TARGET, RIGHT = range(len(LANES))


def follower_braking(gap: torch.Tensor, follower_speed: torch.Tensor, ego_speed: torch.Tensor,
                     idm: IDMConfig | None = None) -> torch.Tensor:
    """The IDM acceleration (m/s^2, negative: braking) of a follower at ``gap`` (m) behind the ego
    with the ego as its leader, tensors of one shape, by the traffic's own model
    (:func:`~mjdrive.traffic.idm.idm_acceleration`, the traffic's :class:`IDMConfig` by default).
    The follower's desired speed is taken as its speed (cruising), which leaves only IDM's
    interaction term."""
    follower = follower_speed.detach().cpu().double().numpy()
    accel = idm_acceleration(follower, follower, gap.detach().cpu().double().numpy(),
                             ego_speed.detach().cpu().double().numpy(), idm or IDMConfig())
    return torch.as_tensor(np.asarray(accel), dtype=gap.dtype, device=gap.device)


def split_lane_gaps(lane_gaps: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(table (..., 3, 5), offset (...,)) of ``lane_gaps`` observations (..., 16)
    (:data:`~mjdrive.tasks.multilane.LANE_GAPS_KEY`): lanes left, target, right by
    :data:`~mjdrive.tasks.neighbours.LANE_FIELDS`, and the ego's offset in lane widths."""
    cells = len(LANES) * len(LANE_FIELDS)
    return lane_gaps[..., :cells].reshape(*lane_gaps.shape[:-1], len(LANES), len(LANE_FIELDS)), lane_gaps[..., cells]


def lane_leaders(table: torch.Tensor, ego_speed: torch.Tensor) -> torch.Tensor:
    """:func:`too_close`'s input for the leader in each lane of ``table`` (..., 3, 5) with the ego
    at ``ego_speed`` (...,) m/s -> (..., 3, 3)."""
    speed = ego_speed.unsqueeze(-1).expand(table.shape[:-1])
    return torch.stack([table[..., _FIELD["ahead.gap"]], speed, table[..., _FIELD["ahead.speed"]]], dim=-1)


def unsafe_lanes(table: torch.Tensor, ego_speed: torch.Tensor, config: AvoidanceConfig) -> torch.Tensor:
    """Whether moving into each lane of ``table`` (..., 3, 5) (:func:`split_lane_gaps`) with the ego
    at ``ego_speed`` (...,) m/s would be unsafe -> (..., 3) bool, left, target, right. Unsafe: the
    lane exists and its new follower would brake harder than ``safe_decel`` (MOBIL's safety
    criterion, :func:`follower_braking`), or its new leader is :func:`too_close`. A lane that does
    not exist is not unsafe here."""
    speed = ego_speed.unsqueeze(-1).expand(table.shape[:-1])
    exists = table[..., _FIELD["exists"]] > 0.5
    braking = follower_braking(table[..., _FIELD["behind.gap"]], table[..., _FIELD["behind.speed"]], speed)
    follower_safe = braking >= -config.safe_decel  # MOBIL's criterion, as mobil_gain's ``safe``
    return exists & (~follower_safe | too_close(lane_leaders(table, ego_speed), config))


class AvoidanceLayer(TensorDictModuleBase):
    """Runs ``policy``, then overrules its action (see the module docstring): first the way back
    from a change whose target lane became unsafe, else "slower" when :func:`too_close` holds, else
    "idle" for a change into an unsafe lane; the lane rules where the tensordict has
    :data:`~mjdrive.tasks.multilane.LANE_GAPS_KEY`.

    Counts since construction (or :meth:`reset_counts`): ``decisions``, ``slowed``, ``kept_lane``
    and ``interventions`` (their sum).
    """

    def __init__(self, policy, config: AvoidanceConfig | None = None):
        super().__init__()
        self.policy = policy
        self.config = config or AvoidanceConfig(enabled=True)
        self.config.validate()
        # LANE_GAPS_KEY is read where present (seed 002's highway task has none): not an in_key.
        self.in_keys = list(dict.fromkeys([*getattr(policy, "in_keys", []), LEADER_KEY]))
        self.out_keys = list(dict.fromkeys([*getattr(policy, "out_keys", ["action"]), "action",
                                            "avoidance_intervened"]))
        self.reset_counts()

    def reset_counts(self) -> None:
        self.slowed, self.kept_lane, self.decisions = 0, 0, 0

    @property
    def interventions(self) -> int:
        """Decisions overruled, of either kind."""
        return self.slowed + self.kept_lane

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict = self.policy(tensordict)
        action = tensordict.get("action")
        if not self.config.enabled:
            tensordict.set("avoidance_intervened", torch.zeros_like(action, dtype=torch.bool))
            return tensordict
        leader = tensordict.get(LEADER_KEY)
        close = too_close(leader, self.config)
        lanes = tensordict.get(LANE_GAPS_KEY, None) if self.config.lane_changes else None
        replacement = torch.full_like(action, IDLE)
        if lanes is None:
            back = refuse = torch.zeros_like(close)
        else:
            table, offset = split_lane_gaps(lanes)
            unsafe = unsafe_lanes(table, leader[..., 1], self.config)
            close = close | too_close(lane_leaders(table, leader[..., 1])[..., TARGET, :], self.config)
            from_left = offset > 0.0
            way_back = torch.where(from_left, torch.full_like(action, LANE_LEFT), torch.full_like(action, LANE_RIGHT))
            origin_unsafe = torch.where(from_left, unsafe[..., LEFT], unsafe[..., RIGHT])
            back = ((offset.abs() > self.config.abort_offset) & unsafe[..., TARGET] & ~origin_unsafe
                    & (action != way_back))
            refuse = ((action == LANE_LEFT) & unsafe[..., LEFT]) | ((action == LANE_RIGHT) & unsafe[..., RIGHT])
            replacement = torch.where(back, way_back, replacement)
        slow = ~back & close & (action != SLOWER)
        keep = back | (~close & refuse)
        self.slowed += int(slow.sum())
        self.kept_lane += int(keep.sum())
        self.decisions += action.numel()
        action = torch.where(slow, torch.full_like(action, SLOWER), action)
        tensordict.set("action", torch.where(keep, replacement, action))
        tensordict.set("avoidance_intervened", slow | keep)
        return tensordict
