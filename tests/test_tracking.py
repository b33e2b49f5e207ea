"""MLflow tracking of evolution runs: two real (synthetic-evaluator) evolutions logged to SQLite
and read back with MlflowClient — runs, nesting, tags, params, metrics, the stepped reward curve,
artifacts, idempotency, a resumed run, secrets left out, MLflow's log lines kept quiet — and one
real `mlflow server` process on 127.0.0.1 receiving a smoke evolution."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from t2r.config import load_config
from t2r.errors import InputError
from t2r.evolution.bench import write_stub_bank
from t2r.evolution.loop import load_generations, run_evolution
from t2r.evolution.synthetic import SyntheticEvaluator
from t2r.tracking.evolution_data import diversity, genome_distance, load_evolution
from t2r.tracking.flatten import flatten, is_secret, redact
from t2r.tracking.mlflow_log import (
    client_for,
    finish_parent_run,
    log_batched,
    log_evolution_run,
    quiet,
    start_parent_run,
    tracking_uri_for,
)

SIZES = ["evolution.initial_population=6", "evolution.top_k=4", "evolution.children=4", "evolution.workers=1"]
SECRET = "sk-DO-NOT-LOG-12345"
CURVE = [{"iteration": i, "frames": 512 * i, "mean_reward": 0.01 * i, "episode_return": 2.0 * i,
          "terrain_mean_level": 0.5 * i, "eval": ({"mean_return": 7.5, "distance_m": 1.25} if i == 2 else None)}
         for i in (1, 2, 3)]


@contextmanager
def fd_output():
    """Everything written to file descriptors 1 and 2 meanwhile (what a user would see)."""
    got: dict[str, str] = {}
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            yield got
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            tmp.seek(0)
            got["text"] = tmp.read().decode(errors="replace")


def evolve(root: Path, preference: str, generations: int = 2, out: Path | None = None, sizes: list[str] = SIZES):
    """A small real evolution (synthetic evaluator, shared archive) for ``preference``."""
    bank = root / "bank"
    if not bank.exists():
        write_stub_bank(bank, ("ant", "bug", "cat"))
    cfg = load_config([preference], overrides=sizes + [f"evolution.generations={generations}"])
    out = out or root / f"evo-{preference}"
    summary = run_evolution([bank], cfg, out, SyntheticEvaluator(write_policy=True), cache=root / "cache")
    return out, cfg, summary


def migrated_store(tmp_path_factory, workdir: Path) -> str:
    """A tracking URI for ``workdir`` whose database is a copy of an empty one migrated once per
    session (MLflow's first connection runs its migrations: seconds)."""
    template = tmp_path_factory.getbasetemp() / "mlflow-template"
    if not (template / "mlflow.db").exists():
        with quiet():
            client_for(tracking_uri_for(template, None)).search_experiments()
    workdir.mkdir(parents=True, exist_ok=True)
    shutil.copy2(template / "mlflow.db", workdir / "mlflow.db")
    return tracking_uri_for(workdir, None)


def hand_written_robot_files(out: Path) -> str:
    """A URDF folder with a mesh and a PPO ``train/metrics.json`` (with a curve and terrain levels)
    in the best robot's archive work folder, as the PPO evaluator writes them; returns its hash."""
    s = json.loads((out / "summary.json").read_text())
    work = Path(s["cache"]) / "work" / f"{s['best']['hash']}_{s['inner_hash']}"
    (work / "robot" / "meshes").mkdir(parents=True, exist_ok=True)
    (work / "robot" / "robot.urdf").write_text('<robot name="r"><link name="base"/></robot>')
    (work / "robot" / "meshes" / "base.stl").write_text("solid base\nendsolid base\n")
    (work / "train").mkdir(exist_ok=True)
    (work / "train" / "metrics.json").write_text(json.dumps({
        "curve": CURVE, "eval": {"mean_return": 9.0, "terrain": {"mean_level": 2.5, "eval_level": 3,
                                                                 "by_type": {"stairs": 2.0}}}}))
    return s["best"]["hash"]


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """Two preferences evolved and logged (nested under one pipeline run) to a fresh SQLite store."""
    root = tmp_path_factory.mktemp("tracking")
    runs = {}
    for pref in ("velocity", "energy"):
        runs[pref] = evolve(root, pref)
    curve_hash = hand_written_robot_files(runs["velocity"][0])
    uri = tracking_uri_for(root / "work", None)
    with fd_output() as printed:
        parent = start_parent_run(tracking_uri=uri, experiment="study", run_name="pipeline",
                                  tags={"prompts": "frog, bread", "prefect.flow_run_id": "abc-123",
                                        "api_token": SECRET}, config=runs["velocity"][1].model_dump(mode="json"),
                                  key=str(root / "work"))
        results = {}
        for pref, (out, cfg, _) in runs.items():
            config = cfg.model_dump(mode="json")
            config["text2mesh"]["meshy"]["api_key"] = SECRET  # as if a secret had reached the config
            results[pref] = log_evolution_run(out, tracking_uri=uri, experiment="study", run_name=pref,
                                              tags={"preference": pref, "prefect.flow_run_id": "abc-123"},
                                              config=config, parent_run_id=parent)
        comparison = finish_parent_run(tracking_uri=uri, run_id=parent, metrics={"wall_s": 1.5})
    from mlflow.tracking import MlflowClient

    return {"root": root, "uri": uri, "runs": runs, "results": results, "parent": parent, "printed": printed,
            "comparison": comparison, "curve_hash": curve_hash, "client": MlflowClient(tracking_uri=uri)}


def search(client, exp_id: str, kind: str, extra: str = "") -> list:
    return client.search_runs([exp_id], f"tags.`t2r.kind` = '{kind}'" + extra, max_results=1000)


# ----------------------------------------------------------------------------- pure parts
def test_flatten_leaves_secrets_out_and_keeps_the_rest():
    cfg = {"text2mesh": {"meshy": {"api_key": SECRET, "api_key_env": "MESHY_API_KEY", "mode": "preview"}},
           "auth": {"Token": SECRET}, "secrets": {"a": SECRET}, "ppo": {"lr": 3e-4, "hidden": [64, 64]},
           "empty": {}, "x": None}
    flat = flatten(cfg)
    assert flat == {"text2mesh.meshy.mode": "preview", "ppo.lr": "0.0003", "ppo.hidden": "[64, 64]",
                    "empty": "{}", "x": "None"}
    assert SECRET not in json.dumps(redact(cfg))
    assert is_secret("a.password") and is_secret("client_secret") and not is_secret("evolution.keep_best")


def test_log_batched_respects_mlflow_batch_limits():
    class Recorder:
        def __init__(self):
            self.calls = []

        def log_batch(self, run_id, metrics, params, tags):
            self.calls.append((len(metrics), len(params), len(tags)))

    rec = Recorder()
    n = log_batched(rec, "r", params={f"p{i}": "v" for i in range(250)}, tags={"t": "1"},
                    metrics={f"m{i}": float(i) for i in range(1500)}, curves={"c": [(s, 1.0) for s in range(400)]})
    assert n == len(rec.calls) == 3
    assert all(m <= 1000 and p <= 100 and t <= 100 and m + p + t <= 1000 for m, p, t in rec.calls)
    assert [sum(c[i] for c in rec.calls) for i in range(3)] == [1900, 250, 1]


def test_diversity_and_genome_distance():
    a = {"body": "ant", "upper": {"source": "ant", "length_step": 0, "axis": "y"},
         "lower": {"source": "ant", "length_step": 0, "axis": "y"}}
    b = {"body": "bug", "upper": {"source": "ant", "length_step": 9, "axis": "x"},
         "lower": {"source": "bug", "length_step": 0, "axis": "y"}}
    assert genome_distance(a, a) == 0.0
    assert genome_distance(a, b) == pytest.approx((1 + 0 + 1 + 1 + 1 + 0 + 0) / 7)
    d = diversity([a, b, a])
    assert d["diversity_distinct_genomes"] == 2 and d["diversity_distinct_bodies"] == 2
    assert d["diversity_distinct_designs"] == 2
    assert d["diversity_mean_pairwise_distance"] == pytest.approx(2 * genome_distance(a, b) / 3)


def test_tracking_uri_default_and_bad_inputs(tmp_path):
    assert tracking_uri_for(tmp_path, None) == f"sqlite:///{tmp_path.resolve()}/mlflow.db"
    assert tracking_uri_for(tmp_path, "http://127.0.0.1:5000") == "http://127.0.0.1:5000"
    with pytest.raises(InputError, match="mlruns"):
        tracking_uri_for(tmp_path, "./mlruns")
    with pytest.raises(InputError, match="not an evolution run"):
        log_evolution_run(tmp_path, tracking_uri=tracking_uri_for(tmp_path, None), experiment="x", run_name="x")
    assert not (tmp_path / "mlflow.db").exists()  # nothing created for bad input


# ----------------------------------------------------------------------------- logged runs
def test_runs_nest_pipeline_evolution_generation_robot(logged):
    c, res = logged["client"], logged["results"]
    exp = c.get_experiment_by_name("study")
    assert exp.artifact_location.startswith((logged["root"] / "work" / "mlartifacts").as_uri())
    pipeline = c.get_run(logged["parent"])
    assert pipeline.data.tags["t2r.kind"] == "pipeline" and pipeline.info.status == "FINISHED"
    assert pipeline.data.tags["prompts"] == "frog, bread" and pipeline.data.tags["prefect.flow_run_id"] == "abc-123"
    assert pipeline.data.tags["code_version"] and pipeline.data.metrics["wall_s"] == 1.5
    evos = search(c, exp.experiment_id, "evolution")
    assert sorted(r.data.tags["preference"] for r in evos) == ["energy", "velocity"]
    for pref, (out, cfg, summary) in logged["runs"].items():
        evo = c.get_run(res[pref]["parent_run_id"])
        assert evo.data.tags["mlflow.parentRunId"] == logged["parent"] and evo.info.run_name == pref
        assert evo.data.tags["t2r.out_dir"] == str(out.resolve()) and evo.data.tags["t2r.best_hash"] == summary["best"]["hash"]
        gens = search(c, exp.experiment_id, "generation", f" and tags.`mlflow.parentRunId` = '{evo.info.run_id}'")
        assert sorted(int(g.data.tags["t2r.generation"]) for g in gens) == [0, 1, 2]
        robots = search(c, exp.experiment_id, "robot", f" and tags.`t2r.out_dir` = '{out.resolve()}'")
        assert len(robots) == summary["evaluated"] == len(res[pref]["robot_runs"])
        gen_of = {g.info.run_id: int(g.data.tags["t2r.generation"]) for g in gens}
        states = load_generations(out)
        for r in robots:  # each robot under the generation that first evaluated it
            h = r.data.tags["t2r.genome_hash"]
            born = min(st["generation"] for st in states if h in st["evaluations"])
            assert gen_of[r.data.tags["mlflow.parentRunId"]] == born == int(r.data.params["origin.generation"])
            assert r.data.tags["t2r.in_final_population"] == str(h in states[-1]["population"]).lower()


def test_the_pipeline_run_of_a_workdir_is_reused(logged):
    """A second pipeline run of the same workdir (key) reopens its MLflow run; another workdir gets its own."""
    uri, key = logged["uri"], str(logged["root"] / "work")
    with fd_output():
        again = start_parent_run(tracking_uri=uri, experiment="study", run_name="pipeline", key=key)
        other = start_parent_run(tracking_uri=uri, experiment="study", run_name="pipeline", key=key + "-other")
        finish_parent_run(tracking_uri=uri, run_id=again, compare=False)
        finish_parent_run(tracking_uri=uri, run_id=other, compare=False)
    assert again == logged["parent"] and other != logged["parent"]


def test_params_config_and_generation_metrics(logged):
    c = logged["client"]
    out, cfg, summary = logged["runs"]["velocity"]
    evo = c.get_run(logged["results"]["velocity"]["parent_run_id"])
    p = evo.data.params
    assert len(p) > 100  # more than one log_batch of params
    assert p["evolution.top_k"] == "4" and p["preference.name"] == "velocity" and p["preference.w_velocity"] == "20.0"
    assert p["evolution.length_levels"] == json.dumps(cfg.evolution.length_levels)
    path = c.download_artifacts(evo.info.run_id, "config.json", str(logged["root"] / "dl-config"))
    config = json.loads(Path(path).read_text())
    assert config["evolution"] == cfg.model_dump(mode="json")["evolution"]
    # the per-generation statistics: on each generation run, and stepped by generation on the evolution run
    states = load_generations(out)
    hist = c.get_metric_history(evo.info.run_id, "best_fitness")
    assert [(m.step, m.value) for m in sorted(hist, key=lambda m: m.step)] == \
        [(st["generation"], pytest.approx(st["stats"]["best"])) for st in states]
    gen2 = c.get_run(logged["results"]["velocity"]["generation_runs"]["2"])
    m, st = gen2.data.metrics, states[2]
    for key, stat in (("best_fitness", "best"), ("mean_fitness", "mean"), ("q1_fitness", "q1"), ("q3_fitness", "q3")):
        assert m[key] == pytest.approx(st["stats"][stat])
    assert 1 <= m["diversity_distinct_bodies"] <= 3 and 0 <= m["diversity_mean_pairwise_distance"] <= 1
    pop = st["population"]
    assert m["mean_velocity_term"] == pytest.approx(sum(st["evaluations"][h]["velocity_term"] for h in pop) / len(pop))
    assert m["children_mutation"] + m["children_crossover"] == 4
    assert evo.data.metrics["final.best_fitness"] == pytest.approx(summary["best"]["fitness"])
    assert evo.data.metrics["final.evaluated"] == summary["evaluated"]


def test_robot_params_metrics_reward_curve_and_artifacts(logged):
    c, h = logged["client"], logged["curve_hash"]
    out, cfg, summary = logged["runs"]["velocity"]
    run = c.get_run(logged["results"]["velocity"]["robot_runs"][h])
    genome = summary["best"]["genome"]
    p, m = run.data.params, run.data.metrics
    assert p["genome.body"] == genome["body"] and p["genome.lower.length_step"] == str(genome["lower"]["length_step"])
    assert p["genome.upper.axis"] == genome["upper"]["axis"] and p["genome.hash"] == h
    assert m["fitness"] == pytest.approx(summary["best"]["fitness"])
    assert m["velocity_term"] == pytest.approx(summary["best"]["velocity_term"]) and "eval.gait_hz" in m
    assert m["terrain.mean_level"] == 2.5 and m["terrain.eval_level"] == 3 and m["terrain.by_type.stairs"] == 2.0
    # the learning curve, stepped by PPO iteration
    curve = sorted(c.get_metric_history(run.info.run_id, "train.mean_reward"), key=lambda x: x.step)
    assert [(x.step, x.value) for x in curve] == [(1, 0.01), (2, 0.02), (3, pytest.approx(0.03))]
    assert [x.step for x in c.get_metric_history(run.info.run_id, "train.terrain_mean_level")] == [1, 2, 3]
    assert [(x.step, x.value) for x in c.get_metric_history(run.info.run_id, "validation.mean_return")] == [(2, 7.5)]
    files = {f.path for f in c.list_artifacts(run.info.run_id)}
    assert {"genome.json", "evaluation.json", "robot", "train", "policy"} <= files
    assert {f.path for f in c.list_artifacts(run.info.run_id, "robot/meshes")} == {"robot/meshes/base.stl"}
    assert "robot/robot.urdf" in {f.path for f in c.list_artifacts(run.info.run_id, "robot")}
    dl = Path(c.download_artifacts(run.info.run_id, "genome.json", str(logged["root"] / "dl-genome")))
    assert json.loads(dl.read_text()) == genome
    # another robot: no URDF or curve in the synthetic evaluator's folder, no policy (only the best's)
    other = next(r for k, r in logged["results"]["velocity"]["robot_runs"].items() if k != h)
    assert {f.path for f in c.list_artifacts(other)} == {"genome.json", "evaluation.json"}
    assert c.get_metric_history(other, "train.mean_reward") == []


def test_figures_and_preference_comparison_logged(logged):
    c = logged["client"]
    evo = logged["results"]["energy"]["parent_run_id"]
    assert {f.path for f in c.list_artifacts(evo, "figures")} == {"figures/fitness.png", "figures/pareto.png"}
    assert {"summary.json", "evaluations.csv", "evolve.json", "config.json"} <= {f.path for f in c.list_artifacts(evo)}
    parent = logged["parent"]
    assert {f.path for f in c.list_artifacts(parent, "comparison")} == {"comparison/compare.png",
                                                                        "comparison/compare.json"}
    comp = logged["comparison"]
    assert [p["preference"] for p in comp["preferences"]] == ["velocity", "energy"]
    for p in comp["preferences"]:
        summary = logged["runs"][p["preference"]][2]
        assert p["runs"] == 1 and p["best_fitness"] == pytest.approx(summary["best"]["fitness"])
        assert p["best_robot"] == summary["best"]["name"]


def test_secrets_and_mlflow_lines_stay_out(logged):
    c = logged["client"]
    exp = c.get_experiment_by_name("study")
    for run in c.search_runs([exp.experiment_id], max_results=1000):
        blob = json.dumps([run.data.params, run.data.tags])
        assert SECRET not in blob and "api_key" not in blob and "api_token" not in blob
    for pref in ("velocity", "energy"):
        evo = logged["results"][pref]["parent_run_id"]
        for name in ("config.json", "evolve.json"):
            text = Path(c.download_artifacts(evo, name, str(logged["root"] / f"dl-{pref}-{name}"))).read_text()
            assert SECRET not in text and "api_key" not in text
    printed = logged["printed"]["text"]
    assert not re.search(r"\b(INFO|WARNING)\b|Warning:|mlflow|alembic", printed, re.I), printed


def test_a_second_call_adds_nothing_and_a_resumed_run_adds_only_its_new_generation(logged):
    c, uri = logged["client"], logged["uri"]
    exp = c.get_experiment_by_name("study").experiment_id
    before = len(c.search_runs([exp], max_results=1000))
    out, cfg, _ = logged["runs"]["energy"]
    first = logged["results"]["energy"]
    again = log_evolution_run(out, tracking_uri=uri, experiment="study", run_name="energy", tags={},
                              config=cfg.model_dump(mode="json"), parent_run_id=logged["parent"])
    assert again["created"] == {"evolution_run": 0, "generation_runs": 0, "robot_runs": 0}
    assert again["parent_run_id"] == first["parent_run_id"] and again["robot_runs"] == first["robot_runs"]
    assert len(c.search_runs([exp], max_results=1000)) == before
    assert len(c.get_metric_history(first["parent_run_id"], "best_fitness")) == 3
    assert len(c.get_metric_history(first["parent_run_id"], "final.best_fitness")) == 1
    # a run that goes on for one more generation, in another experiment of the same store
    root = logged["root"]
    out2, cfg2, s2 = evolve(root, "general", generations=1, out=root / "evo-resume")
    (out2 / "summary.json").unlink()  # as while a run is still going: its generation files so far
    one = log_evolution_run(out2, tracking_uri=uri, experiment="resume", run_name="general", tags={}, config={})
    assert one["created"]["generation_runs"] == 2 and one["created"]["robot_runs"] == s2["evaluated"]
    evo = c.get_run(one["parent_run_id"])
    assert evo.data.metrics["final.best_fitness"] == pytest.approx(s2["best"]["fitness"])
    assert evo.data.tags["t2r.best_hash"] == s2["best"]["hash"] and evo.data.tags["preference"] == "general"
    out2, cfg2, s3 = evolve(root, "general", generations=2, out=out2)
    two = log_evolution_run(out2, tracking_uri=uri, experiment="resume", run_name="general", tags={}, config={})
    assert two["parent_run_id"] == one["parent_run_id"]
    assert two["created"] == {"evolution_run": 0, "generation_runs": 1, "robot_runs": s3["evaluated"] - s2["evaluated"]}
    hist = c.get_metric_history(two["parent_run_id"], "best_fitness")
    assert sorted(m.step for m in hist) == [0, 1, 2]
    assert sorted(m.step for m in c.get_metric_history(two["parent_run_id"], "final.best_fitness")) == [1, 2]
    evo = c.get_run(two["parent_run_id"])
    assert evo.data.params["evolution.generations"] == "1"  # params are write-once: the first value stays
    assert evo.data.tags["t2r.final_generation"] == "2"


def test_an_unfinished_robot_run_is_made_again(logged, tmp_path):
    """A crash in the middle of logging leaves a RUNNING robot run: the next call replaces it."""
    c, uri = logged["client"], logged["uri"]
    out, cfg, _ = logged["runs"]["velocity"]
    res = logged["results"]["velocity"]
    h, rid = next(iter(res["robot_runs"].items()))
    c.update_run(rid, status="RUNNING")
    again = log_evolution_run(out, tracking_uri=uri, experiment="study", run_name="velocity", tags={},
                              config=cfg.model_dump(mode="json"), parent_run_id=logged["parent"])
    assert again["created"]["robot_runs"] == 1 and again["robot_runs"][h] != rid
    assert c.get_run(rid).info.lifecycle_stage == "deleted"
    res["robot_runs"][h] = again["robot_runs"][h]


def test_load_evolution_reads_the_folder(logged):
    out, _, summary = logged["runs"]["velocity"]
    data = load_evolution(out)
    assert data.preference == "velocity" and data.final_generation == 2
    assert len(data.robots) == summary["evaluated"] and [p.name for p in data.figures()] == ["fitness.png", "pareto.png"]
    best = next(r for r in data.robots if r.hash == summary["best"]["hash"])
    assert best.urdf is not None and best.urdf.name == "robot.urdf" and best.policy is not None


# ----------------------------------------------------------------------------- real server
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.integration
def test_real_mlflow_server_receives_a_smoke_evolution(tmp_path, tmp_path_factory, capfd):
    import httpx
    from mlflow.tracking import MlflowClient

    mlflow_bin = Path(sys.executable).parent / "mlflow"
    if not mlflow_bin.exists():
        pytest.skip(f"{mlflow_bin}: no mlflow command in this environment")
    port = free_port()
    migrated_store(tmp_path_factory, tmp_path / "server")  # a migrated database: the server starts sooner
    # no job runner (MLflow's GenAI jobs): a process less to start on 2 cores
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"}
    log = open(tmp_path / "server.log", "wb")
    proc = subprocess.Popen(
        [str(mlflow_bin), "server", "--host", "127.0.0.1", "--port", str(port), "--workers", "1",
         "--backend-store-uri", f"sqlite:///{tmp_path / 'server' / 'mlflow.db'}",
         "--artifacts-destination", str(tmp_path / "server-artifacts")],
        stdout=log, stderr=subprocess.STDOUT, env=env, cwd=tmp_path, start_new_session=True)
    uri = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 180  # ≈ 15 s on an idle 2-core machine; far more under load
        while True:
            try:
                if httpx.get(f"{uri}/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"mlflow server did not start: {(tmp_path / 'server.log').read_text()[-2000:]}")
            time.sleep(0.5)
        out, cfg, summary = evolve(tmp_path, "velocity", generations=1, sizes=[
            "evolution.initial_population=4", "evolution.top_k=3", "evolution.children=2", "evolution.workers=1"])
        hand_written_robot_files(out)
        capfd.readouterr()
        res = log_evolution_run(out, tracking_uri=uri, experiment="smoke", run_name="velocity",
                                tags={"preference": "velocity"}, config=cfg.model_dump(mode="json"))
        c = MlflowClient(tracking_uri=uri)
        exp = c.get_experiment_by_name("smoke")
        runs = c.search_runs([exp.experiment_id], max_results=1000)
        kinds = sorted(r.data.tags["t2r.kind"] for r in runs)
        assert kinds.count("evolution") == 1 and kinds.count("generation") == 2
        assert kinds.count("robot") == summary["evaluated"]
        evo = c.get_run(res["parent_run_id"])
        assert evo.data.tags["preference"] == "velocity" and evo.data.params["evolution.top_k"] == "3"
        assert evo.data.metrics["final.best_fitness"] == pytest.approx(summary["best"]["fitness"])
        best = res["robot_runs"][summary["best"]["hash"]]
        assert [m.step for m in c.get_metric_history(best, "train.mean_reward")] == [1, 2, 3]
        assert "robot/robot.urdf" in {f.path for f in c.list_artifacts(best, "robot")}
        dl = Path(c.download_artifacts(best, "genome.json", str(tmp_path / "dl")))
        assert json.loads(dl.read_text()) == summary["best"]["genome"]
        assert any((tmp_path / "server-artifacts").rglob("robot.urdf"))  # stored by the server
        again = log_evolution_run(out, tracking_uri=uri, experiment="smoke", run_name="velocity", tags={}, config={})
        assert sum(again["created"].values()) == 0
        printed = capfd.readouterr()
        assert "View run" not in printed.out + printed.err and "INFO" not in printed.out + printed.err
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()
        shutil.rmtree(tmp_path / "server-artifacts", ignore_errors=True)
