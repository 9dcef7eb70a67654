"""The runner's Ray backend (``--backend ray``, the optional ``[ray]`` extra): one Ray task per participant.

Ray is started the way ``ray.init`` does by default: it joins the cluster ``RAY_ADDRESS`` names, or
starts a local one with ``workers`` CPUs (what the tests use: Ray 2.x no longer has a ``local_mode``).
Each task asks for one CPU, so a cluster runs as many participants at once as it has CPUs; a task
runs the same job function as the local backend, in a worker process that keeps its view of the
study between tasks. Workers import this package from the driver's ``sys.path`` (passed as the
workers' ``PYTHONPATH``), so an uninstalled checkout works as it does locally.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from mindmeld_lfd.errors import ConfigError


def require_ray():
    """The ``ray`` module, or a ConfigError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--backend ray needs Ray: pip install 'mindmeld-lfd[ray]' (or pip install 'ray>=2'); "
            "--backend local needs nothing more"
        ) from None
    return ray


def _start(ray, workers: int) -> bool:
    """Start or join Ray; True when this call started it (and so shuts it down)."""
    if ray.is_initialized():
        return False
    path = os.pathsep.join(p for p in sys.path if p and os.path.isdir(p))
    env = {"PYTHONPATH": path, "OMP_NUM_THREADS": "1"}
    if os.environ.get("RAY_ADDRESS"):
        ray.init(runtime_env={"env_vars": env}, log_to_driver=False)
    else:
        previous = {k: os.environ.get(k) for k in env}
        os.environ.update(env)  # a local cluster's workers inherit the driver's environment
        try:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
        finally:
            for k, v in previous.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    return True


@contextmanager
def ray_session(workers: int):
    """Ray started (or joined) for the duration; shut down at the end when this started it."""
    ray = require_ray()
    started = _start(ray, workers)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def run_ray_jobs(job: Callable[..., str], args: list[tuple], workers: int) -> Iterator[str]:
    """Run ``job(*a)`` for every ``a`` of ``args`` as Ray tasks; yield each result as it finishes."""
    with ray_session(workers) as ray:
        remote = ray.remote(num_cpus=1, max_retries=0)(job)
        pending = [remote.remote(*a) for a in args]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
