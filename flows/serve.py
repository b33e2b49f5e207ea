"""Scheduled deployments from a YAML schedule file (``t2r serve``), on a Prefect server.

A schedule file (``configs/schedules/*.yaml``) lists deployments::

    schedules:
      - name: nightly-velocity          # deployment name (unique in the file)
        flow: evolve                    # a name of FLOWS, or an importable "module:flow"
        cron: "0 2 * * *"               # when (cron, in ``timezone``)
        timezone: Europe/Zurich         # IANA name (default UTC)
        preset: [quick, velocity]       # for flows taking ``cfg``: the resolved config is passed
        set: [evolution.generations=3]  #   as their ``cfg`` parameter (resolved at registration)
        parameters: {banks: [runs/frog/robots/frog/robot], out: runs/nightly/velocity}
        tags: [nightly]                 # optional; also description, paused

Each entry becomes ``flow.to_deployment(name, schedules=[Cron(cron, timezone)], parameters)``
(entrypoint by module path, so any process with the package installed can load it). Modes:

- serve (default): register them and execute their runs here until interrupted (Prefect's
  ``serve``; schedules are paused when it stops);
- ``once``: register them, execute the runs due now, wait for them, exit (schedules stay active);
- ``pool``: register them on a process work pool, for a worker (``infra/prefect-worker.sh``);
- ``dry_run``: check the file and the flows' parameters; contact no server.

Schedules need a real Prefect server (``infra/prefect-server.sh``, ``PREFECT_API_URL``); the
ephemeral one a plain ``t2r run`` starts cannot run schedules.
"""

from __future__ import annotations

import asyncio
import importlib
import inspect
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from t2r.errors import InputError

#: Short flow names usable in schedule files (module:attribute, imported on use).
FLOWS: dict[str, str] = {
    "text_to_robot": "flows.text_to_robot:text_to_robot",
    "evolve": "flows.evolve:evolve_on_executor",  # evolve on cfg.executor's task runner
    "curriculum": "flows.curriculum:curriculum_on_executor",  # on cfg.executor's task runner
    "compare_preferences": "flows.compare:compare_preferences",
    "experiment": "flows.experiment:experiment",
    "pipeline": "flows.pipeline:pipeline",
}
Mode = Literal["serve", "once", "pool", "dry_run"]


class ScheduleEntry(BaseModel):
    """One scheduled deployment."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.\-]+$")
    flow: str = Field(min_length=1)
    cron: str
    timezone: str = "UTC"
    parameters: dict[str, Any] = Field(default_factory=dict)
    preset: list[str] = Field(default_factory=list, description="presets of the flow's cfg parameter")
    set: list[str] = Field(default_factory=list, description="dotted overrides of the flow's cfg parameter")
    description: str | None = None
    tags: list[str] = Field(default_factory=list)
    paused: bool = False

    @field_validator("cron")
    @classmethod
    def _cron(cls, value: str) -> str:
        from prefect.client.schemas.schedules import CronSchedule

        CronSchedule(cron=value)  # raises ValueError with the reason
        return value

    @field_validator("timezone")
    @classmethod
    def _tz(cls, value: str) -> str:
        from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

        try:
            ZoneInfo(value)
        except (ZoneInfoNotFoundError, ValueError):
            raise ValueError(f"unknown time zone {value!r} (an IANA name such as UTC or Europe/Zurich)") from None
        return value


class ScheduleFile(BaseModel):
    """A schedule file: its deployments."""

    model_config = ConfigDict(extra="forbid")

    schedules: list[ScheduleEntry] = Field(min_length=1)


def load_schedules(path: str | Path) -> list[ScheduleEntry]:
    """The entries of a schedule file; a bad file is one :class:`InputError` line."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise InputError(f"schedule file {p}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise InputError(f"schedule file {p}: not valid YAML ({str(exc).splitlines()[0]})") from None
    try:
        entries = ScheduleFile.model_validate(data if data is not None else {}).schedules
    except ValidationError as exc:
        e = exc.errors()[0]
        where = ".".join(str(x) for x in e["loc"])
        raise InputError(f"schedule file {p}: {where}: {e['msg']}") from None
    names = [e.name for e in entries]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"schedule file {p}: deployment name(s) used twice: {', '.join(dup)}")
    return entries


def resolve_flow(name: str):
    """The Prefect flow a schedule names (a key of :data:`FLOWS` or ``module:attribute``)."""
    from prefect import Flow

    target = FLOWS.get(name, name)
    if ":" not in target:
        raise InputError(f"flow {name!r}: unknown; use one of {', '.join(FLOWS)} or module:flow")
    module, attr = target.split(":", 1)
    try:
        obj = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise InputError(f"flow {name!r}: cannot load {target} ({type(exc).__name__}: {exc})") from None
    if not isinstance(obj, Flow):
        raise InputError(f"flow {name!r}: {target} is not a Prefect flow")
    return obj


