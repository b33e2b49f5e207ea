"""Compare preferences: one set of banks evolved under several preferences, evaluations shared.

Each preference's run goes to ``<out>/<preference>/`` (a ``t2r evolve`` folder); all of them use
one archive (``cache``, default ``<out>/evaluations``). The PPO reward, and so an evaluation, does
not depend on the preference (it enters through selection only), so a robot that two preferences
both breed is trained once.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import flow

from t2r.config import Config, load_config
from t2r.errors import InputError
from flows.evolve import run_evolve

PREFERENCES = ("general", "velocity", "energy")


def preference_config(cfg: Config, preference: str) -> Config:
    """``cfg`` with the preference preset ``preference`` applied over it (same presets and overrides)."""
    if preference == cfg.preference.name:
        return cfg
    if preference not in PREFERENCES:
        raise InputError(f"--preference {preference!r}: unknown; choose from {', '.join(PREFERENCES)}")
    base = cfg.model_dump(mode="json")
    base["preference"] = load_config([preference]).preference.model_dump(mode="json")
    base["preset"] = [p for p in cfg.preset if p not in PREFERENCES] + [preference]
    return Config.model_validate(base)


@flow(name="compare-preferences", log_prints=False)
def compare_preferences(banks: list[str], out: str, cfg: Config, preferences: list[str],
                        evaluator: str = "ppo", evaluator_options: dict[str, Any] | None = None,
                        cache: str | None = None, plots: bool = True) -> dict[str, Any]:
    """One evolution per preference (in order, sharing the archive); returns {preference: summary}."""
    root = Path(out).resolve()
    archive = str(Path(cache).resolve()) if cache else str(root / "evaluations")
    runs: dict[str, Any] = {}
    for pref in dict.fromkeys(preferences):
        pcfg = preference_config(cfg, pref)
        runs[pref] = run_evolve(banks, root / pref, pcfg, evaluator=evaluator, evaluator_options=evaluator_options,
                                cache=archive, plots=plots)
    return runs

