"""The campaign on Ray (`make campaign RAY=auto|local|ADDRESS`): one Ray task per episode.

Each task runs deploy/campaign_episode.run_episode on whichever node Ray gives it; the episode
makes its own network namespace there (the node's launcher, as root), and returns its record
with its files as bytes, so results are gathered the same way as in the local pool and no
shared file system is needed. Every node must have this checkout at the same path, built
(`make gen`, the level tables, build/sim/vf-sim) — docs/campaign.md.

Nothing leaves the machine on its own account: usage statistics are off
(RAY_USAGE_STATS_ENABLED=0, set before ray is imported), the dashboard is not started, and
`local` starts a private cluster on 127.0.0.1 that ray.shutdown() ends. One task asks for one
CPU, so a node runs as many episodes at a time as it has CPUs (`ray start --num-cpus`).
"""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Any, Callable

from .campaign_episode import EpisodeSpec

ROOT = Path(__file__).resolve().parents[1]


def init(address: str, num_cpus: int | None = None) -> Any:
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    import ray

    env = {"env_vars": {"PYTHONPATH": f"{ROOT}:{ROOT / 'gen' / 'lcmtypes' / 'python'}",
                        "RAY_USAGE_STATS_ENABLED": "0"}}
    if address == "local":
        ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, _node_ip_address="127.0.0.1",
                 runtime_env=env, log_to_driver=False, configure_logging=False)
    else:
        ray.init(address=address, runtime_env=env, log_to_driver=False, configure_logging=False)
    return ray


def _episode(spec: EpisodeSpec) -> dict[str, Any]:
    from .campaign_episode import run_episode
    return run_episode(spec)


def run_ray(eps: list[EpisodeSpec], address: str, stop: threading.Event,
            sink: Callable[[dict[str, Any]], None], num_cpus: int | None = None) -> None:
    try:
        ray = init(address, num_cpus)
    except Exception as e:  # ray raises ConnectionError, ValueError, RuntimeError for a bad address
        from verifsa.core.errors import VerifsaError
        raise VerifsaError(f"ray: cannot start or join the cluster {address[:200]!r}: {str(e)[:200]}") from None
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(_episode)
        refs = {task.remote(e): e for e in eps}
        pending = list(refs)
        while pending:
            if stop.is_set():
                for r in pending:
                    ray.cancel(r)   # KeyboardInterrupt in the task: run_episode ends its launcher
            done, pending = ray.wait(pending, num_returns=1, timeout=0.5)
            for r in done:
                try:
                    sink(ray.get(r))
                except (ray.exceptions.TaskCancelledError, ray.exceptions.RayTaskError,
                        ray.exceptions.WorkerCrashedError) as e:
                    from dataclasses import asdict
                    spec = refs[r]
                    status = "interrupted" if stop.is_set() else "failed"
                    sink({"spec": asdict(spec), "name": spec.name, "status": status,
                          "reason": f"ray: {type(e).__name__}: {str(e)[:200]}", "files": {}})
            if stop.is_set() and pending:
                done, pending = ray.wait(pending, num_returns=len(pending), timeout=30)
                for r in done:
                    try:
                        sink(ray.get(r))
                    except Exception as e:
                        from dataclasses import asdict
                        spec = refs[r]
                        sink({"spec": asdict(spec), "name": spec.name, "status": "interrupted",
                              "reason": f"ray: {type(e).__name__}: {str(e)[:200]}", "files": {}})
                break
    finally:
        ray.shutdown()
