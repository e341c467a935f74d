"""Policy files and training-state files.

A *policy file* (``policy.pt``) is small and shippable: the Q-network's
weights plus what made them (task, algorithm, command, seed, config) and
what they fit (observation key, names and bounds, number of actions).
Loading checks every one of those against what the caller expects and names
what differs. A *training state* (``state.pt``) holds everything a run needs
to resume: networks, optimiser, replay buffer, exploration, counters and
random states.

Both hold only tensors and plain values (dict, list, tuple, str, int, float,
bool, None; :func:`to_plain` turns numpy values and enums into those before
saving) and are read with torch's safe loader (``weights_only=True``), so a
file is data, not code: one that holds anything else is refused without
running it. Both are written to a temporary name and renamed.
"""

from __future__ import annotations

import enum
import io
import pickle
import zipfile
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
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
    network: str = "mlp"                                   # agents.learner.networks.NETWORKS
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
        if len(policy.image_shape) != 3 or len(policy.input_keys) < 2:
            raise CheckpointError(f"{path}: a {policy.network} policy needs an image_shape (C, H, W) and "
                                  f"input_keys the image and then the vectors beside it, got "
                                  f"{policy.image_shape} and {policy.input_keys}")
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


_PLAIN = (bool, int, float, str, type(None))
# What a TensorDict's state_dict carries in its ``_metadata`` (a replay buffer's storage): torch's
# safe loader accepts these without any allowed globals.
_TORCH_VALUES = (torch.Size, torch.device, torch.dtype)


def to_plain(value: Any, path: str = "") -> Any:
    """``value`` with only tensors and plain values, which torch's safe loader reads back.

    Numpy scalars become Python ``int``/``float``/``bool``, numpy arrays lists, enum members their
    values (``SemanticClass.VEHICLE`` -> 7); dicts (an ``OrderedDict`` stays one, with its
    ``_metadata``), lists and tuples are rebuilt item by item; tensors are kept as they are (not
    copied), and so are ``torch.Size``, ``torch.device`` and ``torch.dtype``, which the safe loader
    reads by default. Anything else raises TypeError naming where in ``value`` it is.
    """
    if type(value) in _PLAIN or type(value) in (torch.Tensor, torch.nn.Parameter) or type(value) in _TORCH_VALUES:
        return value
    if isinstance(value, enum.Enum):
        return to_plain(value.value, path)
    if isinstance(value, np.generic):
        return to_plain(value.item(), path)
    if isinstance(value, np.ndarray):
        return to_plain(value.tolist(), path)
    if type(value) in (dict, OrderedDict):
        out = type(value)((to_plain(k, f"{path} (a key)"), to_plain(v, f"{path}[{k!r}]")) for k, v in value.items())
        metadata = getattr(value, "_metadata", None)  # a module's or TensorDict's state_dict: versions, shapes
        if metadata is not None:
            out._metadata = to_plain(metadata, f"{path}._metadata")
        return out
    if type(value) in (list, tuple):
        return type(value)(to_plain(v, f"{path}[{i}]") for i, v in enumerate(value))
    raise TypeError(f"checkpoint value {path or '(the whole payload)'} is a {type(value).__module__}."
                    f"{type(value).__qualname__}: a checkpoint holds only tensors and plain values "
                    f"(dict, list, tuple, str, int, float, bool, None)")


def _save(payload: dict[str, Any], path: str | Path) -> None:
    payload = to_plain(payload)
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
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        reason = _reason(error)
        # The safe loader stopped at a global (a class or function the file would call) or, in a file
        # torch.save wrote, at an instruction it does not run: refused. Otherwise the file is foreign.
        if str(error).startswith("Weights only load failed") and ("GLOBAL" in reason or zipfile.is_zipfile(path)):
            raise CheckpointError(f"{path}: refused: the file holds something other than tensors and plain "
                                  f"values, so it was not loaded and nothing in it was run ({reason})") from None
        raise CheckpointError(f"{path}: cannot be read as a checkpoint ({reason})") from None
    except Exception as error:  # a truncated or foreign file
        raise CheckpointError(f"{path}: cannot be read as a checkpoint ({error})") from None
    if not isinstance(payload, dict):
        raise CheckpointError(f"{path}: not an mjdrive checkpoint")
    return payload


def _reason(error: Exception) -> str:
    """torch's reason for refusing a file, without its advice on how to load it anyway."""
    text = str(error).split("\n\nCheck the documentation")[0].split("WeightsUnpickler error:")[-1]
    return text.strip().split("\n\n")[-1].split(". Please use")[0].strip()
