"""The supervisor of seed 000 (Fig. 6): the braking policy can overrule the driving one.

Each step both policies read their own observations (the ``supervisor`` task
emits both); when the braking policy says brake, the ego applies Table I
action 0 (brake), otherwise the driving policy's action. An optional rule
outside learning, mjdrive's own (no seed gives it), brakes when the time to
reach what is ahead falls under a threshold (``ttc_brake``); it is off by
default and counts its interventions. Seed 004's layer, a different rule for
the highway meta-actions, is :mod:`agents.rules.avoidance`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from agents.learner.policies import POLICY_DIR, Policy, load_actor, task_config_of
from mjdrive.checks import check_range
from mjdrive.tasks import BRAKING_ACTIONS, DRIVING_ACTIONS, SupervisorConfig

BRAKING, DRIVING, TTC_BRAKE = 0, 1, 2
ACTORS = ("braking policy", "driving policy", "ttc brake rule")


@dataclass(frozen=True)
class TTCBrakeConfig:
    """The rule-based brake: brake when d_obs / v < ttc or d_obs < min_gap."""

    enabled: bool = False
    ttc: float = 1.5        # s: a common threshold of a critical time to collision
    min_gap: float = 2.0    # m

    def validate(self) -> None:
        check_range("ttc_brake.ttc", self.ttc, 0.0, 20.0, "s")
        check_range("ttc_brake.min_gap", self.min_gap, 0.0, 50.0, "m")


class Supervisor(TensorDictModuleBase):
    """Combines a braking actor and a driving actor (greedy ``QValueActor`` s).

    Reads ``braking_observation`` ([d_obs, v, coll]) and ``driving_observation``;
    writes ``action`` (a Table I index), each actor's action and Q-values,
    ``acting`` (0 braking policy, 1 driving policy, 2 the TTC brake rule) and,
    with the rule, counts its interventions in :attr:`interventions`.
    """

    def __init__(self, braking, driving, ttc_brake: TTCBrakeConfig | None = None):
        super().__init__()
        self.braking, self.driving = braking, driving
        self.ttc_brake = ttc_brake or TTCBrakeConfig()
        self.ttc_brake.validate()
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
        if self.ttc_brake.enabled:
            observation = tensordict.get("braking_observation")
            d_obs, speed = observation[..., 0], observation[..., 1]
            rule = (d_obs < self.ttc_brake.min_gap) | (d_obs < self.ttc_brake.ttc * speed)
            overrule = rule & ~brakes
            self.interventions += int(overrule.sum())
            action = torch.where(overrule, torch.zeros_like(action), action)
            acting = torch.where(overrule, TTC_BRAKE, acting)
        tensordict.set("action", action)
        tensordict.set("acting", acting)
        return tensordict


BRAKING_POLICY = POLICY_DIR / "braking_ddqn_seed0.pt"
DRIVING_POLICY = POLICY_DIR / "driving_ddqn_seed0.pt"


def load_supervisor(braking: str | Path = BRAKING_POLICY, driving: str | Path = DRIVING_POLICY,
                    ttc_brake: TTCBrakeConfig | None = None) -> Policy:
    """The supervisor over two policy files, in the ``supervisor`` task of the driving policy's
    training task (its observation and action settings)."""
    braking_actor, _ = load_actor(braking, "braking")
    driving_actor, driving_file = load_actor(driving, "driving")
    config = SupervisorConfig.deploying(task_config_of(driving_file))
    label = f"supervisor ({Path(braking).name} + {Path(driving).name})"
    return Policy("supervisor", Supervisor(braking_actor, driving_actor, ttc_brake), config, label)
