"""The supervisor of seed 000 (Fig. 6): the braking policy can overrule the driving one.

Each step both policies read their own observations; when the braking
policy says brake, the ego applies Table I action 0 (brake), otherwise the
driving policy's action. An optional rule outside learning (seed 004's
collision-avoidance layer) brakes when the time to reach what is ahead
falls under a threshold; it is off by default and counts its interventions.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from mjdrive.checks import check_range
from mjdrive.tasks import BRAKING_ACTIONS, DRIVING_ACTIONS

BRAKING, DRIVING, SAFETY = 0, 1, 2
ACTORS = ("braking policy", "driving policy", "safety rule")


@dataclass(frozen=True)
class SafetyConfig:
    """The rule-based layer: brake when d_obs / v < ttc or d_obs < min_gap."""

    enabled: bool = False
    ttc: float = 1.5        # s: a common threshold of a critical time to collision
    min_gap: float = 2.0    # m

    def validate(self) -> None:
        check_range("safety.ttc", self.ttc, 0.0, 20.0, "s")
        check_range("safety.min_gap", self.min_gap, 0.0, 50.0, "m")


class Supervisor(TensorDictModuleBase):
    """Combines a braking actor and a driving actor (greedy ``QValueActor`` s).

    Reads ``braking_observation`` ([d_obs, v, coll]) and ``driving_observation``;
    writes ``action`` (a Table I index), each actor's action and Q-values,
    ``acting`` (0 braking policy, 1 driving policy, 2 safety rule) and, with
    the safety rule, counts its interventions in :attr:`interventions`.
    """

    def __init__(self, braking, driving, safety: SafetyConfig | None = None, driving_task=None):
        super().__init__()
        self.braking, self.driving = braking, driving
        self.driving_task = driving_task
        """The driving policy's training task config (a DrivingConfig), to deploy it on, or None."""
        self.safety = safety or SafetyConfig()
        self.safety.validate()
        self.in_keys = ["braking_observation", "driving_observation"]
        self.out_keys = ["action", "acting", "braking_action", "braking_action_value",
                         "driving_action", "driving_action_value"]
        self.register_buffer("_table", torch.tensor(DRIVING_ACTIONS))
        self.interventions = 0

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        for name, actor in (("braking", self.braking), ("driving", self.driving)):
            out = actor(tensordict.select(f"{name}_observation"))  # each on its own keys
            tensordict.set(f"{name}_action", out.get("action"))
            tensordict.set(f"{name}_action_value", out.get("action_value"))
        brakes = tensordict.get("braking_action") == BRAKING_ACTIONS.index(0)
        action = torch.where(brakes, torch.zeros_like(brakes, dtype=torch.int64),
                             self._table[tensordict.get("driving_action")])
        acting = torch.where(brakes, BRAKING, DRIVING)
        if self.safety.enabled:
            observation = tensordict.get("braking_observation")
            d_obs, speed = observation[..., 0], observation[..., 1]
            rule = (d_obs < self.safety.min_gap) | (d_obs < self.safety.ttc * speed)
            overrule = rule & ~brakes
            self.interventions += int(overrule.sum())
            action = torch.where(overrule, torch.zeros_like(action), action)
            acting = torch.where(overrule, SAFETY, acting)
        tensordict.set("action", action)
        tensordict.set("acting", acting)
        return tensordict
