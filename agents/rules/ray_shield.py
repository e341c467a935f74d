"""A shield for the ray task: a rule outside learning, put after any ray policy, that lets the
policy choose only among the actions that keep the car clear longest.

With ``task.clearance=true`` (:func:`shield_config` sets it), the ray task's planner
(:mod:`mjdrive.tasks.arc_planner`) sweeps the car's footprint, grown by ``task.clearance_margin``,
along every sequence of its actions against the hits of the beams (and of the scans it
remembers), and gives each action's clearance as :data:`~mjdrive.tasks.rays.CLEARANCE_KEY`: how
long (s) the best sequence beginning with it stays clear, up to the planner's horizon. The
policy never sees it, so the shield goes behind any ray policy, whatever it was trained with. The shield keeps the policy's action when no other action stays clear
longer; otherwise it puts in the action the policy values most (its Q-value) among those that
do. Without Q-values (uniform-random actions) it takes the first of them in the order of
:data:`~mjdrive.tasks.rays.RAY_ACTIONS` (keep the heading, then right, then left).

The policy keeps the navigation (which clear way to take towards the destination); the
shield keeps it off what the beams have seen, as a shield in safe reinforcement learning
masks the actions a safety model forbids (Alshiekh et al., AAAI 2018, preemptive shielding),
and as seed 004's layer (:mod:`agents.rules.avoidance`) overrules lane changes. With
``shield.enabled`` (:class:`ShieldConfig`) a ray run also trains behind it: the replay holds
the actions the car carried out.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from mjdrive.tasks.rays import CLEARANCE_KEY

SHIELDED_KEY = "shield_intervened"  # per decision: whether the shield put in another action
TOLERANCE = 1e-3  # s: clearances this close count as equal (they are multiples of the planner's step)


@dataclass(frozen=True)
class ShieldConfig:
    """Whether a ray run trains (and evaluates in training) behind the shield; its task config
    must give the clearances (``task.clearance=true``)."""

    enabled: bool = False

    def validate(self) -> None:
        pass  # a flag; RayTrainConfig checks that the task gives the clearances


def shield_config(task: str, config):
    """The task config a policy runs in behind the shield: ``config`` with the clearances given
    (the policy's inputs unchanged). Only the ray task has them."""
    if task != "rays":
        raise ValueError(f"the shield plans over the ray task's actions: it does not go with the {task} task")
    return replace(config, clearance=True)


def count_interventions(episodes) -> int:
    """The decisions the shield changed over ``episodes`` (:class:`~agents.evaluation.episodes.Episode`
    recorded with ``keys=(SHIELDED_KEY,)``)."""
    return sum(int(episode.trace[SHIELDED_KEY].sum()) for episode in episodes)


def shielded_actions(action: torch.Tensor, clearance: torch.Tensor,
                     action_value: torch.Tensor | None = None) -> torch.Tensor:
    """The actions the shield lets through, shape of ``action`` (...,): ``action`` where its
    ``clearance`` (..., A) s is within :data:`TOLERANCE` of the longest, else the action with the
    highest ``action_value`` (..., A) among the longest-clear ones (the first of them without
    values)."""
    longest = clearance >= clearance.max(dim=-1, keepdim=True).values - TOLERANCE  # (..., A)
    allowed = longest.gather(-1, action.long().unsqueeze(-1)).squeeze(-1)
    values = torch.zeros_like(clearance) if action_value is None else action_value.to(clearance.dtype)
    # argmax returns the first of equal maxima: without values, the first longest-clear action
    best = torch.where(longest, values, torch.full_like(values, -torch.inf)).argmax(dim=-1)
    return torch.where(allowed, action, best.to(action.dtype))


class RayShield(TensorDictModuleBase):
    """Runs ``policy``, then lets through only actions that stay clear longest
    (:func:`shielded_actions`); marks each decision in :data:`SHIELDED_KEY`.

    Counts since construction (or :meth:`reset_counts`): ``decisions`` and ``interventions``.
    """

    def __init__(self, policy):
        super().__init__()
        self.policy = policy
        self.in_keys = list(dict.fromkeys([*getattr(policy, "in_keys", []), CLEARANCE_KEY]))
        self.out_keys = list(dict.fromkeys([*getattr(policy, "out_keys", ["action"]), "action", SHIELDED_KEY]))
        self.reset_counts()

    def reset_counts(self) -> None:
        self.decisions, self.interventions = 0, 0

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        clearance = tensordict.get(CLEARANCE_KEY, None)
        if clearance is None:
            raise KeyError(f"the ray shield reads {CLEARANCE_KEY!r}, which the ray task gives with task.clearance=true")
        tensordict = self.policy(tensordict)
        action = tensordict.get("action")
        shielded = shielded_actions(action, clearance, tensordict.get("action_value", None))
        intervened = shielded != action
        self.interventions += int(intervened.sum())
        self.decisions += action.numel()
        tensordict.set("action", shielded)
        values = tensordict.get("action_value", None)
        if values is not None and "chosen_action_value" in tensordict.keys():
            tensordict.set("chosen_action_value", values.gather(-1, shielded.long().unsqueeze(-1)))
        tensordict.set(SHIELDED_KEY, intervened)
        return tensordict
