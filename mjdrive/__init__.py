"""mjdrive: a MuJoCo car testbed for learning to drive.

Importing mjdrive picks EGL for offscreen rendering unless the user already
chose a backend with ``MUJOCO_GL``; this must happen before MuJoCo is imported.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
