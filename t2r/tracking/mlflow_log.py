"""Log an evolution run (and the pipeline run holding it) to MLflow, from one process, in batches.

Layout in the tracking store (one experiment per study):

* **pipeline run** (optional, :func:`start_parent_run` / :func:`finish_parent_run`): one per flow
  run; tags (preference(s), prompts, Prefect flow-run id, git sha, code version), the full config
  as ``config.json``, its flattened params; at the end the preference comparison of the
  evolution runs under it (``comparison/compare.png``, ``compare.json``).
* **evolution run** (``t2r.kind=evolution``), nested under the pipeline run when one is given:
  config params and ``config.json``, the per-generation population statistics as metrics stepped
  by generation (``best_fitness``, ``mean_fitness``, ...), the result (``final.*``), the figures
  the run wrote (``figures/fitness.png``, ``figures/pareto.png``), ``summary.json`` and
  ``evaluations.csv``.
* **generation runs** (``t2r.kind=generation``) under it: best / mean / quartile fitness,
  diversity, reward terms, operator counts, timing; ``generation.json``.
* **robot runs** (``t2r.kind=robot``) under the generation that first evaluated them: genome
  params and ``genome.json``, fitness terms and evaluation metrics, terrain levels, the PPO
  learning curve stepped by iteration (``train.*``, ``validation.*``), the URDF folder with its
  meshes (``robot/``), ``train/metrics.json`` and ``reward_curve.png``, the policy (by
  ``tracking.policies``).

Every run carries ``t2r.out_dir`` (the evolution folder); generation and robot runs also
``t2r.generation`` / ``t2r.genome_hash``. A second call on the same folder finds its runs by
these tags and adds no run, param or metric twice (a resumed evolution adds only its new
generations and robots); a run left unfinished by a crash is deleted and made again.

Only the flow process calls this (SQLite takes one writer at a time). MLflow is imported lazily
(it costs seconds); its INFO lines and warnings are held back while these functions run, its
telemetry is off and it prints no run URLs (``MLFLOW_DISABLE_TELEMETRY`` and
``MLFLOW_SUPPRESS_PRINTING_URL_TO_STDOUT``, set if unset).
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
import subprocess
import tempfile
import time
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from t2r.errors import InputError, PipelineError
from t2r.tracking.evolution_data import EvolutionData, RobotData, load_evolution
from t2r.tracking.flatten import (
    MAX_METRICS_PER_BATCH,
    MAX_PARAMS_PER_BATCH,
    MAX_TAGS_PER_BATCH,
    chunks,
    clean_key,
    finite,
    flatten,
    redact,
    safe_tags,
)

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")  # no network beyond the tracking URI
# a server URI would make every finished run print "View run ... at: URL" on stdout (and cost a request)
os.environ.setdefault("MLFLOW_SUPPRESS_PRINTING_URL_TO_STDOUT", "true")

KIND, OUT_DIR, GENERATION, GENOME_HASH = "t2r.kind", "t2r.out_dir", "t2r.generation", "t2r.genome_hash"
PARENT_KEY, PARENT_TAG = "t2r.pipeline", "mlflow.parentRunId"  # (a tag name holding "key" would be dropped as a secret)
_QUIET = ("mlflow", "alembic", "sqlalchemy", "urllib3", "git")


# ----------------------------------------------------------------------------- URIs, clients
def tracking_uri_for(workdir: str | Path, uri: str | None) -> str:
    """``uri`` when given (a server ``http://HOST:PORT`` or a database URI), else
    ``sqlite:///<workdir>/mlflow.db`` (its artifacts go beside it, in ``<workdir>/mlartifacts``)."""
    if uri is not None and str(uri).strip():
        uri = str(uri).strip()
        if "://" not in uri or uri.startswith("file:"):
            raise InputError(f"tracking URI {uri!r}: give sqlite:///PATH/mlflow.db or http://HOST:PORT "
                             "(MLflow's ./mlruns file store is deprecated)")
        return uri
    return f"sqlite:///{(Path(workdir).expanduser().resolve() / 'mlflow.db').as_posix()}"


def sqlite_path(uri: str) -> Path | None:
    """The database file of a ``sqlite:///`` URI (None for other URIs)."""
    return Path(uri[len("sqlite:///"):]) if uri.startswith("sqlite:///") else None


def artifact_location(uri: str, experiment: str) -> str | None:
    """Where an experiment created here keeps its artifacts: beside a SQLite database
    (``<db dir>/mlartifacts/<experiment>``); a server decides for itself (None)."""
    db = sqlite_path(uri)
    if db is None:
        return None
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", experiment).strip("._") or "experiment"
    return (db.parent / "mlartifacts" / slug).as_uri()


@contextmanager
def quiet() -> Iterator[None]:
    """MLflow's (and its database layer's) INFO lines and warnings held back; loggers set to DEBUG
    (``--debug``) are left alone. Levels are restored afterwards. (MLflow sets its logger to INFO
    when first imported, so it is imported first.)"""
    import mlflow  # noqa: F401

    saved = {}
    for name in _QUIET:
        lg = logging.getLogger(name)
        if lg.level in (logging.NOTSET, logging.INFO):
            saved[name] = lg.level
            lg.setLevel(logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        for name, level in saved.items():
            logging.getLogger(name).setLevel(level)


def check_reachable(uri: str, timeout_s: float = 5.0) -> None:
    """For an ``http(s)://`` URI: its ``/health`` answers, else ``InputError`` (MLflow's own client
    would retry for minutes)."""
    if not uri.startswith(("http://", "https://")):
        return
    import httpx

    try:
        r = httpx.get(uri.rstrip("/") + "/health", timeout=timeout_s)
    except httpx.HTTPError as exc:
        raise InputError(f"tracking server {uri}: not reachable ({type(exc).__name__}); start it "
                         "(infra/mlflow-server.sh) or check --tracking-uri") from None
    if r.status_code >= 400:
        raise InputError(f"tracking server {uri}: /health answered {r.status_code}; is it an MLflow server?")


def client_for(uri: str):
    """An ``MlflowClient`` on ``uri`` (a SQLite database's folder is created; a server must answer)."""
    db = sqlite_path(uri)
    if db is not None:
        db.parent.mkdir(parents=True, exist_ok=True)
    check_reachable(uri)
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=uri)


def experiment_id(client, name: str, uri: str) -> str:
    """The id of experiment ``name`` (created, with its artifacts beside a SQLite database; restored
    if deleted)."""
    from mlflow.exceptions import MlflowException

    if not name or len(name) > 500:
        raise InputError(f"experiment name {name!r}: give 1–500 characters")
    exp = client.get_experiment_by_name(name)
    if exp is None:
        try:
            return client.create_experiment(name, artifact_location=artifact_location(uri, name))
        except MlflowException:  # created meanwhile by another process
            exp = client.get_experiment_by_name(name)
            if exp is None:
                raise
    if exp.lifecycle_stage == "deleted":
        client.restore_experiment(exp.experiment_id)
    return exp.experiment_id


def code_tags(tags: dict[str, str] | None = None) -> dict[str, str]:
    """``tags`` plus ``code_version`` (the t2r version) and ``git_sha`` (of the checkout t2r runs from,
    when it is one) where missing."""
    from t2r import __version__

    out = dict(tags or {})
    out.setdefault("code_version", __version__)
    if "git_sha" not in out:
        try:
            sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, text=True,
                                 capture_output=True, timeout=5, check=False).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            sha = ""
        if re.fullmatch(r"[0-9a-f]{40}", sha):
            out["git_sha"] = sha
    return out


