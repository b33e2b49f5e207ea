"""The paper's two comparisons (``t2r.evolution.experiments``) as cached tasks.

Each is one task: its inputs are the bank folders with their content hashes, the config, the
evaluator (name + options), N and the seed; inside, the library evaluates through its own archive
(an interrupted comparison is continued, cached evaluations are not recomputed). Results are the
library's summaries without the per-robot rows (those stay in ``table.csv`` / ``summary.json``).
"""

from __future__ import annotations

from typing import Any

from prefect import task

from t2r.config import Config
from tasks.common import RETRY, cache_policy

EXPERIMENT_CODE = ("evolution", "rl", "sim", "robot", "geometry", "viz")
_ROWS = ("text", "primitive")


def _evaluator(name: str, options: dict[str, Any] | None):
    from t2r.evolution.evaluators import EVALUATORS

    return EVALUATORS[name](**(options or {}))


@task(name="text-vs-primitive", cache_policy=cache_policy(*EXPERIMENT_CODE), **RETRY)
def text_vs_primitive_task(banks: list[str], bank_sha256: list[str | None], n: int, out_dir: str, cfg: Config,
                           evaluator: str = "ppo", evaluator_options: dict[str, Any] | None = None,
                           seed: int = 0) -> dict[str, Any]:
    """Text vs primitive initialisation (:func:`t2r.evolution.experiments.text_vs_primitive`)."""
    from t2r.evolution.experiments import text_vs_primitive

    s = text_vs_primitive(banks, n, out_dir, cfg, _evaluator(evaluator, evaluator_options), seed)
    return {k: v for k, v in s.items() if k not in _ROWS}


@task(name="diverse-vs-single", cache_policy=cache_policy(*EXPERIMENT_CODE), **RETRY)
def diverse_vs_single_task(banks: list[str], bank_sha256: list[str | None], single_bank: str, out_dir: str,
                           cfg: Config, evaluator: str = "ppo", evaluator_options: dict[str, Any] | None = None,
                           seed: int = 0) -> dict[str, Any]:
    """Diverse pool vs single bank (:func:`t2r.evolution.experiments.diverse_vs_single`)."""
    from t2r.evolution.experiments import diverse_vs_single

    s = diverse_vs_single(banks, single_bank, out_dir, cfg, _evaluator(evaluator, evaluator_options), seed)
    for arm in ("diverse", "single"):
        if isinstance(s.get(arm), dict):
            s[arm] = {k: v for k, v in s[arm].items() if k != "fitness_by_generation"} | {
                "fitness_by_generation": s[arm].get("fitness_by_generation")}
    return s
