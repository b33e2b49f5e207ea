"""What every task shares: its cache policy (with a code version), file hashes, retries, isolation.

Cache keys are ``INPUTS + TASK_SOURCE + CodeVersion(packages)``. Prefect's ``DEFAULT`` adds
``RUN_ID`` and would never survive a new process; ``TASK_SOURCE`` hashes only the task
function's own lines, so :class:`CodeVersion` adds a hash of the ``t2r`` sub-packages the task
calls (every ``.py`` file in them, computed once per process): editing the PPO code invalidates
the evaluations, not the meshes. Inputs are file paths *with their content hashes*; results are
small (paths, hashes, summaries).

Retries (:data:`RETRY`) are for transient failures only (:func:`is_transient`: a provider's
HTTP error, a lost worker or evaluation process), with exponential backoff and jitter. A robot
that is merely bad is not an exception at all: it is an ``Evaluation`` with a failure reason.

:func:`run_isolated` runs a function in a fresh process (forkserver: cheap to start, safe from a
threaded parent) with a wall-clock limit, and kills it when the limit passes: Prefect's own
``timeout_seconds`` cannot interrupt blocking C/torch/MuJoCo code.
"""

from __future__ import annotations

import functools
import hashlib
import multiprocessing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import cloudpickle
from prefect.cache_policies import INPUTS, TASK_SOURCE, CachePolicy
from prefect.tasks import exponential_backoff

import t2r
from t2r.errors import ProviderError

T2R_ROOT = Path(t2r.__file__).resolve().parent


CODE_SUFFIXES = frozenset({".py", ".yaml", ".yml", ".json", ".html"})


@functools.lru_cache(maxsize=None)
def code_version(packages: tuple[str, ...]) -> str:
    """Hash of the sources of the ``t2r`` sub-packages (or modules) ``packages`` and ``t2r.__version__``.

    Every source and data file under each (``*.py``, and the YAML/JSON/HTML the code reads, e.g. the
    bill of materials ``t2r/data/bom.yaml``; sorted by path, with its path) goes into the hash; the
    package's top-level modules (``config.py``, ``errors.py``, ``util/``) and ``data/`` are always
    included, since every stage may use them. Computed once per process.
    """
    names = sorted(set(packages) | {"config.py", "errors.py", "util", "__init__.py", "data"})
    h = hashlib.sha256(t2r.__version__.encode())
    for name in names:
        root = T2R_ROOT / name
        if not root.exists() and not name.endswith(".py"):
            root = T2R_ROOT / f"{name}.py"
        files = (sorted(f for f in root.rglob("*") if f.suffix in CODE_SUFFIXES and f.is_file()) if root.is_dir()
                 else [root] if root.exists() else [])
        for f in files:
            h.update(str(f.relative_to(T2R_ROOT)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


@dataclass
class CodeVersion(CachePolicy):
    """A cache-key part: :func:`code_version` of the ``t2r`` sub-packages a task depends on."""

    packages: tuple[str, ...] = ()

    def compute_key(self, task_ctx: Any, inputs: dict[str, Any], flow_parameters: dict[str, Any],
                    **kwargs: Any) -> Optional[str]:
        return code_version(tuple(self.packages))


def cache_policy(*packages: str, exclude: tuple[str, ...] = ()) -> CachePolicy:
    """``INPUTS (minus exclude) + TASK_SOURCE + CodeVersion(packages)``."""
    inputs = INPUTS
    for name in exclude:
        inputs = inputs - name
    return inputs + TASK_SOURCE + CodeVersion(packages=tuple(packages))


def file_sha256(path: str | Path) -> str:
    """Content hash of a file (a cache-key input beside the path)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def tree_sha256(root: str | Path, pattern: str = "*") -> str:
    """Content hash of every file under ``root`` matching ``pattern`` (relative paths included)."""
    root = Path(root)
    h = hashlib.sha256()
    for f in sorted(p for p in root.rglob(pattern) if p.is_file()):
        h.update(str(f.relative_to(root)).encode())
        h.update(file_sha256(f).encode())
    return h.hexdigest()


# ----------------------------------------------------------------------------- retries
class TransientError(RuntimeError):
    """A failure worth retrying: the evaluation process was lost, a worker went away."""


def is_transient(exc: BaseException) -> bool:
    """Whether a failure is worth a retry (provider HTTP errors, lost processes, connections)."""
    return isinstance(exc, (TransientError, ProviderError, ConnectionError, TimeoutError, EOFError))


def retry_transient(task: Any, task_run: Any, state: Any) -> bool:
    """Prefect ``retry_condition_fn``: retry only :func:`is_transient` failures."""
    try:
        state.result()
    except BaseException as exc:  # noqa: BLE001 - the state's own exception, re-raised by result()
        return is_transient(exc)
    return False


RETRY: dict[str, Any] = {
    "retries": 2,
    "retry_delay_seconds": exponential_backoff(backoff_factor=5),
    "retry_jitter_factor": 0.5,
    "retry_condition_fn": retry_transient,
}


# ----------------------------------------------------------------------------- isolation
class IsolatedTimeout(Exception):
    """The isolated call ran past its limit and its process was killed."""


def _child(conn: Any, payload: bytes) -> None:
    try:
        fn, args, kwargs = cloudpickle.loads(payload)
        conn.send(("ok", fn(*args, **kwargs)))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which decides
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def run_isolated(fn: Callable, *args: Any, timeout_s: float | None = None, **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)`` in a fresh process, killed after ``timeout_s`` (None: no limit).

    ``fn`` and its arguments must be picklable (module-level). Raises :class:`IsolatedTimeout`
    when the limit passes, :class:`TransientError` when the process dies without an answer (a
    segfault, the OOM killer) and ``RuntimeError`` when ``fn`` raised.
    """
    ctx = multiprocessing.get_context("forkserver")
    recv, send = ctx.Pipe(duplex=False)
    payload = cloudpickle.dumps((fn, args, kwargs))
    proc = ctx.Process(target=_child, args=(send, payload), name="t2r-isolated")
    proc.start()
    send.close()
    try:
        if not recv.poll(timeout_s):
            raise IsolatedTimeout(f"ran past {timeout_s:g} s; the evaluation process was killed")
        try:
            status, value = recv.recv()
        except (EOFError, OSError):
            proc.join(5)
            raise TransientError(f"the evaluation process died (exit code {proc.exitcode})") from None
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join()
        recv.close()
    if status == "error":
        raise RuntimeError(value)
    return value