# ----------------------------------------------------------------------------- batching
def _now_ms() -> int:
    return int(time.time() * 1000)


def log_batched(client, run_id: str, *, params: dict[str, str] | None = None, tags: dict[str, str] | None = None,
                metrics: dict[str, float] | None = None, step: int = 0,
                curves: dict[str, list[tuple[int, float]]] | None = None) -> int:
    """Log params, tags, metrics at ``step`` and stepped ``curves`` in as few ``log_batch`` calls as
    MLflow's limits allow (100 params, 100 tags, 1000 entities per call); returns the calls made."""
    from mlflow.entities import Metric, Param, RunTag

    ts = _now_ms()
    ms = [Metric(clean_key(k), float(v), ts, int(step)) for k, v in (metrics or {}).items()]
    for key, points in (curves or {}).items():
        ms += [Metric(clean_key(key), float(v), ts, int(s)) for s, v in points]
    ps = [Param(clean_key(k), v) for k, v in (params or {}).items()]
    tg = [RunTag(k, v) for k, v in safe_tags(tags or {}).items()]
    p_chunks, t_chunks = list(chunks(ps, MAX_PARAMS_PER_BATCH)), list(chunks(tg, MAX_TAGS_PER_BATCH))
    calls = 0
    while p_chunks or t_chunks or ms:
        p = p_chunks.pop(0) if p_chunks else []
        t = t_chunks.pop(0) if t_chunks else []
        room = MAX_METRICS_PER_BATCH - len(p) - len(t)
        m, ms = ms[:room], ms[room:]
        client.log_batch(run_id, metrics=m, params=p, tags=t)
        calls += 1
    return calls


