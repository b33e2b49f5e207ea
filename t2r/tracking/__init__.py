"""Experiment tracking in MLflow: an evolution run's files → experiment, runs, metrics, artifacts.

The one part of ``t2r`` that imports MLflow (DESIGN §2). It reads finished files — an evolution
output folder written by :func:`t2r.evolution.loop.run_evolution` and its evaluation archive —
and writes them to a tracking store in batches, from one process (SQLite takes one writer):

* :mod:`t2r.tracking.flatten` — configs to MLflow params (secrets left out), batching;
* :mod:`t2r.tracking.evolution_data` — the run's generations and robots read from its files;
* :mod:`t2r.tracking.mlflow_log` — the writer (:func:`~t2r.tracking.mlflow_log.log_evolution_run`);
* :mod:`t2r.tracking.compare` — preferences compared from ``search_runs`` (``t2r compare``).

Nothing here knows about Prefect: flows call these functions from the flow process after their
tasks' futures resolve.
"""
