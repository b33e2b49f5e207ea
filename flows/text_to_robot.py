"""The text → robot flow: prompts → screened meshes → URDF banks (→ standing check), cached tasks.

For each prompt, in ``<workdir>/robots/<slug>/``: ``mesh/`` (candidates, report, contact sheet),
``robot/`` (URDF, variants, part bank: a bank the evolution draws from) and ``sim.json`` (the
standing check). Rerunning with the same inputs takes every stage from the cache; a cached stage
whose folder was deleted since is recomputed.

    python -m flows.text_to_robot frog ant --preset smoke --workdir runs/flow
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from prefect import flow

from t2r.config import Config, load_config
from t2r.errors import PipelineError
from t2r.util.atomic import write_json_atomic
from flows.common import progress, run_task, slug
from tasks.evaluation import Tally
from tasks.stages import mesh_candidates_task, refresh_if_missing, standing_task, urdf_bank_task

STAGES = ("mesh", "robot", "sim")


def robot_dir(workdir: str | Path, prompt: str) -> Path:
    """The folder of one prompt's stages."""
    return Path(workdir).resolve() / "robots" / slug(prompt)


def _one(prompt: str, cfg: Config, root: Path, stop: int, tally: Tally) -> dict[str, Any]:
    """The stages of one prompt up to ``STAGES[stop]``; returns {stage: summary}."""
    stages: dict[str, Any] = {}
    mesh_dir = str(root / "mesh")
    mesh = run_task(tally, mesh_candidates_task, prompt, cfg.text2mesh, mesh_dir)
    if refresh_if_missing(mesh, "best") or refresh_if_missing(mesh, "report"):
        mesh = run_task(tally, mesh_candidates_task.with_options(refresh_cache=True), prompt, cfg.text2mesh, mesh_dir)
    stages["mesh"] = mesh
    progress(f"{prompt}: {mesh['n_passed']}/{len(mesh['candidates'])} mesh candidates passed screening "
             f"→ {mesh['contact_sheet']}")
    if stop < 1:
        return stages
    if not mesh["ranked"]:
        reasons = "; ".join(r for c in mesh["candidates"] for r in c["reasons"][:1])
        raise PipelineError(f"{prompt!r}: no candidate passed screening ({reasons}); try more candidates or another seed")
    paths = [c["path"] for c in mesh["ranked"]]
    hashes = [c["sha256"] for c in mesh["ranked"]]
    args = (paths, hashes, cfg.geometry, str(root / "robot"), f"{slug(prompt)}_")
    robot = run_task(tally, urdf_bank_task, *args)
    if refresh_if_missing(robot, "urdf"):
        robot = run_task(tally, urdf_bank_task.with_options(refresh_cache=True), *args)
    stages["robot"] = robot
    progress(f"{prompt}: robot ({robot['strategy']}, {robot['total_mass_kg']:.2f} kg, {len(robot['variants'])} "
             f"variants) from {Path(robot['source']).name} → {robot['urdf']}")
    if stop < 2:
        return stages
    sim = run_task(tally, standing_task, robot["urdf"], robot["urdf_sha256"], cfg.sim)
    write_json_atomic(root / "sim.json", sim)
    stages["sim"] = sim
    progress(f"{prompt}: standing check: base height {sim['base_height_m']:.3f} m, upright {sim['upright']:.2f}, "
             f"fell: {sim['fell']}")
    return stages


@flow(name="text-to-robot", log_prints=False)
def text_to_robot(prompts: list[str], workdir: str = "runs/flow", cfg: Config | None = None,
                  until: str = "sim") -> dict[str, Any]:
    """Each prompt's stages up to ``until`` (mesh | robot | sim).

    Returns ``robots`` (one entry per prompt: ``prompt``, ``dir``, ``stages``), ``banks`` (the
    robot folders built) and ``tasks`` (computed / cached counts).
    """
    if until not in STAGES:
        raise PipelineError(f"until {until!r}: choose one of {', '.join(STAGES)}")
    if not prompts:
        raise PipelineError("no prompt given")
    cfg = cfg or load_config()
    stop = STAGES.index(until)
    tally = Tally()
    robots = []
    for prompt in dict.fromkeys(prompts):
        root = robot_dir(workdir, prompt)
        robots.append({"prompt": prompt, "dir": str(root), "stages": _one(prompt, cfg, root, stop, tally)})
    banks = [r["stages"]["robot"]["bank"] for r in robots if "robot" in r["stages"]]
    return {"robots": robots, "banks": banks, "stages_run": list(STAGES[: stop + 1]), "tasks": tally.as_dict()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("prompts", nargs="+")
    parser.add_argument("--workdir", default="runs/flow")
    parser.add_argument("--preset", action="append", default=[])
    parser.add_argument("--set", action="append", default=[])
    parser.add_argument("--until", choices=STAGES, default="sim")
    args = parser.parse_args()
    cfg = load_config(args.preset, None, args.set)
    print(json.dumps(text_to_robot(args.prompts, args.workdir, cfg, args.until), default=str))


if __name__ == "__main__":
    main()