def _search(client, experiment: str, filter_string: str) -> list:
    """Every active run of ``experiment`` matching ``filter_string`` (all pages)."""
    out, token = [], None
    while True:
        page = client.search_runs([experiment], filter_string=filter_string, max_results=1000, page_token=token)
        out.extend(page)
        token = page.token
        if not token:
            return out


def _quote(value: str) -> str | None:
    """``value`` as a search-filter string literal (None when it holds both quote characters)."""
    if "'" not in value:
        return f"'{value}'"
    if '"' not in value:
        return f'"{value}"'
    return None


def runs_of(client, experiment: str, out_dir: str) -> list:
    """The active runs this module made for the evolution folder ``out_dir``."""
    q = _quote(out_dir)
    if q is not None:
        return _search(client, experiment, f"tags.`{OUT_DIR}` = {q}")
    return [r for r in _search(client, experiment, f"tags.`{KIND}` != ''") if r.data.tags.get(OUT_DIR) == out_dir]


def _finished(run) -> bool:
    return run.info.status == "FINISHED"


def _new_run(client, exp_id: str, name: str, tags: dict[str, str]) -> str:
    return client.create_run(exp_id, run_name=name, tags=safe_tags(tags)).info.run_id


def _log_config(client, run_id: str, config: dict[str, Any], existing: dict[str, str]) -> None:
    """``config.json`` (secrets left out) and the flattened params not logged before."""
    client.log_dict(run_id, redact(config), "config.json")
    params = {k: v for k, v in flatten(config).items() if k not in existing}
    if params:
        log_batched(client, run_id, params=params)


def _log_dir(client, run_id: str, files: dict[str, Path | dict | str]) -> None:
    """Upload several artifacts in one ``log_artifacts`` call: ``files`` maps a path inside the run
    to a file, a folder, a dict (JSON) or a string (text)."""
    if not files:
        return
    with tempfile.TemporaryDirectory(prefix="t2r-mlflow-") as tmp:
        root = Path(tmp)
        for rel, src in files.items():
            dest = root / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(src, dict):
                dest.write_text(json.dumps(src, indent=1, sort_keys=True, default=str))
            elif isinstance(src, str):
                dest.write_text(src)
            elif Path(src).is_dir():
                shutil.copytree(src, dest, dirs_exist_ok=True)
            else:
                shutil.copy2(src, dest)
        client.log_artifacts(run_id, str(root))


# ----------------------------------------------------------------------------- pipeline run
def start_parent_run(*, tracking_uri: str, experiment: str, run_name: str, tags: dict[str, str] | None = None,
                     config: dict | None = None, key: str | None = None) -> str:
    """Open the run of one pipeline (flow) run and return its id; evolution runs logged with
    ``parent_run_id`` nest under it. With ``key`` (e.g. the workdir), a second call with the same
    key reuses the run it made. Tags get ``code_version`` / ``git_sha`` where missing."""
    with quiet():
        client = client_for(tracking_uri)
        exp = experiment_id(client, experiment, tracking_uri)
        found = []
        if key is not None and _quote(key) is not None:
            found = _search(client, exp, f"tags.`{PARENT_KEY}` = {_quote(key)} and tags.`{KIND}` = 'pipeline'")
        all_tags = {**code_tags(tags), KIND: "pipeline", **({PARENT_KEY: key} if key is not None else {})}
        if found:
            run_id = found[0].info.run_id
            client.update_run(run_id, status="RUNNING")
            log_batched(client, run_id, tags=all_tags)
            existing = found[0].data.params
        else:
            run_id = _new_run(client, exp, run_name, all_tags)
            existing = {}
        if config:
            _log_config(client, run_id, config, existing)
        return run_id


