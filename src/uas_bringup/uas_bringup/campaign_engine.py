"""Where a campaign's runs are computed: local worker processes, or Ray (this machine or a cluster).

Why two engines: a run is a pure function of (seed, index, mode, duration) (`campaign.run_one`), so any engine that
calls it gives the same rows; only throughput differs. The process pool needs nothing beyond the standard library
and is the default. Ray (https://docs.ray.io) spreads the same calls over every core of a cluster:
`ray.init()` starts a local instance (the same command on a laptop), `--address auto` joins the cluster this
machine belongs to, `--address ray://host:port` a remote one through Ray Client. Ray is an optional extra (a large
wheel), pinned in requirements/ray.txt and installed on first use with a message.

Both engines yield rows as runs finish (unordered), so the campaign streams them to its table and can be resumed.
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

Job = tuple[int, int, str, float]
Row = dict[str, Any]
RAY_REQUIREMENTS = Path(__file__).resolve().parents[3] / "requirements" / "ray.txt"
# Tasks in flight per Ray CPU: enough to keep every worker busy between results, few enough that a 10,000-run
# campaign does not hold 10,000 pending tasks in the driver.
RAY_TASKS_PER_CPU = 2


class ProcessPoolEngine:
    """Runs jobs in `workers` forked processes of this machine (multiprocessing)."""

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError(f"engine.workers: must be >= 1, got {workers}")
        self.workers = workers

    def describe(self) -> str:
        return f"{self.workers} local worker process(es)"

    def map(self, fn: Callable[[Job], Row], jobs: Sequence[Job]) -> Iterator[Row]:
        if not jobs:
            return
        ctx = multiprocessing.get_context("fork")
        # maxtasksperchild: a fresh worker now and then bounds the memory a long campaign can accumulate
        with ctx.Pool(processes=max(1, min(self.workers, len(jobs))), maxtasksperchild=20) as pool:
            yield from pool.imap_unordered(fn, jobs)


def require_ray(install: bool = True) -> ModuleType:
    """The `ray` module; when absent and `install`, pip-installs the pinned extra first (saying so)."""
    try:
        import ray
    except ImportError:
        if not install:
            raise
        if not RAY_REQUIREMENTS.is_file():
            raise ImportError("Ray is not installed: pip install 'ray[default]' at the version pinned in the "
                              "project's requirements/ray.txt") from None
        cmd = [sys.executable, "-m", "pip", "install", "-q", "-c", str(RAY_REQUIREMENTS.with_name("python.txt")),
               "-r", str(RAY_REQUIREMENTS)]
        print(f"uas-campaign: Ray is an optional extra and not installed; installing it (first use only): "
              f"{' '.join(cmd)}", file=sys.stderr, flush=True)
        subprocess.run(cmd, check=True)
        import ray
    return ray


class RayEngine:
    """Runs jobs as Ray tasks. address None: a local Ray instance (`ray.init()`, bound to 127.0.0.1), else
    `ray.init(address)`; `init_kwargs` go to ray.init (e.g. `num_cpus`)."""

    def __init__(self, address: str | None = None, install: bool = True, **init_kwargs: Any) -> None:
        self.ray = require_ray(install)
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")   # nothing leaves the machine
        self.address = address
        if not self.ray.is_initialized():
            kwargs = {"include_dashboard": False, "log_to_driver": False, **init_kwargs}
            if address is None:   # a local instance serves only this machine: bind it to loopback
                kwargs.setdefault("_node_ip_address", "127.0.0.1")
            try:
                self.ray.init(address=address, **kwargs)
            except Exception as exc:
                # A local Ray gives its raylet a fixed 30 s to register (ray/_private/node.py); on an overloaded
                # machine that can pass. One more try, said out loud; a second failure is raised.
                if address is not None or "timed out during startup" not in str(exc):
                    raise
                print(f"uas-campaign: Ray start-up timed out ({exc}); trying once more", file=sys.stderr)
                self.ray.shutdown()
                self.ray.init(address=address, **kwargs)
        self.workers = max(1, int(self.ray.cluster_resources().get("CPU", 1)))

    def describe(self) -> str:
        return f"Ray ({self.address or 'local'}, {self.workers} CPU(s))"

    def map(self, fn: Callable[[Job], Row], jobs: Sequence[Job]) -> Iterator[Row]:
        remote = self.ray.remote(num_cpus=1, max_retries=1)(fn)
        pending = list(jobs)
        pending.reverse()   # pop() from the end: jobs start in the campaign's order
        limit = RAY_TASKS_PER_CPU * self.workers
        running: list = []
        while pending or running:
            while pending and len(running) < limit:
                running.append(remote.remote(pending.pop()))
            done, running = self.ray.wait(running, num_returns=1)
            yield from self.ray.get(done)

    def shutdown(self) -> None:
        self.ray.shutdown()
