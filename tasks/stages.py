"""The text → robot stages as cached, retryable Prefect tasks (thin wrappers over ``t2r``).

* :func:`mesh_candidates_task` — text → screened candidate meshes (``t2r.text2mesh``);
* :func:`urdf_bank_task` — candidates → robot folder with URDF, variants and part bank, falling
  back to the next candidate on a geometry failure (``t2r.geometry.candidates``);
* :func:`standing_task` — the standing check of a URDF (``t2r.sim.standing``).

Each gets only its own config section (changing a PPO or preference setting does not invalidate a
mesh or a bank) and file paths with their content hashes; see :mod:`tasks.common` for the cache
key. A cached result whose files were deleted since is recomputed by the flow
(:func:`refresh_if_missing`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import task

from t2r.config import GeometryConfig, SimConfig, Text2MeshConfig
from tasks.common import RETRY, cache_policy, code_version, file_sha256, tree_sha256

MESH_CODE = ("text2mesh", "geometry")
BANK_CODE = ("geometry", "robot")
SIM_CODE = ("sim", "robot")


@task(name="text-to-mesh", task_run_name="text-to-mesh-{description}", cache_policy=cache_policy(*MESH_CODE),
      timeout_seconds=3600, **RETRY)
def mesh_candidates_task(description: str, cfg: Text2MeshConfig, out_dir: str) -> dict[str, Any]:
    """Text → screened candidates; ``ranked`` lists the passing ones best (most symmetric) first."""
    from t2r.text2mesh.pipeline import generate_candidates

    run = generate_candidates(description, cfg, out_dir)
    summary = run.summary()
    passing = sorted(run.passing, key=lambda c: (-c.screening.symmetry_score, str(c.path)))
    summary["ranked"] = [{"path": str(c.path), "sha256": file_sha256(c.path),
                          "symmetry": float(c.screening.symmetry_score)} for c in passing]
    summary["best"] = summary["ranked"][0]["path"] if passing else None
    summary["code_version"] = code_version(MESH_CODE)
    return summary


@task(name="mesh-to-urdf-bank", task_run_name="urdf-bank-{source_prefix}", cache_policy=cache_policy(*BANK_CODE),
      timeout_seconds=1800, retries=0)
def urdf_bank_task(candidates: list[str], candidate_sha256: list[str], cfg: GeometryConfig, out_dir: str,
                   source_prefix: str = "") -> dict[str, Any]:
    """Candidates (best first) → robot folder: URDF, variants and part bank (the evolution's bank)."""
    from t2r.geometry.candidates import build_from_candidates

    report = build_from_candidates(candidates, cfg, out_dir, source_prefix=source_prefix, render=True)
    keys = ("urdf", "variants", "strategy", "volume_cm3", "total_mass_kg", "seconds", "warnings", "source",
            "fallback_errors")
    out = {k: report.get(k) for k in keys}
    bank = Path(out_dir) / "partbank"
    return out | {"urdf_sha256": file_sha256(report["urdf"]), "bank": str(Path(out_dir)),
                  "bank_sha256": tree_sha256(bank, "*.json") if bank.is_dir() else None,
                  "code_version": code_version(BANK_CODE)}


@task(name="standing-check", task_run_name="standing-check-{urdf_sha256:.8}", cache_policy=cache_policy(*SIM_CODE),
      timeout_seconds=600, retries=0)
def standing_task(urdf: str, urdf_sha256: str, cfg: SimConfig) -> dict[str, Any]:
    """Hold the default pose in the batched env (``t2r.sim.standing.standing_check``)."""
    from t2r.sim.standing import standing_check

    return standing_check(urdf, cfg) | {"code_version": code_version(SIM_CODE)}


def refresh_if_missing(result: dict[str, Any] | None, key: str) -> bool:
    """True when a (possibly cached) result points at a file that no longer exists."""
    value = (result or {}).get(key)
    return bool(value) and not Path(value).exists()