def finish_parent_run(*, tracking_uri: str, run_id: str, status: str = "FINISHED",
                      metrics: dict[str, float] | None = None, summary: dict | None = None,
                      compare: bool = True) -> dict[str, Any]:
    """Close a pipeline run: its ``metrics``, ``summary.json``, and (``compare``) the comparison of
    the evolution runs under it (``comparison/compare.png`` + ``compare.json``); returns the
    comparison summary (empty without evolution runs)."""
    from t2r.tracking.compare import comparison_of, write_comparison

    if status not in ("FINISHED", "FAILED", "KILLED"):
        raise InputError(f"run status {status!r}: choose FINISHED, FAILED or KILLED")
    with quiet():
        client = client_for(tracking_uri)
        result: dict[str, Any] = {}
        if metrics:
            log_batched(client, run_id, metrics={k: x for k, x in ((k, finite(v)) for k, v in metrics.items())
                                                 if x is not None})
        files: dict[str, Any] = {}
        if summary is not None:
            files["summary.json"] = summary
        if compare:
            rows = comparison_of(client, parent_run_id=run_id)
            if rows.runs:
                with tempfile.TemporaryDirectory(prefix="t2r-compare-") as tmp:
                    result = write_comparison(rows, Path(tmp))
                    files["comparison/compare.png"] = Path(result["plot"])
                    files["comparison/compare.json"] = {k: v for k, v in result.items() if k != "plot"}
                    _log_dir(client, run_id, files)
                    result["plot"] = f"{client.get_run(run_id).info.artifact_uri}/comparison/compare.png"
                    files = {}
        _log_dir(client, run_id, files)
        client.set_terminated(run_id, status=status)
        return result


# ----------------------------------------------------------------------------- evolution run
def _policies_mode(config: dict[str, Any]) -> tuple[bool, str]:
    t = config.get("tracking") if isinstance(config.get("tracking"), dict) else {}
    return bool(t.get("robot_artifacts", True)), str(t.get("policies", "best"))


def log_evolution_run(out_dir: str | Path, *, tracking_uri: str, experiment: str, run_name: str,
                      tags: dict[str, str] | None = None, config: dict | None = None,
                      parent_run_id: str | None = None) -> dict[str, Any]:
    """Log the evolution folder ``out_dir`` (see the module docstring); idempotent per folder.

    ``config`` is the full config dict to log (default: the run's own, from ``evolve.json``);
    ``tags`` go on the evolution run (``preference`` is filled in from the run). Returns
    ``{"parent_run_id"`` (the evolution run), ``"pipeline_run_id"``, ``"experiment_id"``,
    ``"experiment"``, ``"generation_runs"`` (generation → run id), ``"robot_runs"`` (genome hash →
    run id), ``"created"`` (runs made by this call), ``"tracking_uri"}``.
    """
    data = load_evolution(out_dir)
    config = config or data.config
    with quiet():
        client = client_for(tracking_uri)
        exp = experiment_id(client, experiment, tracking_uri)
        try:
            return _log_evolution(client, exp, data, tracking_uri=tracking_uri, experiment=experiment,
                                  run_name=run_name, tags=tags or {}, config=config, parent_run_id=parent_run_id)
        except OSError as exc:
            raise PipelineError(f"logging {data.out} to {tracking_uri}: {exc}") from exc


