"""Seed 004's collision-avoidance layer: a rule outside learning that slows the car down
when the vehicle ahead is too close, put after any policy of a meta-action task.

It reads the task's ``leader`` observation ([gap m, ego speed m/s, leader speed m/s])
and replaces the policy's action with "slower" when the gap is under
``min_gap + time_headway * v`` or the time to reach the leader at the current
closing speed is under ``ttc``. It counts its interventions and marks each in
``avoidance_intervened``. In training, the replay buffer stores the action that was
carried out, so DQN learns from what the car did.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from mjdrive.checks import check_range
from mjdrive.tasks.highway import LEADER_KEY
from mjdrive.tasks.meta_actions import SLOWER


@dataclass(frozen=True)
class AvoidanceConfig:
    """When the layer steps in (SI units)."""

    enabled: bool = False
    min_gap: float = 5.0        # m, bumper to bumper
    time_headway: float = 1.0   # s: the gap wanted grows by this much per m/s
    ttc: float = 4.0            # s: time to collision below which it slows

    def validate(self) -> None:
        check_range("avoidance.min_gap", self.min_gap, 0.0, 100.0, "m")
        check_range("avoidance.time_headway", self.time_headway, 0.0, 10.0, "s")
        check_range("avoidance.ttc", self.ttc, 0.0, 30.0, "s")


def too_close(leader: torch.Tensor, config: AvoidanceConfig) -> torch.Tensor:
    """Whether the rule holds for ``leader`` observations (..., 3) -> (...,) bool."""
    gap, speed, leader_speed = leader[..., 0], leader[..., 1], leader[..., 2]
    closing = speed - leader_speed
    near = gap < config.min_gap + config.time_headway * speed
    ttc = torch.where(closing > 0.1, gap / closing.clamp(min=0.1), torch.full_like(gap, float("inf")))
    return near | (ttc < config.ttc)


class AvoidanceLayer(TensorDictModuleBase):
    """Runs ``policy``, then overrules its action with "slower" when :func:`too_close` holds.

    ``interventions`` and ``decisions`` count since construction (or :meth:`reset_counts`).
    """

    def __init__(self, policy, config: AvoidanceConfig | None = None):
        super().__init__()
        self.policy = policy
        self.config = config or AvoidanceConfig(enabled=True)
        self.config.validate()
        self.in_keys = list(dict.fromkeys([*getattr(policy, "in_keys", []), LEADER_KEY]))
        self.out_keys = list(dict.fromkeys([*getattr(policy, "out_keys", ["action"]), "action",
                                            "avoidance_intervened"]))
        self.reset_counts()

    def reset_counts(self) -> None:
        self.interventions, self.decisions = 0, 0

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict = self.policy(tensordict)
        action = tensordict.get("action")
        if not self.config.enabled:
            tensordict.set("avoidance_intervened", torch.zeros_like(action, dtype=torch.bool))
            return tensordict
        overrule = too_close(tensordict.get(LEADER_KEY), self.config) & (action != SLOWER)
        self.interventions += int(overrule.sum())
        self.decisions += action.numel()
        tensordict.set("action", torch.where(overrule, torch.full_like(action, SLOWER), action))
        tensordict.set("avoidance_intervened", overrule)
        return tensordict
