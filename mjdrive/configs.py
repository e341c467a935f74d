"""Overriding frozen dataclass configs from ``key=value`` strings.

Every task and training config is a (nested) frozen dataclass whose defaults
are the seed papers' values. Users change them from the command line with
dotted keys (``dqn.lr=3e-4``, ``task.traffic=0``); a misspelt key is an error
that lists the valid ones, never silently ignored.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from typing import Any


def parse_overrides(pairs: list[str]) -> dict[str, str]:
    """``["a.b=1", "c=x"]`` -> ``{"a.b": "1", "c": "x"}``; raises ValueError on a pair without '='."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"config overrides look like key=value, got {pair!r}")
        out[key.strip()] = value.strip()
    return out


def override(config, overrides: dict[str, Any]):
    """A copy of the dataclass ``config`` with dotted ``overrides`` applied.

    String values are parsed to the field's type (int, float, bool, tuple, str);
    nested dataclasses are reached with dots. Unknown keys raise ValueError
    naming the valid keys at that level.
    """
    for key, value in overrides.items():
        config = _set(config, key.split("."), value, key)
    validate = getattr(config, "validate", None)
    if callable(validate):
        validate()
    return config


def flatten(config, prefix: str = "") -> dict[str, Any]:
    """``{dotted key: value}`` of every leaf field, for logs and checkpoints."""
    out = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            out.update(flatten(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = list(value) if isinstance(value, tuple) else value
    return out


def from_flat(config, flat: dict[str, Any]):
    """Rebuild ``config`` (a default instance) with the leaf values of :func:`flatten`."""
    return override(config, {k: json.dumps(v) if isinstance(v, (list, tuple)) else v for k, v in flat.items()})


def _set(config, path: list[str], value, full_key: str):
    names = {f.name: f for f in dataclasses.fields(config)}
    head = path[0]
    if head not in names:
        valid = ", ".join(sorted(names))
        raise ValueError(f"unknown config key {full_key!r}: {type(config).__name__} has {valid}")
    current = getattr(config, head)
    if len(path) > 1:
        if not dataclasses.is_dataclass(current):
            raise ValueError(f"config key {full_key!r}: {head} is a value, not a group")
        return dataclasses.replace(config, **{head: _set(current, path[1:], value, full_key)})
    if dataclasses.is_dataclass(current):
        raise ValueError(f"config key {full_key!r} is a group; set one of its fields")
    hints = typing.get_type_hints(type(config))
    return dataclasses.replace(config, **{head: _parse(value, hints.get(head, type(current)), current, full_key)})


def _parse(value, hint, current, key: str):
    if not isinstance(value, str):
        if isinstance(current, tuple):  # one value where a tuple is expected is a tuple of one
            return tuple(value) if isinstance(value, (list, tuple)) else (value,)
        return value
    try:
        if isinstance(current, bool):
            lowered = value.lower()
            if lowered not in ("true", "false", "1", "0"):
                raise ValueError
            return lowered in ("true", "1")
        if isinstance(current, int):
            return int(value)
        if isinstance(current, float):
            return float(value)
        if isinstance(current, tuple):
            return _parse_tuple(value)
        if current is None and hint is not None:
            return None if value.lower() == "none" else value
    except (ValueError, json.JSONDecodeError):
        raise ValueError(f"config key {key!r} must be a {type(current).__name__}, got {value!r}") from None
    return value


def _parse_tuple(text: str) -> tuple:
    """A tuple from JSON-like text, as users write it: ``[10, 20]``, ``(10, 20)``, ``(10,)``,
    ``10, 20`` or a single ``10``."""
    text = text.strip()
    if text.startswith("(") and text.endswith(")"):
        text = text[1:-1]
    elif text.startswith("[") and text.endswith("]"):
        text = text[1:-1]
    text = text.strip().removesuffix(",")  # Python's one-element tuple, (10,)
    parsed = json.loads(f"[{text}]".replace("(", "[").replace(")", "]"))
    return tuple(tuple(v) if isinstance(v, list) else v for v in parsed)