def _log_evolution(client, exp: str, data: EvolutionData, *, tracking_uri: str, experiment: str, run_name: str,
                   tags: dict[str, str], config: dict, parent_run_id: str | None) -> dict[str, Any]:
    out = str(data.out)
    found = runs_of(client, exp, out)
    evo_runs = [r for r in found if r.data.tags.get(KIND) == "evolution"]
    gens = {r.data.tags.get(GENERATION): r for r in found if r.data.tags.get(KIND) == "generation"}
    robots = {r.data.tags.get(GENOME_HASH): r for r in found if r.data.tags.get(KIND) == "robot"}
    created = {"evolution_run": 0, "generation_runs": 0, "robot_runs": 0}
    best = (data.summary.get("best") or {})
    base = {OUT_DIR: out, "preference": data.preference}
    evo_tags = {**code_tags({"preference": data.preference, **tags}), KIND: "evolution", OUT_DIR: out,
                "t2r.evaluator": data.manifest.get("evaluator"), "t2r.fingerprint": data.manifest.get("fingerprint"),
                "t2r.final_generation": str(data.final_generation), "t2r.best_hash": best.get("hash"),
                "t2r.best_name": best.get("name"), "t2r.best_urdf": best.get("urdf"),
                **({PARENT_TAG: parent_run_id} if parent_run_id else {})}
    if evo_runs:
        evo = evo_runs[0].info.run_id
        existing_params = evo_runs[0].data.params
        client.update_run(evo, status="RUNNING")
        log_batched(client, evo, tags=evo_tags)  # a given parent_run_id re-nests it there
    else:
        evo = _new_run(client, exp, run_name, evo_tags)
        existing_params = {}
        created["evolution_run"] = 1
    _log_config(client, evo, config, existing_params)

    # generations: a run each, and the same statistics stepped by generation on the evolution run
    logged_steps = {m.step for m in client.get_metric_history(evo, "best_fitness")}
    gen_runs: dict[int, str] = {}
    stepped: dict[str, list[tuple[int, float]]] = {}
    for st in data.states:
        g = int(st["generation"])
        gm = data.generation_metrics(g)
        if g not in logged_steps:
            for k, v in gm.items():
                stepped.setdefault(k, []).append((g, v))
        old = gens.get(str(g))
        if old is not None and _finished(old):
            gen_runs[g] = old.info.run_id
            continue
        if old is not None:
            client.delete_run(old.info.run_id)
        rid = _new_run(client, exp, f"{run_name} gen {g:03d}", {
            **base, KIND: "generation", GENERATION: str(g), PARENT_TAG: evo,
            "t2r.best_hash": st["population"][0]})
        log_batched(client, rid, params={"generation": str(g), "population_size": str(len(st["population"]))},
                    metrics=gm, step=g)
        _log_dir(client, rid, {"generation.json": {k: st[k] for k in ("generation", "population", "children",
                                                                      "stats", "new_evaluations")}})
        client.set_terminated(rid)
        gen_runs[g] = rid
        created["generation_runs"] += 1

    # robots: a run each under the generation that first evaluated them
    artifacts, policies = _policies_mode(config)
    robot_runs: dict[str, str] = {}
    for robot in data.robots:
        parent = gen_runs.get(robot.generation, evo)
        old = robots.get(robot.hash)
        if old is not None and _finished(old):
            robot_runs[robot.hash] = old.info.run_id
            want = {**robot.tags(), PARENT_TAG: parent}
            changed = {k: v for k, v in safe_tags(want).items() if old.data.tags.get(k) != v}
            if changed:
                log_batched(client, old.info.run_id, tags=changed)
            if (policies == "best" and robot.hash == best.get("hash") and robot.policy is not None
                    and not client.list_artifacts(old.info.run_id, "policy")):  # best since a resume
                _log_dir(client, old.info.run_id, {f"policy/{robot.policy.name}": robot.policy})
            continue
        if old is not None:
            client.delete_run(old.info.run_id)
        robot_runs[robot.hash] = _log_robot(client, exp, robot, {**base, PARENT_TAG: parent}, artifacts,
                                            policies == "all" or (policies == "best" and robot.hash == best.get("hash")))
        created["robot_runs"] += 1

    # the run's result, figures and files
    final_step = data.final_generation
    if final_step not in {m.step for m in client.get_metric_history(evo, "final.best_fitness")}:
        log_batched(client, evo, metrics=data.final_metrics(), step=final_step, curves=stepped)
    elif stepped:
        log_batched(client, evo, curves=stepped)
    files: dict[str, Any] = {f"figures/{p.name}": p for p in data.figures()}
    for p in data.files():
        files[p.name] = redact(json.loads(p.read_text())) if p.suffix == ".json" else p
    _log_dir(client, evo, files)
    client.set_terminated(evo)
    return {"parent_run_id": evo, "evolution_run_id": evo, "pipeline_run_id": parent_run_id,
            "experiment_id": exp, "experiment": experiment,
            "generation_runs": {str(g): r for g, r in sorted(gen_runs.items())}, "robot_runs": robot_runs,
            "created": created, "tracking_uri": tracking_uri}


def _log_robot(client, exp: str, robot: RobotData, tags: dict[str, str], artifacts: bool, policy: bool) -> str:
    """One robot's run (see the module docstring); returns its id."""
    rid = _new_run(client, exp, robot.name, {**tags, KIND: "robot", GENOME_HASH: robot.hash,
                                             GENERATION: str(robot.generation), **robot.tags()})
    log_batched(client, rid, params=robot.params(), metrics=robot.metrics(), curves=robot.curve())
    files: dict[str, Any] = {"genome.json": robot.genome}
    if robot.evaluation is not None:
        files["evaluation.json"] = redact(robot.evaluation)
    if artifacts and robot.urdf is not None:
        files["robot"] = robot.urdf.parent
    if artifacts and robot.train_metrics is not None:
        files["train/metrics.json"] = robot.train_metrics
        png = robot.train_metrics.parent / "reward_curve.png"
        if png.exists():
            files["train/reward_curve.png"] = png
    if policy and robot.policy is not None:
        files[f"policy/{robot.policy.name}"] = robot.policy
    _log_dir(client, rid, files)
    client.set_terminated(rid)
    return rid
