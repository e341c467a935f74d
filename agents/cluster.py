"""How mjdrive starts or joins Ray, for evaluation episodes and for collection alike.

Ray is optional (the ``ray`` extra). It is used when asked for (``--ray``) or
when ``RAY_ADDRESS`` names a cluster; ``ray.init`` then joins that cluster, or
else starts a local Ray with the CPUs asked for. Either way every Ray worker
gets mjdrive's one-thread settings through the job's ``runtime_env``.
"""

from __future__ import annotations

import os

RAY_INSTALL = "pip install -c constraints.txt -e '.[ray]'"
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl", "LP_NUM_THREADS": "0"}
"""One torch thread, headless EGL and one render thread in every worker process."""


def inherit_worker_env() -> None:
    """Set :data:`WORKER_ENV` in this process's environment (where the user has not), so that the
    worker processes it starts inherit it."""
    for name, value in WORKER_ENV.items():
        os.environ.setdefault(name, value)


def use_ray(asked: bool) -> bool:
    """Whether to run on Ray: asked for, or a cluster named in ``RAY_ADDRESS``."""
    return asked or bool(os.environ.get("RAY_ADDRESS"))


def ray_init_options(cpus: int) -> dict:
    """Keyword arguments for ``ray.init``: join ``RAY_ADDRESS``'s cluster, or start a local Ray
    of ``cpus`` CPUs; the workers' environment set either way."""
    local = {} if os.environ.get("RAY_ADDRESS") else {"num_cpus": cpus}
    return {**local, "log_to_driver": False, "runtime_env": {"env_vars": dict(WORKER_ENV)}}


def import_ray():
    """The ``ray`` module, or an error that says how to install it."""
    try:
        import ray
    except ImportError:
        raise ImportError(f"--ray needs ray installed: {RAY_INSTALL}") from None
    return ray
