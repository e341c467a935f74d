"""Experiment runs for the reproduction scripts: one ``mjdrive train`` run per (task, algo, seed).

A script that compares algorithms or seeds calls :func:`train_run` for each run; a run
directory that already holds a finished run is left alone, and an interrupted one resumes,
so rerunning a script picks up where it stopped.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from agents.learner.checkpoints import load_policy_file
from agents.registry import train_config
from mjdrive.configs import parse_overrides


def finished(out: Path, task: str, overrides: list[str] = ()) -> bool:
    """Whether ``out`` holds a run that reached its config's budget (frames, or else episodes)."""
    if not (out / "policy.pt").exists():
        return False
    run = train_config(task, parse_overrides(list(overrides))).run
    policy = load_policy_file(out / "policy.pt")
    return policy.frames >= run.frames if run.frames else policy.episodes >= run.episodes


def train_run(task: str, algo: str, seed: int, out: Path, overrides: list[str] = ()) -> None:
    """Train ``task`` with ``algo`` and ``seed`` into ``out`` in a subprocess (``mjdrive train``,
    one core), logging to ``out``.log beside it; skipped when already finished."""
    if finished(out, task, overrides):
        return
    command = [sys.executable, "-m", "agents.cli", "train", task, "--algo", algo, "--seed", str(seed),
               "--out", str(out), *overrides]
    if (out / "state.pt").exists():
        command.append("--resume")
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.parent / f"{out.name}.log", "a") as log:  # a resumed run adds to its log
        subprocess.run(command, check=True, stdout=log, stderr=subprocess.STDOUT)
