"""``t2r serve``: schedule files checked line by line, the shipped one resolving, and (integration)
deployments registered on a real ``prefect server start``, a run triggered and executed to Completed."""

from __future__ import annotations

import asyncio
import json
import os
import socket
import shutil
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from flows.serve import FLOWS, load_schedules, serve_schedules
from t2r.cli import app
from t2r.errors import InputError

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
SIZES = ["evolution.initial_population=2", "evolution.top_k=2", "evolution.children=1", "evolution.generations=0"]


def write(path: Path, schedules) -> Path:
    path.write_text(yaml.safe_dump({"schedules": schedules}))
    return path


def entry(**kw):
    base = {"name": "t2m", "flow": "text_to_robot", "cron": "0 3 * * *", "parameters": {"prompts": ["frog"]}}
    return base | kw


@pytest.mark.parametrize("bad, message", [
    (entry(cron="61 * * * *"), "cron"),
    (entry(timezone="Mars/Olympus"), "unknown time zone"),
    (entry(colour="red"), "colour"),
    (entry(name="a/b"), "name"),
    (entry(flow="nope"), "unknown"),
    (entry(flow="flows.nothing:here"), "cannot load"),
    (entry(parameters={"prompt": ["frog"]}), "parameters for flow 'text-to-robot'"),
    (entry(parameters={}), "missing a required argument: 'prompts'"),
    (entry(preset=["quick"], parameters={"prompts": ["frog"], "cfg": {}}), "preset/set need a flow with a cfg"),
])
def test_bad_schedule_entries_are_one_clear_line(tmp_path, bad, message):
    path = write(tmp_path / "s.yaml", [bad])
    with pytest.raises(InputError, match=message) as err:
        serve_schedules(path, "dry_run")
    assert "\n" not in str(err.value)


def test_bad_schedule_files(tmp_path):
    with pytest.raises(InputError, match="not found|No such file"):
        load_schedules(tmp_path / "missing.yaml")
    (tmp_path / "bad.yaml").write_text("schedules: [\n")
    with pytest.raises(InputError, match="not valid YAML"):
        load_schedules(tmp_path / "bad.yaml")
    with pytest.raises(InputError, match="schedules"):
        load_schedules(write(tmp_path / "empty.yaml", []))
    with pytest.raises(InputError, match="used twice: t2m"):
        load_schedules(write(tmp_path / "dup.yaml", [entry(), entry()]))


def test_shipped_schedules_resolve_and_preset_becomes_the_cfg_parameter(tmp_path):
    r = serve_schedules(ROOT / "configs" / "schedules" / "nightly.yaml", "dry_run")
    names = [d["deployment"] for d in r["deployments"]]
    assert names == ["pipeline/nightly-velocity", "pipeline/nightly-energy", "pipeline/weekly-compare"]
    assert {d["cron"] for d in r["deployments"]} == {"0 2 * * *", "0 4 * * *", "0 6 * * sun"}
    assert all(d["entrypoint"] == "flows.pipeline.pipeline" for d in r["deployments"])
    from flows.serve import build_deployments

    dep = build_deployments(load_schedules(write(tmp_path / "e.yaml", [
        {"name": "evo", "flow": "evolve", "cron": "0 1 * * *", "timezone": "Europe/Zurich", "preset": ["energy"],
         "set": ["evolution.generations=3"], "parameters": {"banks": ["b"], "out": "o"}}])))[0]
    assert dep.parameters["cfg"]["preference"]["name"] == "energy"
    assert dep.parameters["cfg"]["evolution"]["generations"] == 3
    sched = dep.schedules[0].schedule
    assert sched.cron == "0 1 * * *" and sched.timezone == "Europe/Zurich"
    assert set(FLOWS) >= {"evolve", "pipeline", "text_to_robot"}
    # flows that fan evaluations out run on cfg.executor's task runner when scheduled
    assert FLOWS["evolve"].endswith("_on_executor") and FLOWS["curriculum"].endswith("_on_executor")


def test_cli_dry_run_and_missing_server(tmp_path, monkeypatch):
    path = write(tmp_path / "s.yaml", [entry()])
    ok = CliRunner().invoke(app, ["serve", str(path), "--dry-run", "--json"])
    assert ok.exit_code == 0, ok.output
    summary = json.loads(ok.stdout.strip().splitlines()[-1])
    assert summary["mode"] == "dry_run" and summary["deployments"][0]["deployment"] == "text-to-robot/t2m"
    both = CliRunner().invoke(app, ["serve", str(path), "--dry-run", "--once"])
    assert both.exit_code == 2 and "at most one of" in both.output
    from prefect.settings import PREFECT_API_URL, temporary_settings

    with temporary_settings(restore_defaults={PREFECT_API_URL}):
        with pytest.raises(InputError, match="needs a Prefect server"):
            serve_schedules(path, "once")