def flow_parameters(flow, entry: ScheduleEntry) -> dict[str, Any]:
    """The deployment's parameters: the entry's, plus ``cfg`` resolved from ``preset``/``set`` when
    the flow takes one; unknown or missing parameters fail here, not at 2 a.m."""
    from t2r.config import load_config

    sig = inspect.signature(flow.fn)
    params = dict(entry.parameters)
    if "cfg" in sig.parameters and "cfg" not in params:
        params["cfg"] = load_config(entry.preset, None, entry.set).model_dump(mode="json")
    elif entry.preset or entry.set:
        raise InputError(f"schedule {entry.name!r}: preset/set need a flow with a cfg parameter not given in "
                         f"parameters (flow {flow.name!r} takes {', '.join(sig.parameters)})")
    try:
        sig.bind(**params)
    except TypeError as exc:
        raise InputError(f"schedule {entry.name!r}: parameters for flow {flow.name!r}: {exc} "
                         f"(it takes {', '.join(sig.parameters)})") from None
    return params


def build_deployments(entries: list[ScheduleEntry], pool: str | None = None) -> list[Any]:
    """The ``RunnerDeployment`` of each entry (not registered yet)."""
    from prefect.deployments.runner import EntrypointType
    from prefect.schedules import Cron

    out = []
    for e in entries:
        flow = resolve_flow(e.flow)
        out.append(flow.to_deployment(
            e.name, schedules=[Cron(e.cron, timezone=e.timezone)], parameters=flow_parameters(flow, e),
            description=e.description or f"{flow.name} on cron {e.cron} ({e.timezone}), from t2r serve",
            tags=["t2r", *e.tags], paused=e.paused, work_pool_name=pool,
            entrypoint_type=EntrypointType.MODULE_PATH))
    return out


def api_url() -> str | None:
    """The Prefect API this process talks to (None: the ephemeral one)."""
    from prefect.settings import PREFECT_API_URL

    return PREFECT_API_URL.value() or None


def _describe(entries: list[ScheduleEntry], deployments: list[Any]) -> list[dict[str, Any]]:
    return [{"deployment": f"{d.flow_name}/{d.name}", "flow": e.flow, "entrypoint": d.entrypoint, "cron": e.cron,
             "timezone": e.timezone, "parameters": e.parameters, "preset": e.preset, "set": e.set,
             "paused": e.paused}
            for e, d in zip(entries, deployments)]


async def _register_and_run_due(deployments: list[Any], limit: int | None) -> list[str]:
    """Register the deployments with a runner, run what is due now once, wait for it."""
    from prefect.runner import Runner

    runner = Runner(name="t2r-serve-once", pause_on_shutdown=False, limit=limit)
    ids = [str(await runner.aadd_deployment(d)) for d in deployments]
    await runner.start(run_once=True)
    return ids


async def _register_on_pool(deployments: list[Any], pool: str) -> list[str]:
    from prefect import get_client
    from prefect.exceptions import ObjectNotFound

    async with get_client() as client:
        try:
            wp = await client.read_work_pool(pool)
        except ObjectNotFound:
            raise InputError(f"work pool {pool!r} not found; start a worker with bash infra/prefect-worker.sh "
                             f"--pool {pool} (it creates it) or: prefect work-pool create {pool} --type process") from None
    if wp.type != "process":
        raise InputError(f"work pool {pool!r} is of type {wp.type!r}; t2r serve --pool needs a process pool")
    return [str(await d.aapply(work_pool_name=pool)) for d in deployments]


def serve_schedules(path: str | Path, mode: Mode = "serve", *, pool: str | None = None,
                    limit: int | None = None) -> dict[str, Any]:
    """Register (and, except for ``pool`` / ``dry_run``, execute) the schedule file's deployments.

    Returns a summary: ``schedule_file``, ``mode``, ``api_url``, ``deployments`` (name, flow,
    cron, timezone, parameters, and ``id`` once registered).
    """
    if mode not in ("serve", "once", "pool", "dry_run"):
        raise InputError(f"mode {mode!r}: choose serve, once, pool or dry_run")
    if (mode == "pool") != (pool is not None):
        raise InputError("a work pool is given exactly in pool mode (t2r serve FILE --pool NAME)")
    entries = load_schedules(path)
    deployments = build_deployments(entries, pool if mode == "pool" else None)
    summary: dict[str, Any] = {"schedule_file": str(path), "mode": mode, "api_url": api_url(),
                               "deployments": _describe(entries, deployments)}
    if mode == "dry_run":
        return summary
    if summary["api_url"] is None:
        raise InputError("t2r serve needs a Prefect server (schedules do not run on the ephemeral one): "
                         "bash infra/prefect-server.sh, then export PREFECT_API_URL=http://127.0.0.1:4200/api "
                         "or pass --api-url")
    if mode == "serve":
        from prefect import serve

        serve(*deployments, limit=limit, print_starting_message=True)
        return summary
    ids = asyncio.run(_register_and_run_due(deployments, limit) if mode == "once"
                      else _register_on_pool(deployments, pool))
    for d, i in zip(summary["deployments"], ids):
        d["id"] = i
    return summary
