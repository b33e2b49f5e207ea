"""Task plumbing without a Prefect server: the code version in cache keys, killable isolation,
which failures are retried, and the tasks' cache policies."""

from __future__ import annotations

import os
import time

import pytest

import tasks.common as common
from tasks.common import IsolatedTimeout, TransientError, code_version, is_transient, run_isolated


def test_code_version_follows_the_sources_a_task_depends_on(tmp_path, monkeypatch):
    for sub in ("text2mesh", "rl", "util"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "a.py").write_text(f"X = '{sub}'\n")
    for f in ("config.py", "errors.py", "__init__.py"):
        (tmp_path / f).write_text("")
    monkeypatch.setattr(common, "T2R_ROOT", tmp_path)
    code_version.cache_clear()
    mesh, rl = code_version(("text2mesh",)), code_version(("rl",))
    (tmp_path / "rl" / "a.py").write_text("X = 'changed'\n")
    code_version.cache_clear()
    assert code_version(("text2mesh",)) == mesh  # a PPO edit leaves the mesh stage's key alone ...
    assert code_version(("rl",)) != rl  # ... and changes the evaluation's
    (tmp_path / "util" / "a.py").write_text("X = 'shared'\n")
    code_version.cache_clear()
    assert code_version(("text2mesh",)) != mesh  # shared modules count for every stage
    code_version.cache_clear()
    before = code_version(("geometry",))
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "bom.yaml").write_text("servo: 0.064\n")  # data the code reads counts too
    code_version.cache_clear()
    with_bom = code_version(("geometry",))
    (tmp_path / "data" / "bom.yaml").write_text("servo: 0.070\n")
    code_version.cache_clear()
    assert len({before, with_bom, code_version(("geometry",))}) == 3
    code_version.cache_clear()


def test_cache_policies_leave_out_the_run_id_and_include_the_code_version():
    from tasks.evaluation import evaluate_robot_task
    from tasks.stages import mesh_candidates_task

    for t in (mesh_candidates_task, evaluate_robot_task):
        kinds = {type(p).__name__ for p in t.cache_policy.policies}
        assert kinds == {"Inputs", "TaskSource", "CodeVersion"}, kinds
    inputs = next(p for p in evaluate_robot_task.cache_policy.policies if type(p).__name__ == "Inputs")
    assert {"cfg", "evaluator", "timeout_s"} <= set(inputs.exclude)
    assert evaluate_robot_task.retries == 2 and evaluate_robot_task.retry_jitter_factor == 0.5


def _sleep(s: float) -> int:
    time.sleep(s)
    return os.getpid()


def _die() -> None:
    os._exit(3)


def _raise() -> None:
    raise ValueError("bad robot")


def test_run_isolated_kills_a_call_past_its_limit():
    assert run_isolated(_sleep, 0.0, timeout_s=60) != os.getpid()
    t0 = time.perf_counter()
    with pytest.raises(IsolatedTimeout):
        run_isolated(_sleep, 60.0, timeout_s=1.0)
    assert time.perf_counter() - t0 < 15


def test_lost_process_is_transient_and_errors_are_not():
    with pytest.raises(TransientError):
        run_isolated(_die, timeout_s=60)
    with pytest.raises(RuntimeError, match="bad robot") as info:
        run_isolated(_raise, timeout_s=60)
    assert not is_transient(info.value)
    assert is_transient(TransientError("x")) and is_transient(ConnectionError())
