"""Task runners from ``cfg.executor``: where a flow's mapped evaluations run.

- ``local`` (default): Prefect's ``ProcessPoolTaskRunner`` on this machine, one worker per
  ``cpus_per_task`` cores (or ``max_workers``). Evaluations run in processes, so a task timeout
  can stop blocking C/torch code and a crashing robot cannot take the flow down.
- ``dask``: prefect-dask's ``DaskTaskRunner``: a temporary ``distributed.LocalCluster`` (one
  single-threaded worker process per slot), or the scheduler at ``address`` (``tcp://host:8786``).
- ``ray``: prefect-ray's ``RayTaskRunner``: a temporary local Ray instance, or the cluster at
  ``address`` (``ray://host:10001`` through Ray Client, or ``auto`` on a cluster node).

Per-evaluation resource hints (``cpus_per_task``, ``gpus_per_task``) apply to tasks submitted
inside :func:`resource_hints` (Ray: ``remote_options(num_cpus=, num_gpus=)``; Dask: resource
annotations, which the local cluster's workers declare and a remote cluster's workers must
declare too: ``dask worker ADDRESS --resources "CPU=4 GPU=1"``, see infra/dask-worker.sh).
Dask workers must not be daemonic processes (an evaluation runs in a child process of its own):
the local cluster is made so, remote workers need ``DASK_DISTRIBUTED__WORKER__DAEMON=False``.

Ray and Dask are imported only when chosen; a missing package is a one-line :class:`InputError`.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
from typing import Any, Iterator

from prefect.task_runners import ProcessPoolTaskRunner, TaskRunner

from t2r.config import ExecutorConfig
from t2r.errors import InputError
from t2r.evolution.pool import worker_init

KINDS = ("local", "dask", "ray")
_DASK_SCHEMES = ("tcp", "tls", "ws", "wss", "inproc", "ucx")
_HOST_PORT = re.compile(r"^[A-Za-z0-9_.\-\[\]:]+:\d+$")


def cores() -> int:
    """CPU cores this process may use (the affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - macOS / Windows
        return max(1, os.cpu_count() or 1)


def worker_count(cfg: ExecutorConfig) -> int:
    """Parallel evaluation slots of a local pool or local cluster: ``max_workers``, else cores / CPUs per task."""
    if cfg.max_workers is not None:
        return int(cfg.max_workers)
    return max(1, cores() // max(1, math.ceil(cfg.cpus_per_task)))


def _check(cfg: ExecutorConfig) -> None:
    """Reject a kind or address that cannot work, with one clear line."""
    if cfg.kind not in KINDS:
        raise InputError(f"executor.kind {cfg.kind!r}: choose one of {', '.join(KINDS)}")
    addr = cfg.address
    if addr is None:
        return
    if cfg.kind == "local":
        raise InputError(f"executor.address {addr!r} needs executor.kind dask or ray (local runs on this machine)")
    scheme = addr.split("://", 1)[0].lower() if "://" in addr else None
    if cfg.kind == "ray":
        if not (scheme == "ray" or addr == "auto" or (scheme is None and _HOST_PORT.match(addr))):
            raise InputError(f"executor.address {addr!r}: a Ray address is ray://HOST:10001, HOST:6379 or auto")
    elif not (scheme in _DASK_SCHEMES or (scheme is None and _HOST_PORT.match(addr))):
        raise InputError(f"executor.address {addr!r}: a Dask scheduler address is tcp://HOST:8786")


def _dask_resources(cfg: ExecutorConfig) -> dict[str, float]:
    """The Dask resources one evaluation claims (only those asked beyond the default of 1 CPU)."""
    res: dict[str, float] = {}
    if cfg.cpus_per_task != 1.0:
        res["CPU"] = float(cfg.cpus_per_task)
    if cfg.gpus_per_task > 0:
        res["GPU"] = float(cfg.gpus_per_task)
    return res


def _ray_options(cfg: ExecutorConfig) -> dict[str, float]:
    """Ray ``@remote`` options of one evaluation."""
    opts: dict[str, float] = {"num_cpus": float(cfg.cpus_per_task)}
    if cfg.gpus_per_task > 0:
        opts["num_gpus"] = float(cfg.gpus_per_task)
    return opts


def local_dask_cluster(**kwargs: Any):
    """A ``distributed.LocalCluster`` whose worker processes are not daemons, so that each
    evaluation can run in its own killable child process (Dask's default daemonic workers may not
    start processes; remote workers need ``DASK_DISTRIBUTED__WORKER__DAEMON=False``, which
    infra/dask-worker.sh sets)."""
    import dask
    import distributed

    with dask.config.set({"distributed.worker.daemon": False}):
        return distributed.LocalCluster(**kwargs)


def make_task_runner(cfg: ExecutorConfig) -> TaskRunner:
    """A Prefect task runner for ``cfg`` (not started: pass it to ``flow.with_options(task_runner=...)``)."""
    _check(cfg)
    if cfg.kind == "local":
        return ProcessPoolTaskRunner(max_workers=worker_count(cfg), initializer=worker_init)
    if cfg.kind == "dask":
        try:
            from prefect_dask import DaskTaskRunner
        except ImportError as exc:
            raise InputError(f"executor.kind dask needs prefect-dask and dask[distributed] ({exc})") from None
        if cfg.address is not None:
            return DaskTaskRunner(address=cfg.address)
        n = worker_count(cfg)
        worker_res = {"CPU": float(cfg.cpus_per_task)}
        if cfg.gpus_per_task:
            worker_res["GPU"] = float(cfg.gpus_per_task)
        cluster = {"n_workers": n, "threads_per_worker": 1, "processes": True, "resources": worker_res,
                   "dashboard_address": ":0"}
        return DaskTaskRunner(cluster_class=local_dask_cluster, cluster_kwargs=cluster)
    try:
        from prefect_ray import RayTaskRunner
    except ImportError as exc:
        raise InputError(f"executor.kind ray needs ray and prefect-ray ({exc})") from None
    if cfg.address is not None:
        return RayTaskRunner(address=cfg.address)
    n = worker_count(cfg)
    return RayTaskRunner(init_kwargs={"num_cpus": max(1, math.ceil(n * cfg.cpus_per_task)),
                                      "include_dashboard": False})


@contextlib.contextmanager
def resource_hints(cfg: ExecutorConfig) -> Iterator[dict[str, Any]]:
    """Around ``task.submit`` / ``task.map``: each evaluation claims ``cpus_per_task`` / ``gpus_per_task``.

    Yields the options applied (``{}`` for the local pool, where the pool size already fits
    the cores to the CPUs per task).
    """
    if cfg.kind == "ray":
        from prefect_ray.context import remote_options

        opts = _ray_options(cfg)
        with remote_options(**opts):
            yield opts
    elif cfg.kind == "dask":
        import dask

        res = _dask_resources(cfg)
        if res:
            with dask.annotate(resources=res):
                yield {"resources": res}
        else:
            yield {}
    else:
        yield {}


def describe(cfg: ExecutorConfig) -> dict[str, Any]:
    """A summary for logs and run summaries: kind, address (or ``local cluster``), workers, hints."""
    _check(cfg)
    return {"kind": cfg.kind, "address": cfg.address or ("this machine" if cfg.kind == "local" else "local cluster"),
            "workers": None if cfg.address else worker_count(cfg),
            "cpus_per_task": cfg.cpus_per_task, "gpus_per_task": cfg.gpus_per_task}
