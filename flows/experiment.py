"""The paper's comparisons as a flow: text vs primitive initialisation, diverse vs single bank.

``kinds`` picks them: ``text-vs-primitive`` (N text robots of the banks against N mass-matched
primitive robots) and ``diverse-vs-single`` (the same evolution from all the banks and from the
first one alone; needs at least two designs). Each is one cached task writing
``<out>/<kind>/``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import flow

from t2r.config import Config
from t2r.errors import InputError
from flows.common import progress, run_task
from tasks.common import tree_sha256
from tasks.evaluation import Tally
from tasks.experiments import diverse_vs_single_task, text_vs_primitive_task

KINDS = ("text-vs-primitive", "diverse-vs-single")


def bank_hashes(banks: list[str]) -> list[str | None]:
    """Content hash of each bank's designs and parts (cache-key inputs beside the paths; not its
    ``evaluations/`` archive, which the experiments themselves add to)."""
    from t2r.evolution.banks import resolve_bank

    out = []
    for b in banks:
        root = resolve_bank(b)
        out.append(tree_sha256(root / "designs") + tree_sha256(root / "parts") if (root / "parts").is_dir()
                   else tree_sha256(root / "designs"))
    return out


@flow(name="experiment", log_prints=False)
def experiment(banks: list[str], out: str, cfg: Config, kinds: list[str] | None = None, n: int = 8,
               evaluator: str = "ppo", evaluator_options: dict[str, Any] | None = None,
               seed: int = 0) -> dict[str, Any]:
    """Run the comparisons ``kinds`` (default both); returns {kind: summary} and ``tasks``."""
    kinds = list(kinds or KINDS)
    bad = [k for k in kinds if k not in KINDS]
    if bad:
        raise InputError(f"experiment {bad[0]!r}: choose from {', '.join(KINDS)}")
    root = Path(out).resolve()
    hashes = bank_hashes(banks)
    tally = Tally()
    result: dict[str, Any] = {}
    for kind in kinds:
        progress(f"[experiment] {kind} → {root / kind}")
        if kind == "text-vs-primitive":
            result[kind] = run_task(tally, text_vs_primitive_task, banks, hashes, n, str(root / kind), cfg,
                                    evaluator, evaluator_options, seed)
        else:
            result[kind] = run_task(tally, diverse_vs_single_task, banks, hashes, banks[0], str(root / kind), cfg,
                                    evaluator, evaluator_options, seed)
    result["tasks"] = tally.as_dict()
    return result
