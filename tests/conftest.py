"""Test-wide settings: headless EGL rendering, chosen before any test imports MuJoCo."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
