"""The MLflow side of ``t2r report``: find an experiment's runs, compare its preferences, log the report.

:func:`report_runs` finds, for each evolution folder, its evolution run (tag ``t2r.out_dir``, see
:mod:`t2r.tracking.mlflow_log`) in any experiment of the store, with the pipeline run above it;
a folder not logged yet (``t2r evolve`` does not log) is logged first with
:func:`~t2r.tracking.mlflow_log.log_evolution_run` when ``log_missing``. The preference comparison
is :mod:`t2r.tracking.compare`'s, over the evolution runs under the pipeline run (else of the
experiment). :func:`log_report` uploads the HTML file as ``report/<name>`` of each run given.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from t2r.tracking.mlflow_log import (
    KIND,
    OUT_DIR,
    PARENT_TAG,
    _quote,
    _search,
    client_for,
    log_evolution_run,
    quiet,
)

ARTIFACT_DIR = "report"


def _evolution_run(client, out_dir: str):
    """The newest active evolution run of ``out_dir`` in any experiment (None when there is none)."""
    q = _quote(out_dir)
    if q is None:
        return None
    found = []
    for exp in client.search_experiments():
        found += _search(client, exp.experiment_id, f"tags.`{OUT_DIR}` = {q} and tags.`{KIND}` = 'evolution'")
    return max(found, key=lambda r: r.info.start_time or 0) if found else None


def report_runs(tracking_uri: str, out_dirs: list[str | Path], *, experiment: str, log_missing: bool = True,
                run_names: dict[str, str] | None = None, compare_dir: str | Path | None = None) -> dict[str, Any]:
    """Runs of the evolution folders ``out_dirs`` and the preference comparison (see the module docstring).

    Returns ``{"tracking_uri", "experiment", "evolutions": {out_dir: {"run_id", "experiment",
    "pipeline_run_id", "logged_now"}}, "pipeline_run_id", "comparison"}`` where ``comparison`` is
    :func:`~t2r.tracking.compare.write_comparison`'s summary written into ``compare_dir`` (None
    without one, or without evolution runs to compare).
    """
    from t2r.tracking.compare import comparison_of, write_comparison

    result: dict[str, Any] = {"tracking_uri": tracking_uri, "experiment": experiment, "evolutions": {},
                              "pipeline_run_id": None, "comparison": None}
    with quiet():
        client = client_for(tracking_uri)
        for out in map(str, out_dirs):
            run = _evolution_run(client, out)
            logged_now = False
            if run is None and log_missing:
                name = (run_names or {}).get(out) or f"evolve {Path(out).name}"
                got = log_evolution_run(out, tracking_uri=tracking_uri, experiment=experiment, run_name=name)
                run = client.get_run(got["evolution_run_id"])
                logged_now = True
            if run is None:
                continue
            exp_name = client.get_experiment(run.info.experiment_id).name
            parent = run.data.tags.get(PARENT_TAG)
            result["evolutions"][out] = {"run_id": run.info.run_id, "experiment": exp_name,
                                         "pipeline_run_id": parent, "logged_now": logged_now,
                                         "run_name": run.info.run_name}
            if parent and result["pipeline_run_id"] is None:
                result["pipeline_run_id"] = parent
                result["experiment"] = exp_name
        if compare_dir is not None and result["evolutions"]:
            parent = result["pipeline_run_id"]
            comp = comparison_of(client, parent_run_id=parent) if parent else comparison_of(
                client, [next(iter(result["evolutions"].values()))["experiment"]])
            if comp.runs:
                result["comparison"] = write_comparison(comp, compare_dir)
    return result


def log_report(tracking_uri: str, run_ids: list[str], html: str | Path) -> list[str]:
    """Upload ``html`` as ``report/<name>`` to each run of ``run_ids``; returns the artifact URIs."""
    html = Path(html)
    uris = []
    with quiet():
        client = client_for(tracking_uri)
        for rid in dict.fromkeys(r for r in run_ids if r):
            client.log_artifact(rid, str(html), ARTIFACT_DIR)
            uris.append(f"{client.get_run(rid).info.artifact_uri}/{ARTIFACT_DIR}/{html.name}")
    return uris
