"""Mesh → robot from a ranked list of candidate meshes, falling back to the next on a geometry failure.

Text-to-3D gives several screened candidates; the best one (highest symmetry) sometimes cannot be
sliced into a robot (too thin, no torso). :func:`build_from_candidates` tries them in order and
returns the first robot built, with the failures of the ones before it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

from t2r.config import GeometryConfig, ImportConfig
from t2r.errors import PipelineError, T2RError

# candidate files are written cleaned and orientation-normalised: metres, z up (t2r.text2mesh.pipeline)
CANDIDATE_IMPORT = ImportConfig(units="m", up_axis="z")


def build_from_candidates(meshes: Sequence[str | Path], cfg: GeometryConfig, out_dir: str | Path, *,
                          source_prefix: str = "", render: bool = True,
                          log: Callable[[str], None] | None = None) -> dict:
    """The :func:`~t2r.geometry.pipeline.build_robot` report of the first of ``meshes`` that builds.

    ``meshes`` are candidate files, best first. The report gains ``source`` (the file used) and
    ``fallback_errors`` (one line per candidate that failed before it). The design is named
    ``source_prefix + <file stem>`` (a prefix keeps several prompts' banks apart). Raises
    :class:`PipelineError` when every candidate fails or none is given.
    """
    from t2r.geometry.pipeline import build_robot, load_mesh

    if not meshes:
        raise PipelineError("no candidate mesh passed screening; try more candidates or another seed")
    errors: list[str] = []
    for path in map(Path, meshes):
        try:
            mesh = load_mesh(path, CANDIDATE_IMPORT)
            report = build_robot(mesh, cfg, out_dir, source=f"{source_prefix}{path.stem}", do_orient=False, render=render)
        except T2RError as exc:
            errors.append(f"{path.name}: {exc}")
            if log is not None:
                log(f"mesh → robot failed for {path.name}: {exc}; trying the next candidate")
            continue
        return report | {"source": str(path), "fallback_errors": errors}
    raise PipelineError("mesh → robot failed for every passing candidate: " + " | ".join(errors))
