"""The fabrication export as a cached Prefect task (a thin wrapper over
:func:`t2r.fabrication.print_pack.fabricate`).

Inputs are the robot's URDF with the content hash of it and its meshes (:func:`robot_sha256`),
the two config sections it reads (``geometry`` for the material, ``fabrication`` for the bed and
speeds) and the output folder; see :mod:`tasks.common` for the cache key. A cached result whose
print pack was deleted since is recomputed by the flow
(``tasks.stages.refresh_if_missing(result, "bom")``).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from prefect import task

from t2r.config import FabricationConfig, GeometryConfig
from tasks.common import cache_policy, code_version, file_sha256, tree_sha256

FAB_CODE = ("fabrication", "geometry", "viz")


def robot_sha256(urdf: str | Path) -> str:
    """Content hash of a URDF and every STL under its folder (what the print pack is made of)."""
    urdf = Path(urdf)
    h = hashlib.sha256(file_sha256(urdf).encode())
    h.update(tree_sha256(urdf.parent, "*.stl").encode())
    return h.hexdigest()


@task(name="fabricate", task_run_name="fabricate-{robot_sha:.8}", cache_policy=cache_policy(*FAB_CODE),
      timeout_seconds=1800, retries=0)
def fabricate_task(urdf: str, robot_sha: str, geometry: GeometryConfig, fabrication: FabricationConfig,
                   out_dir: str) -> dict[str, Any]:
    """Robot → print pack: STLs (mm, flat, split to fit the bed), filament and time, BOM, servo IDs, sheet."""
    from t2r.fabrication.print_pack import fabricate

    s = fabricate(urdf, out_dir, geometry, fabrication)
    return s | {"urdf_sha256": robot_sha, "code_version": code_version(FAB_CODE)}