# ----------------------------------------------------------------------------- real server
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def prefect_server(tmp_path):
    """``prefect server start`` on a free 127.0.0.1 port, its database in tmp_path; yields the API URL."""
    port = free_port()
    env = os.environ | {"PREFECT_HOME": str(tmp_path / "server-home"), "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
                        "PREFECT_LOGGING_LEVEL": "WARNING"}
    env.pop("PREFECT_API_URL", None)
    log = open(tmp_path / "server.log", "w")
    proc = subprocess.Popen([str(BIN / "prefect"), "server", "start", "--host", "127.0.0.1", "--port", str(port),
                             "--no-ui"], env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}/api"
    try:
        deadline = time.monotonic() + 240  # idle: ~10 s; beside other jobs on 2 cores it took 166 s
        while True:
            try:
                with urllib.request.urlopen(url + "/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"prefect server did not start: {(tmp_path / 'server.log').read_text()[-800:]}")
            time.sleep(0.5)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


@pytest.mark.integration
def test_deployment_registered_triggered_and_completed(prefect_server, tmp_path):
    from prefect import get_client
    from prefect.deployments import run_deployment
    from prefect.settings import PREFECT_API_URL, temporary_settings

    from t2r.evolution.bench import write_stub_bank

    bank = write_stub_bank(tmp_path / "bank", ("ant", "bug"))
    out = tmp_path / "evolve"
    sched = write(tmp_path / "nightly.yaml", [{
        "name": "nightly-synthetic", "flow": "evolve", "cron": "30 2 * * *", "timezone": "Europe/Zurich",
        "set": SIZES, "tags": ["test"],
        "parameters": {"banks": [str(bank)], "out": str(out), "evaluator": "synthetic",
                       "cache": str(tmp_path / "cache"), "plots": False}}])
    env = os.environ | {"PREFECT_HOME": str(tmp_path / "client-home"), "PREFECT_LOGGING_LEVEL": "WARNING"}
    serve = [str(BIN / "t2r"), "serve", str(sched), "--once", "--api-url", prefect_server, "--json"]

    async def read(call):
        async with get_client() as client:
            return await call(client)

    with temporary_settings({PREFECT_API_URL: prefect_server}):
        reg = serve_schedules(sched, "once")  # register here (the CLI below registers again, idempotently)
        assert reg["mode"] == "once" and reg["api_url"] == prefect_server and reg["deployments"][0]["id"]
        assert not out.exists()  # nothing was due: the cron is at 02:30
        dep = asyncio.run(read(lambda c: c.read_deployment_by_name("evolve-on-executor/nightly-synthetic")))
        assert [s.schedule.cron for s in dep.schedules] == ["30 2 * * *"]
        assert dep.schedules[0].schedule.timezone == "Europe/Zurich" and dep.schedules[0].active
        assert dep.parameters["evaluator"] == "synthetic" and dep.parameters["cfg"]["evolution"]["generations"] == 0
        assert "t2r" in dep.tags and dep.entrypoint == "flows.evolve.evolve_on_executor"
        run = run_deployment("evolve-on-executor/nightly-synthetic", timeout=0)  # a run due now, for the runner below

    served = subprocess.run(serve, env=env, capture_output=True, text=True, timeout=600, cwd=tmp_path)  # a hang guard
    assert served.returncode == 0, served.stderr[-2000:]
    assert json.loads(served.stdout.strip().splitlines()[-1])["deployments"][0]["id"] == reg["deployments"][0]["id"]
    with temporary_settings({PREFECT_API_URL: prefect_server}):
        final = asyncio.run(read(lambda c: c.read_flow_run(run.id))).state
    assert final.is_completed(), final
    summary = json.loads((out / "summary.json").read_text())
    assert summary["evaluated"] == 2 and summary["generations"] == 0

    # for a process worker instead: registered on its work pool (which must exist)
    from prefect.client.schemas.actions import WorkPoolCreate

    with temporary_settings({PREFECT_API_URL: prefect_server}):
        with pytest.raises(InputError, match="work pool 't2r-process' not found"):
            serve_schedules(sched, "pool", pool="t2r-process")
        asyncio.run(read(lambda c: c.create_work_pool(WorkPoolCreate(name="t2r-process", type="process"))))
        serve_schedules(sched, "pool", pool="t2r-process")
        dep = asyncio.run(read(lambda c: c.read_deployment_by_name("evolve-on-executor/nightly-synthetic")))
    assert dep.work_pool_name == "t2r-process" and dep.schedules[0].schedule.cron == "30 2 * * *"

    # a run due now, executed by the process worker infra/prefect-worker.sh starts (in its own process)
    shutil.rmtree(out)
    with temporary_settings({PREFECT_API_URL: prefect_server}):
        run = run_deployment("evolve-on-executor/nightly-synthetic", timeout=0)
    worker = subprocess.run(["bash", str(ROOT / "infra" / "prefect-worker.sh"), "--api", prefect_server,
                             "--pool", "t2r-process", "--run-once"], env=env | {"T2R_VENV": str(BIN.parent)},
                            capture_output=True, text=True,
                            timeout=600)  # a hang guard (loaded: minutes)
    assert worker.returncode == 0, (worker.stdout + worker.stderr)[-2000:]
    with temporary_settings({PREFECT_API_URL: prefect_server}):
        final = asyncio.run(read(lambda c: c.read_flow_run(run.id)))
    assert final.state.is_completed(), final.state
    assert json.loads((out / "summary.json").read_text())["evaluated"] == 2  # written by the worker's flow run
