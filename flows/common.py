"""Helpers every flow shares: progress lines, task calls that count cache hits, the task runner.

Progress goes to the standard logger ``t2r.flows`` (the CLI prints it on stderr), apart from
Prefect's own run logs, which the CLI keeps quiet unless ``--debug``.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any, Iterator

from prefect.context import FlowRunContext
from prefect.task_runners import TaskRunner

from t2r.config import Config, ExecutorConfig
from tasks.evaluation import Tally

log = logging.getLogger("t2r.flows")


def progress(message: str) -> None:
    """One progress line (logger ``t2r.flows``, INFO)."""
    log.info(message)


def slug(text: str) -> str:
    """A folder/design name for a prompt: lower case, ``[a-z0-9_]`` only (``frog``, ``red_ant``)."""
    s = re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")
    return s[:40] or "prompt"


def run_task(tally: Tally, task: Any, *args: Any, **kwargs: Any) -> Any:
    """Call ``task`` in the flow process; count its final state in ``tally``; return its result."""
    state = task(*args, return_state=True, **kwargs)
    tally.add(task.name, state)
    return state.result()


def make_runner(cfg: ExecutorConfig) -> TaskRunner:
    """The task runner for ``cfg`` (``flows.runners.make_task_runner``: local process pool, Dask, Ray)."""
    from flows.runners import make_task_runner

    return make_task_runner(cfg)


def hints(cfg: ExecutorConfig):
    """A factory of the per-evaluation resource-hint context (``flows.runners.resource_hints``)."""
    from flows.runners import resource_hints

    return lambda: resource_hints(cfg)


class SharedTaskRunner(TaskRunner):
    """A started task runner lent to subflows: each generation's subflow submits to the evolve flow's
    pool instead of starting its own (Prefect duplicates a flow's runner for every run)."""

    def __init__(self, inner: TaskRunner):
        super().__init__()
        self._inner = inner

    @property
    def name(self) -> str:
        return f"shared-{getattr(self._inner, 'name', 'runner')}" if hasattr(self, "_inner") else "shared"

    def duplicate(self) -> "SharedTaskRunner":
        return type(self)(self._inner)

    def submit(self, task: Any, parameters: dict[str, Any], wait_for: Any = None, dependencies: Any = None):
        return self._inner.submit(task, parameters, wait_for, dependencies)

    def __exit__(self, *exc: Any) -> None:  # the owner (the parent flow) shuts the pool down
        self._started = False

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (with the subflow in a task's context, for a worker) without the pool itself,
        whose queues cannot leave this process; a worker never submits through it."""
        return {k: v for k, v in self.__dict__.items() if k != "_inner"} | {"_inner": None}


def current_runner() -> TaskRunner | None:
    """The task runner of the flow run in progress (None outside a flow)."""
    ctx = FlowRunContext.get()
    return ctx.task_runner if ctx is not None else None


def executor_cfg(cfg: Config, kind: str | None = None, address: str | None = None) -> ExecutorConfig:
    """``cfg.executor`` with ``kind`` / ``address`` replaced when given."""
    update = {k: v for k, v in (("kind", kind), ("address", address)) if v is not None}
    return cfg.executor.model_copy(update=update) if update else cfg.executor


def files_exist(paths: Iterator[str | None] | list[str | None]) -> bool:
    """Whether every non-empty path exists."""
    return all(Path(p).exists() for p in paths if p)
