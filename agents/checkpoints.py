"""Policy files and training-state files.

A *policy file* (``policy.pt``) is small and shippable: the Q-network's
weights plus what made them (task, algorithm, command, seed, config) and
what they fit (observation key, names and bounds, number of actions).
Loading checks every one of those against what the caller expects and names
what differs. A *training state* (``state.pt``) holds everything a run needs
to resume: networks, optimiser, replay buffer, exploration, counters and
random states.

Both are written to a temporary name and renamed.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from mjdrive.files import write_bytes_atomically

POLICY_FORMAT = "mjdrive-policy/1"
STATE_FORMAT = "mjdrive-train-state/1"


class CheckpointError(ValueError):
    """A checkpoint is missing, malformed, or does not fit what it is loaded for."""


@dataclass
class PolicyFile:
    """The contents of a policy file.

    ``observation_names``, ``low`` and ``high`` describe the network's vector input: the whole
    observation of an MLP, or the speed beside a CNN's image (whose key is then
    ``observation_key`` and whose shape ``image_shape``).
    """

    task: str
    algo: str
    observation_key: str
    observation_names: list[str]
    low: list[float]
    high: list[float]
    num_actions: int
    hidden: list[int]
    state_dict: dict[str, torch.Tensor]
    config: dict[str, Any]
    command: str
    seed: int
    frames: int
    episodes: int
    network: str = "mlp"                                   # agents.networks.NETWORKS
    input_keys: list[str] = field(default_factory=list)    # every key the network reads ([] = [observation_key])
    image_shape: list[int] = field(default_factory=list)   # (C, H, W) of the image input of a CNN

    def __post_init__(self):
        if not self.input_keys:
            self.input_keys = [self.observation_key]

    def save(self, path: str | Path) -> None:
        payload = {"format": POLICY_FORMAT, **self.__dict__}
        _save(payload, path)


def load_policy_file(path: str | Path, task: str | None = None, observation_key: str | None = None,
                     observation_names: list[str] | None = None, num_actions: int | None = None) -> PolicyFile:
    """Read a policy file and check it against what the caller will feed it.

    Raises CheckpointError naming the field that differs (or that the file is
    missing or not a policy file).
    """
    payload = _load(path)
    if payload.get("format") != POLICY_FORMAT:
        raise CheckpointError(f"{path}: not an mjdrive policy file (format {payload.get('format')!r}, "
                              f"expected {POLICY_FORMAT!r})")
    expected = {"task": task, "observation_key": observation_key,
                "observation_names": observation_names, "num_actions": num_actions}
    for name, want in expected.items():
        if want is not None and payload[name] != want:
            raise CheckpointError(f"{path}: {name} is {payload[name]!r}, expected {want!r}")
    fields = {k: payload[k] for k in PolicyFile.__dataclass_fields__ if k in payload}
    try:
        policy = PolicyFile(**fields)
    except TypeError as error:  # a required field is missing
        raise CheckpointError(f"{path}: not a complete policy file ({error})") from None
    _check_shapes(policy, path)
    return policy


def _check_shapes(policy: PolicyFile, path) -> None:
    """The weights must match the stated observation size, widths and action count (an MLP's,
    layer by layer; a CNN's are checked when they are loaded into the network they describe)."""
    if policy.network != "mlp":
        if len(policy.image_shape) != 3 or len(policy.input_keys) != 2:
            raise CheckpointError(f"{path}: a {policy.network} policy needs an image_shape (C, H, W) and two "
                                  f"input_keys, got {policy.image_shape} and {policy.input_keys}")
        return
    widths = [len(policy.observation_names), *policy.hidden, policy.num_actions]
    weights = [v for k, v in policy.state_dict.items() if k.endswith("weight")]
    shapes = [tuple(w.shape) for w in weights]
    expected = [(widths[i + 1], widths[i]) for i in range(len(widths) - 1)]
    if shapes != expected:
        raise CheckpointError(f"{path}: layer shapes {shapes} do not match observation size "
                              f"{widths[0]}, hidden {policy.hidden} and {policy.num_actions} actions "
                              f"(expected {expected})")


def save_state(state: dict[str, Any], path: str | Path) -> None:
    _save({"format": STATE_FORMAT, **state}, path)


def load_state(path: str | Path) -> dict[str, Any]:
    payload = _load(path)
    if payload.get("format") != STATE_FORMAT:
        raise CheckpointError(f"{path}: not an mjdrive training state (format {payload.get('format')!r})")
    return payload


def _save(payload: dict[str, Any], path: str | Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    write_bytes_atomically(path, buffer.getvalue())


def _load(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as error:  # a truncated or foreign file
        raise CheckpointError(f"{path}: cannot be read as a checkpoint ({error})") from None
    if not isinstance(payload, dict):
        raise CheckpointError(f"{path}: not an mjdrive checkpoint")
    return payload
