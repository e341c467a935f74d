"""mjdrive: a MuJoCo car testbed for learning to drive.

Importing mjdrive picks EGL for offscreen rendering unless the user already
chose a backend with ``MUJOCO_GL``; this must happen before MuJoCo is imported.
It also renders in the calling thread (``LP_NUM_THREADS=0``: Mesa's llvmpipe
otherwise starts one render thread per core in every process) unless the user
set ``LP_NUM_THREADS``. Measured on 2 cores (docs/benchmarks.md): the pixel
task's evaluation 1.5x faster in one process and 1.2x in two workers; a
640 x 360 video without sensors 1.2x slower; the supervisor's film with
sensors the same.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

__version__ = "0.1.0"
