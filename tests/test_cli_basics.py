"""CLI contract: --help, --show-config, --json last line, one-line errors with exit codes."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from t2r.cli import app

runner = CliRunner()


def t2r(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run the real console entry point in a subprocess (what a user runs)."""
    return subprocess.run(
        [sys.executable, "-m", "t2r.cli", *args], capture_output=True, text=True, timeout=300,
        env={**os.environ, **(env or {})},
    )


def test_help_lists_commands():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for cmd in ("mesh", "config", "bench"):
        assert cmd in result.output


def test_show_config_yaml_and_json():
    result = runner.invoke(app, ["mesh", "--show-config", "-p", "smoke", "--set", "text2mesh.seed=3"])
    assert result.exit_code == 0, result.output
    assert "seed: 3" in result.output and "resolution: 48" in result.output
    result = runner.invoke(app, ["mesh", "--show-config", "--json"])
    cfg = json.loads(result.output.strip().splitlines()[-1])
    assert cfg["text2mesh"]["provider"] == "procedural"


def test_bad_config_key_is_one_line_exit_2():
    proc = t2r("mesh", "frog", "--set", "text2mesh.nope=1", "--out", "/tmp/never-written")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "text2mesh.nope" in lines[0]
    assert "Traceback" not in proc.stderr


def test_bad_prompt_exit_2(tmp_path):
    out = tmp_path / "o"
    for args in (["   "], ["word " * 40]):
        proc = t2r("mesh", *args, "--out", str(out))
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.startswith("error: prompt")
        assert not out.exists()


def test_missing_input_file_exit_2(tmp_path):
    out = tmp_path / "o"
    proc = t2r("mesh", "--provider", "file", "--input", str(tmp_path / "missing.stl"), "--out", str(out))
    assert proc.returncode == 2
    assert "missing.stl" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


def test_unknown_provider_exit_2(tmp_path):
    proc = t2r("mesh", "frog", "--provider", "dalle", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "unknown mesh provider 'dalle'" in proc.stderr


def test_internal_error_exit_1_and_debug_traceback(monkeypatch):
    import t2r.text2mesh.pipeline as pipeline

    def boom(*a, **k):
        raise RuntimeError("kaboom")

    monkeypatch.setattr(pipeline, "generate_candidates", boom)
    result = runner.invoke(app, ["mesh", "frog", "--out", "/tmp/x"])
    assert result.exit_code == 1
    assert "internal error: RuntimeError: kaboom" in result.output
    assert "Traceback" not in result.output
    result = runner.invoke(app, ["mesh", "frog", "--out", "/tmp/x", "--debug"])
    assert result.exit_code == 1 and "Traceback" in result.output


def test_the_resource_trackers_exit_notice_stays_quiet(monkeypatch):
    """The resource tracker (its own process) warns about pool semaphores at exit; the CLI's
    environment, which every process it starts inherits, keeps that notice (only) quiet."""
    import os
    import subprocess
    import sys

    from t2r.cli import quiet_libraries

    monkeypatch.delenv("PYTHONWARNINGS", raising=False)
    code = ("import warnings; warnings.warn('resource_tracker: There appear to be 3 leaked semaphore objects'); "
            "warnings.warn('real')")
    loud = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ))
    assert "leaked semaphore" in loud.stderr
    quiet_libraries(False)
    quiet = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ))
    assert "leaked semaphore" not in quiet.stderr and "real" in quiet.stderr

def test_importing_the_simulation_keeps_the_warning_filters():
    """dm-control's composer turns on every DeprecationWarning when imported; t2r imports it so that
    the process's filters stay as they were (else torchrl's notices reach the terminal)."""
    import os
    import subprocess
    import sys

    loud = "any(f[0] == 'always' and f[2] is DeprecationWarning and f[3] is None for f in warnings.filters)"
    code = ("import warnings; import t2r.robot.model, t2r.sim.task, t2r.sim.batched; "
            f"print({loud}); import dm_control.composer.environment; print({loud})")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True,
                         env={**os.environ, "MUJOCO_GL": "egl"})
    assert out.stdout.split() == ["False", "False"]  # a later plain import finds the module loaded
    raw = subprocess.run([sys.executable, "-c", f"import warnings, dm_control.composer.environment; print({loud})"],
                         capture_output=True, text=True, timeout=120, check=True, env={**os.environ, "MUJOCO_GL": "egl"})
    assert raw.stdout.strip() == "True"  # what a plain import does
