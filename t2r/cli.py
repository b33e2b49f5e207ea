"""The ``t2r`` command line (Typer).

Every command accepts ``--preset NAME`` (repeatable), ``--config FILE``, ``--set a.b=value``
(repeatable), ``--show-config`` (print the fully resolved config and exit), ``--json`` (the
command's summary as exactly one JSON object on the last line of stdout) and ``--debug``
(tracebacks). Errors print one line on stderr: exit code 2 for bad input, 1 for internal
failures.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Callable, Optional

import typer
import yaml

from t2r.config import Config, available_presets, load_config
from t2r.errors import InputError, T2RError

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("HF_HUB_DISABLE_PROGRESS_BARS", "1")
os.environ.setdefault("TRANSFORMERS_VERBOSITY", "error")

app = typer.Typer(
    name="t2r",
    help="Text2Robot: from a text prompt to a printable, simulated, walking quadruped.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
bench_app = typer.Typer(help="Benchmarks (ratios against a baseline measured in the same run).",
                        no_args_is_help=True)
app.add_typer(bench_app, name="bench")

@app.callback(invoke_without_command=True)
def _root(
    version: Annotated[bool, typer.Option("--version", help="print the version and exit", is_eager=True)] = False,
) -> None:
    """Text2Robot: from a text prompt to a printable, simulated, walking quadruped."""
    if version:
        from t2r import __version__

        print(f"t2r {__version__}")
        raise typer.Exit(0)


# ----------------------------------------------------------------------------- common options
PresetOpt = Annotated[Optional[list[str]], typer.Option("--preset", "-p", help="preset name (repeatable): smoke|quick|paper, general|velocity|energy, library (after quick), gated, ...")]
ConfigOpt = Annotated[Optional[Path], typer.Option("--config", "-c", help="YAML config file")]
SetOpt = Annotated[Optional[list[str]], typer.Option("--set", "-s", help="dotted override KEY=VALUE (repeatable), e.g. ppo.lr=1e-3")]
ShowOpt = Annotated[bool, typer.Option("--show-config", help="print the fully resolved config and exit")]
JsonOpt = Annotated[bool, typer.Option("--json", help="print the summary as one JSON object on the last line")]
DebugOpt = Annotated[bool, typer.Option("--debug", help="show tracebacks on errors")]
BankOpt = Annotated[Optional[list[Path]], typer.Option("--bank", "-b", help="part bank: a `t2r robot` output folder or its partbank/ (repeatable)")]
EvaluatorOpt = Annotated[str, typer.Option("--evaluator", help="ppo (train each robot) | synthetic (a cheap stand-in, for tests)")]
CacheOpt = Annotated[Optional[Path], typer.Option("--cache", help="evaluation archive (default: <first bank>/evaluations)")]


@dataclass
class Common:
    """The options every command shares."""

    preset: list[str] | None
    config: Path | None
    set: list[str] | None
    show_config: bool
    json: bool
    debug: bool

    def load(self, extra_overrides: list[str] | None = None) -> Config:
        return load_config(self.preset, self.config, list(self.set or []) + list(extra_overrides or []))


def err(message: str) -> None:
    """Print one line on stderr."""
    print(message.replace("\n", " "), file=sys.stderr)


def info(common: Common, message: str) -> None:
    """Human-readable output: stdout normally, stderr under --json (stdout ends with the JSON)."""
    print(message, file=sys.stderr if common.json else sys.stdout)


def execute(common: Common, body: Callable[[Config], dict[str, Any]], extra_overrides: list[str] | None = None) -> None:
    """Resolve the config, run ``body``, print its summary, map errors to exit codes."""
    quiet_libraries(common.debug)
    try:
        cfg = common.load(extra_overrides)
        if common.show_config:
            dumped = cfg.model_dump(mode="json")
            if common.json:
                print(json.dumps(dumped))
            else:
                print(yaml.safe_dump(dumped, sort_keys=False), end="")
            return
        summary = body(cfg)
    except T2RError as exc:
        if common.debug:
            traceback.print_exc()
        err(f"error: {exc}")
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        err("interrupted")
        raise typer.Exit(130) from None
    except typer.Exit:
        raise
    except Exception as exc:  # an internal failure: one line unless --debug
        if common.debug:
            traceback.print_exc()
        err(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)")
        raise typer.Exit(1) from None
    if common.json:
        print(json.dumps(summary, default=str))


def quiet_libraries(debug: bool) -> None:
    """Library loggers to WARNING (httpx would print signed download URLs at INFO).

    torchrl sets its logger up when first imported, at INFO on stdout (which would corrupt
    ``--json`` output): its environment switches send it to stderr at WARNING.
    """
    import logging
    import os

    os.environ.setdefault("TORCHRL_CONSOLE_STREAM", "stderr")
    os.environ.setdefault("RL_LOGGING_LEVEL", "DEBUG" if debug else "WARNING")
    if not debug:  # the resource tracker (a process of its own) reads it: its exit notice on pool semaphores
        os.environ.setdefault("PYTHONWARNINGS", "ignore:resource_tracker:UserWarning")

    for name in ("httpx", "httpcore", "torchrl", "prefect", "mlflow", "sentence_transformers", "transformers"):
        logging.getLogger(name).setLevel(logging.DEBUG if debug and name not in ("httpx", "httpcore") else logging.WARNING)


def progress_printer(common: Common) -> Callable[[str, int, int], None]:
    """A simple stage/ETA progress callback writing to stderr."""
    from t2r.util.progress import StageProgress

    return StageProgress(enabled=not common.json or sys.stderr.isatty())


# ----------------------------------------------------------------------------- t2r mesh
@app.command()
def mesh(
    prompt: Annotated[Optional[str], typer.Argument(help="1–3 words describing the creature, e.g. frog")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path("runs/mesh"),
    provider: Annotated[Optional[str], typer.Option(help="procedural (default) | meshy | file | command")] = None,
    candidates: Annotated[Optional[int], typer.Option("--candidates", "-n", help="number of candidates")] = None,
    seed: Annotated[Optional[int], typer.Option(help="base seed (candidate i uses seed + i)")] = None,
    input: Annotated[Optional[Path], typer.Option("--input", "-i", help="mesh file for --provider file")] = None,
    units: Annotated[Optional[str], typer.Option(help="file units: auto|m|cm|mm|in")] = None,
    up_axis: Annotated[Optional[str], typer.Option("--up-axis", help="file up axis: auto|x|y|z|-x|-y|-z")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Text → mesh: generate candidate meshes, screen them, write report + contact sheet."""
    common = Common(preset, config, set, show_config, json_out, debug)
    extra = []
    if input is not None and provider is None:
        provider = "file"
    for key, value in (("provider", provider), ("candidates", candidates), ("seed", seed),
                       ("importer.units", units), ("importer.up_axis", up_axis)):
        if value is not None:
            extra.append(f"text2mesh.{key}={value}")

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.text2mesh.pipeline import generate_candidates

        if cfg.text2mesh.provider != "file" and not prompt:
            raise InputError("give a PROMPT (e.g. t2r mesh \"frog\"), or --provider file --input PATH")
        run = generate_candidates(prompt or "", cfg.text2mesh, out, input_path=input,
                                  progress=progress_printer(common))
        for c in run.candidates:
            status = "PASS" if c.passed else "FAIL: " + "; ".join(c.screening.reasons)
            info(common, f"  {c.path.name}  seed {c.candidate.seed}  {status}")
        info(common, f"{len(run.passing)}/{len(run.candidates)} candidates passed screening → {run.out_dir}")
        return run.summary()

    execute(common, body, extra)


# ----------------------------------------------------------------------------- t2r run
@app.command()
def run(
    prompts: Annotated[list[str], typer.Argument(metavar="PROMPT...", help="1–3 words describing each creature, e.g. frog")],
    workdir: Annotated[Path, typer.Option("--workdir", "--out", "-o", help="run folder (a rerun takes finished stages from the cache)")] = Path("runs/run"),
    preference: Annotated[Optional[list[str]], typer.Option("--preference", help="general | velocity | energy (repeatable: one evolution each, evaluations shared)")] = None,
    until: Annotated[str, typer.Option(help="last stage to run: mesh | robot | sim | evolve | curriculum")] = "evolve",
    executor: Annotated[Optional[str], typer.Option("--executor", help="where evaluations run: local (process pool) | dask | ray")] = None,
    address: Annotated[Optional[str], typer.Option("--address", help="existing cluster: tcp://HOST:8786 (dask), ray://HOST:10001 (ray)")] = None,
    tracking_uri: Annotated[Optional[str], typer.Option("--tracking-uri", help="MLflow store (default sqlite:///WORKDIR/mlflow.db)")] = None,
    evaluator: EvaluatorOpt = "ppo",
    provider: Annotated[Optional[str], typer.Option(help="mesh provider (default procedural)")] = None,
    seed: Annotated[Optional[int], typer.Option(help="base seed of the mesh candidates")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """The pipeline (a Prefect flow of cached stages): text → meshes → URDF banks → standing check → evolution per preference (→ curriculum)."""
    common = Common(preset, config, set, show_config, json_out, debug)
    extra = [f"text2mesh.{k}={v}" for k, v in (("provider", provider), ("seed", seed)) if v is not None]
    extra += [f"executor.{k}={v}" for k, v in (("kind", executor), ("address", address)) if v is not None]

    def body(cfg: Config) -> dict[str, Any]:
        for p in preference or []:
            if p not in PREFERENCES:
                raise InputError(f"--preference {p!r}: unknown; choose from {', '.join(PREFERENCES)}")
        prefect_environment(workdir, debug)
        show_progress(common)
        from flows.pipeline import STAGES, pipeline

        if until not in STAGES:
            raise InputError(f"--until {until!r}: choose one of {', '.join(STAGES)}")
        summary = pipeline(list(prompts), str(workdir), cfg, list(preference or []) or None, until, evaluator,
                           None, tracking_uri)
        info(common, f"done in {summary['wall_s']:.0f}s ({summary['tasks_computed']} tasks computed, "
                     f"{summary['tasks_cached']} from the cache): stages {', '.join(summary['stages_run'])} "
                     f"→ {summary['workdir']}")
        if summary.get("best_robot"):
            info(common, f"best robot: {summary['best_robot']}")
        for pref, e in summary.get("evolutions", {}).items():
            info(common, f"  {pref}: {e['best']['name']} fitness {e['best']['fitness']:.4g}, policy "
                         f"{e['best'].get('policy')}, figures {e.get('fitness_png')} {e.get('pareto_png')}")
            v = e.get("best_video") or {}
            info(common, f"  {pref}: video {v['out']}" if "out" in v else f"  {pref}: no video ({v.get('skipped')})")
        if summary.get("tracking_uri"):
            info(common, f"MLflow: mlflow ui --backend-store-uri {summary['tracking_uri']}  "
                         f"(experiment {summary['experiment']}, run {summary['parent_run_id']})")
        return summary

    execute(common, body, extra)


def prefect_environment(workdir: Path, debug: bool) -> None:
    """Prefect settings for ``t2r run``, before Prefect is imported: an ephemeral server with its
    database and task results in ``<workdir>/.prefect`` (unless PREFECT_HOME or PREFECT_API_URL
    is set), its own log lines at WARNING unless ``--debug``, no telemetry."""
    if not os.environ.get("PREFECT_API_URL") and not os.environ.get("PREFECT_HOME"):
        home = (workdir / ".prefect").resolve()
        home.mkdir(parents=True, exist_ok=True)
        os.environ["PREFECT_HOME"] = str(home)
    level = "INFO" if debug else "WARNING"
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", level)
    os.environ.setdefault("PREFECT_SERVER_LOGGING_LEVEL", level)
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")


def show_progress(common: Common) -> None:
    """Print the flows' progress lines (logger ``t2r.flows``): stdout, or stderr under --json."""
    import logging

    logger = logging.getLogger("t2r.flows")
    if not any(getattr(h, "_t2r", False) for h in logger.handlers):
        handler = logging.StreamHandler(sys.stderr if common.json else sys.stdout)
        handler.setFormatter(logging.Formatter("%(message)s"))
        handler._t2r = True  # type: ignore[attr-defined]
        logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False


# ----------------------------------------------------------------------------- t2r robot
@app.command()
def robot(
    mesh_file: Annotated[Path, typer.Argument(metavar="MESH", help="creature mesh (STL/OBJ/PLY/GLB/OFF), e.g. a t2r mesh candidate")],
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path("runs/robot"),
    variants: Annotated[Optional[int], typer.Option("--variants", help="augmented variants (0–30; default geometry.variants)")] = None,
    orient: Annotated[bool, typer.Option("--orient/--no-orient", help="normalise orientation first")] = True,
    pictures: Annotated[bool, typer.Option("--pictures/--no-pictures", help="cross-section heat map + robot render")] = True,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Mesh → kinetic robot: slice, place joints, cut pockets, export URDF (+ variants, part bank)."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.geometry.pipeline import build_robot, load_mesh

        mesh = load_mesh(mesh_file, cfg.text2mesh.importer)
        report = build_robot(mesh, cfg.geometry, out, variants=variants, source=mesh_file.stem,
                             do_orient=orient, render=pictures)
        info(common, f"robot ({report['strategy']}): {report['volume_cm3']:.0f} cm³, {report['total_mass_kg']:.2f} kg, "
                     f"{len(report['variants'])} variants in {report['seconds']:.1f}s → {report['urdf']}")
        for w in report.get("warnings", [])[:5]:
            info(common, f"  warning: {w}")
        return report

    execute(common, body)


# ----------------------------------------------------------------------------- t2r terrain
@app.command()
def terrain(
    out: Annotated[Path, typer.Option("--out", "-o", help="PNG to write")] = Path("runs/arena.png"),
    mode: Annotated[str, typer.Option(help="auto | render (MuJoCo) | heightmap (matplotlib)")] = "auto",
    seed: Annotated[Optional[int], typer.Option(help="arena seed (default terrain.seed)")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Build the terrain-curriculum arena (levels × terrain types) and render a picture of it."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.sim.terrain import build_arena
        from t2r.viz.terrain_plot import render_arena

        if mode not in ("auto", "render", "heightmap"):
            raise InputError(f"--mode {mode!r}: choose auto, render or heightmap")
        tcfg = cfg.terrain if cfg.terrain.kind == "curriculum" else cfg.terrain.model_copy(update={"kind": "curriculum"})
        arena = build_arena(tcfg, seed=seed)
        out.parent.mkdir(parents=True, exist_ok=True)
        path = render_arena(arena, out, mode=mode)
        info(common, f"arena: {tcfg.levels} levels × {tcfg.cols} columns ({', '.join(arena.type_names)}), "
                     f"{len(arena.boxes)} boxes → {path}")
        return {"png": str(path), "levels": tcfg.levels, "cols": tcfg.cols, "types": list(arena.type_names),
                "boxes": int(len(arena.boxes))}

    execute(common, body)


# ----------------------------------------------------------------------------- t2r train
@app.command()
def train(
    robot: Annotated[Optional[Path], typer.Argument(help="robot URDF, a `t2r robot` output folder, or a genome JSON")] = None,
    bank: Annotated[Optional[Path], typer.Option("--bank", help="part bank for a genome JSON (default: partbank/ beside it)")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path("runs/train"),
    dmc: Annotated[Optional[str], typer.Option("--dmc", help="train a dm-control suite task instead, e.g. cartpole-swingup")] = None,
    frames: Annotated[Optional[int], typer.Option("--frames", help="frame budget (default: ppo.total_frames)")] = None,
    frame_skip: Annotated[Optional[int], typer.Option("--frame-skip", help="action repeat for --dmc (default dmc.frame_skip)")] = None,
    terrain: Annotated[Optional[str], typer.Option("--terrain", help="flat | curriculum (the terrain arena with promotion/demotion; default terrain.kind)")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Train a walking policy with PPO (or a dm-control task with --dmc); evaluate; save policy + metrics."""
    if dmc and not preset:
        preset = ["dmc"]  # batched suite envs and CleanRL's PPO settings (configs/dmc/dmc.yaml)
    common = Common(preset, config, set, show_config, json_out, debug)
    extra = [f"ppo.total_frames={frames}"] if frames else []
    if terrain is not None:
        if terrain not in ("flat", "curriculum"):
            err(f"--terrain {terrain!r}: choose flat or curriculum")
            raise typer.Exit(2)
        extra.append(f"terrain.kind={terrain}")

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.rl import runner

        report = train_progress(common)
        if dmc:
            if robot is not None:
                raise InputError("give either ROBOT or --dmc DOMAIN-TASK, not both")
            summary = runner.train_dmc(dmc, cfg.ppo.total_frames, cfg, out, frame_skip, progress=report)
        else:
            if robot is None:
                raise InputError("give a ROBOT (a URDF, e.g. from `t2r robot`) or --dmc DOMAIN-TASK")
            summary = runner.train_robot(robot, cfg, out, progress=report, bank=bank)
        ev = summary["eval"]
        info(common, f"trained {summary['frames']} frames in {summary['wall_s']:.0f}s "
                     f"({summary['frames_per_s']:.0f} frames/s) → {summary['out']}")
        shown = {k: v for k, v in ev.items() if v is not None and not isinstance(v, (dict, list))}
        info(common, "  " + ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in shown.items()))
        if "action_source" in summary:
            info(common, f"  actions from: {summary['action_source']}")
        for name, row in (summary.get("baselines") or {}).items():
            reach = row.get("reachable_vel_error_mps")
            info(common, f"  baseline {name}: {row['distance_m']:.2f} m forward, lateral {row['lateral_m']:.2f} m"
                         + (f", reachable-grid error {reach:.3f} m/s" if reach is not None else ""))
        for name, row in ((summary.get("terrain") or {}).get("eval") or {}).items():
            info(common, f"  terrain {name} at level {summary['terrain']['eval_level']}: {row['distance_m']:.2f} m, "
                         f"falls {row['falls']}")
        return summary

    execute(common, body, extra)


def train_progress(common: Common):
    """Progress callback for PPO: frames, frames/s, reward and ETA on stderr."""

    last = [float("-inf")]

    def report(p) -> None:
        if common.json and not sys.stderr.isatty():
            return
        from t2r.rl.runner import GaitSearchProgress

        if isinstance(p, (GaitSearchProgress, str)):  # the gait-prior search / cloning before training
            print(f"[train] {p}", file=sys.stderr, flush=True)
            return
        now = time.monotonic()  # at most one line every 5 s (and every evaluation, and the last)
        if now - last[0] < 5.0 and not p.eval and p.frames < p.total_frames:
            return
        last[0] = now
        ev = f" | eval dist {p.eval['distance_m']:.2f} m" if p.eval and "distance_m" in p.eval else ""
        s = getattr(p, "stats", None)  # CleanRL's diagnostics of the last update (t2r.rl.update.UpdateStats)
        diag = (f"  vloss {s.value_loss:.3f} ent {s.entropy:.2f} kl {s.approx_kl:.4f} clip {s.clip_fraction:.2f} "
                f"ev {s.explained_variance:.2f}") if s is not None else ""
        print(f"[train] {p.frames:>9d}/{p.total_frames} frames  {p.frames_per_s:6.0f} f/s  "
              f"reward/step {p.mean_reward:.4f}  lr {p.lr:.1e}{diag}  ETA {max(p.eta_s, 0.0):5.0f}s{ev}",
              file=sys.stderr, flush=True)

    return report


# ----------------------------------------------------------------------------- t2r config
@app.command("config")
def config_cmd(
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Print the resolved configuration and the available presets."""
    common = Common(preset, config, set, True, json_out, debug)
    if not json_out:
        presets = available_presets()
        print("# presets: " + ", ".join(f"{k} ({v.parent.name})" for k, v in sorted(presets.items())))
    execute(common, lambda cfg: {})


# ----------------------------------------------------------------------------- t2r bench mesh
@bench_app.command("mesh")
def bench_mesh(
    prompts: Annotated[Optional[list[str]], typer.Option("--prompt", help="prompts to time (repeatable)")] = None,
    repeats: Annotated[int, typer.Option(help="candidates per prompt")] = 2,
    mesh_file: Annotated[Optional[Path], typer.Option("--mesh", help="80k-face mesh for the screening timing")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Seconds per procedural candidate and per screening of an ~80 k-face mesh."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.text2mesh.bench import bench_mesh as run_bench

        result = run_bench(cfg.text2mesh, prompts or ["frog", "dog", "bread"], repeats, mesh_file)
        for key, value in result.items():
            if not isinstance(value, (list, dict)):
                info(common, f"  {key}: {value}")
        return result

    execute(common, body)


@bench_app.command("geometry")
def bench_geometry_cmd(
    mesh_file: Annotated[Optional[Path], typer.Option("--mesh", help="mesh (default: the 80 k-face Meshy insect in ../shared/testdata)")] = None,
    variants: Annotated[int, typer.Option(help="variants for the augmentation timing")] = 30,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Seconds for mesh → URDF and for 30 variants, with a breakdown by step."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.geometry.bench import bench_geometry
        from t2r.paths import shared_testdata

        path = mesh_file or next(iter(sorted((shared_testdata() / "meshy").glob("An_insect*.stl"))), None)
        if path is None:
            raise InputError("no default mesh (../shared/testdata missing): pass --mesh PATH")
        result = bench_geometry(path, cfg.geometry, variants=variants)
        info(common, f"  mesh → URDF {result['mesh_to_urdf_s']:.2f}s (goal 10s); "
                     f"{variants} variants {result[f'variants_{variants}_s']:.2f}s (goal 60s)")
        info(common, "  breakdown: " + ", ".join(f"{k} {v:.2f}s" for k, v in result["breakdown_s"].items()))
        return result

    execute(common, body)


@bench_app.command("env")
def bench_env_cmd(
    robot: Annotated[Optional[Path], typer.Option("--robot", help="URDF of the robot (default: the peer frog in ../shared/testdata)")] = None,
    n_envs: Annotated[Optional[list[int]], typer.Option("--n-envs", help="batch sizes (repeatable)")] = None,
    terrain: Annotated[Optional[list[str]], typer.Option("--terrain", help="flat | rough (repeatable)")] = None,
    steps: Annotated[int, typer.Option(help="control steps per timed block")] = 30,
    repeats: Annotated[int, typer.Option(help="timed blocks per figure (best is kept)")] = 3,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Batched env control steps/s vs the mujoco.rollout ceiling and torchrl's DMControlWrapper."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.sim.bench import bench_env, rough_terrain_factory

        urdf = robot or default_robot_urdf()
        factories = {"flat": None, "rough": rough_terrain_factory()}
        names = terrain or ["flat", "rough"]
        unknown = [t for t in names if t not in factories]
        if unknown:
            raise InputError(f"--terrain {unknown[0]!r}: unknown; choose from {', '.join(factories)}")
        result = bench_env(urdf, n_envs or [64, 256], cfg=cfg.sim, terrains={t: factories[t] for t in names},
                           steps=steps, repeats=repeats)
        result["robot"] = str(urdf)
        for c in result["cases"]:
            info(common, f"  N={c['n_envs']:4d} {c['terrain']:6s} env {c['steps_per_s']:8.0f}/s  "
                         f"ceiling {c['ceiling_steps_per_s']:8.0f}/s ({c['ratio_to_ceiling']:.2f})  "
                         f"DMControlWrapper {c['dmcontrol_steps_per_s']:6.0f}/s ({c['ratio_to_dmcontrol']:.1f}x)")
        return result

    execute(common, body)


@bench_app.command("table")
def bench_table_cmd(
    results: Annotated[Path, typer.Argument(help="folder of benchmark JSON summaries (e.g. docs/bench)")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Markdown file to write")] = Path("BENCHMARKS.md"),
    machine: Annotated[str, typer.Option("--machine", help="where the figures were measured")] = "2-core CPU machine, no GPU",
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Write BENCHMARKS.md from the benchmarks' own --json outputs."""
    common = Common(None, None, None, False, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.util.bench_table import write_benchmarks_md

        if not results.is_dir():
            raise InputError(f"{results}: not a folder of benchmark JSON files")
        summary = write_benchmarks_md(results, out, machine)
        info(common, f"{summary['rows']} rows → {out}" + (f" (skipped: {', '.join(summary['skipped'])})"
                                                         if summary["skipped"] else ""))
        return summary

    execute(common, body)


@bench_app.command("servo")
def bench_servo_cmd(
    robot: Annotated[Optional[Path], typer.Option("--robot", help="URDF (default: the peer frog in ../shared/testdata)")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Servo model on each joint of the robot hung in the air: step rise time, sine amplitude ratio and phase lag at 0.5/1/2/4 Hz, peak speed and torque."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.sim.servo_bench import bench_servo

        urdf = robot or default_robot_urdf()
        if not urdf.exists():
            raise InputError(f"{urdf}: robot not found; pass --robot PATH (a URDF, e.g. from t2r robot)")
        result = bench_servo(urdf, cfg.sim, progress=progress_printer(common))
        for hz, ratio in result["amplitude_ratio"].items():
            info(common, f"  sine ±0.3 rad at {hz} Hz: amplitude ratio {ratio:.2f} (worst joint), "
                         f"phase lag {result['phase_lag_deg'][hz]:.0f}°")
        info(common, f"  step 0 → 0.5 rad: rise time {result['rise_time_s'] * 1000:.0f} ms (slowest joint)")
        info(common, f"  peaks: speed {result['max_speed_rad_s']:.2f} rad/s (limit {cfg.sim.velocity}), drive torque "
                     f"{result['max_torque_nm']:.2f} N·m (limit {cfg.sim.effort}), net {result['max_net_torque_nm']:.2f} N·m")
        return result

    execute(common, body)


def _bench_suite(task: str, frames: int, common: Common) -> dict[str, Any]:
    """Benchmark 1: ``t2r train --dmc TASK`` on the dmc preset (plus the command's overrides), with its reference."""
    import tempfile

    from t2r.rl import runner

    cfg = load_config(["dmc"], common.config, list(common.set or []))
    with tempfile.TemporaryDirectory(prefix="t2r-suite-") as out:
        s = runner.train_dmc(task, frames, cfg, Path(out) / "dmc", progress=train_progress(common))
    s["out"] = s["policy"] = None  # the benchmark keeps the figures, not the temporary run
    ref = s.get("reference")
    info(common, f"  {task}: return {_fmt(s['eval'].get('mean_return'))} after {s['control_steps']} control steps, "
                 f"{s['frames_per_s']:.0f} frames/s end to end"
                 + (f" (CleanRL {ref['return']} ± {ref['std']} at {ref['control_steps']})" if ref else ""))
    return s


@bench_app.command("learn")
def bench_learn_cmd(
    robot: Annotated[Optional[Path], typer.Option("--robot", help="URDF (default: the peer frog in ../shared/testdata)")] = None,
    frames: Annotated[Optional[int], typer.Option("--frames", help="robot training frames (default ppo.total_frames)")] = None,
    suite: Annotated[Optional[str], typer.Option("--suite", help="also train a dm-control suite task (e.g. walker-walk) with the dmc preset, against CleanRL's published return")] = None,
    suite_frames: Annotated[int, typer.Option("--suite-frames", help="agent frames of the --suite task (CleanRL: 1 M control steps)")] = 1_000_000,
    robot_bench: Annotated[bool, typer.Option("--robot-bench/--no-robot-bench", help="run the robot benchmark (off: --suite only)")] = True,
    eval_every: Annotated[int, typer.Option("--eval-every", help="frames between learning-curve evaluations")] = 200_000,
    grid: Annotated[bool, typer.Option("--grid/--no-grid", help="also evaluate the command grid (vel_error_mps)")] = True,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Learning benchmarks: cartpole-swingup return; robot forward distance vs zero/random (and gait-prior-alone) baselines, learning curve, goals; e2e vs env-only frames/s. The kept policy and the baselines are evaluated on held-out test episodes."""
    common = Common(preset or ["quick"], config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.rl.bench import bench_learn

        result: dict[str, Any] = {"preset": cfg.preset}
        if suite:
            result["suite"] = _bench_suite(suite, suite_frames, common)
        if not robot_bench:
            return result
        urdf = robot or default_robot_urdf()
        learn = bench_learn(urdf, cfg.sim, cfg.ppo, frames=frames, eval_every=eval_every, grid_eval=grid,
                            progress=train_progress(common), evaluation=cfg.evaluation)
        result["robot"] = str(urdf)
        result.update(learn)
        tr, base = learn["trained"], learn["baselines"]
        scripted = "".join(f", {name.replace('_', ' ')} {base[name]['distance_m']:.2f} m"
                           for name in ("zero_action", "random_action") if name in base)
        info(common, f"  forward test: trained {tr['distance_m']:.2f} m (lateral {tr['lateral_m']:.2f}, falls {tr['falls']}; "
                     f"actions from {learn['action_source']}){scripted}")
        if "open_loop" in base:
            info(common, f"  open-loop gait alone: {base['open_loop']['distance_m']:.2f} m (lateral "
                         f"{base['open_loop']['lateral_m']:.2f}); gait search {learn['gait_prior']['wall_s']:.0f} s")
        if "open_loop_search" in base:
            un = base["open_loop_search"]
            info(common, f"  (the open loop above steers or plays a gait library; the searched patterns alone "
                         f"{un['distance_m']:.2f} m, lateral {un['lateral_m']:.2f}, reachable "
                         f"{un.get('reachable_vel_error_mps', float('nan')):.3f})")
        if "reachable_vel_error_mps" in tr:
            ol = base.get("open_loop", {}).get("reachable_vel_error_mps")
            info(common, f"  reachable grid: vel error {tr['reachable_vel_error_mps']:.3f} m/s"
                         + (f" (open loop {ol:.3f})" if ol is not None else ""))
        if "vel_error_floor_mps" in tr:
            info(common, f"  command grid: vel_error {tr['vel_error_mps']:.3f} m/s "
                         f"(of the mean velocities {tr['mean_vel_error_mps']:.3f}; floor of the velocities "
                         f"reached: {tr['vel_error_floor_mps']:.3f} m/s)")
            kin = learn["reach"]["kinematic_mps"]
            info(common, f"  legs' no-slip top speed (servo limit × lever arms): x {kin['x']:.2f}, y {kin['y']:.2f} m/s; "
                         f"grid asks up to {learn['reach']['grid_max_mps'][0]:.2f} m/s per axis")
        first = learn.get("first_5m")
        when = "never" if first is None else "{:.0f} s".format(first["wall_s"])
        info(common, f"  5 m first reached: {when}; budget wall {learn['budget_wall_s']:.0f} s")
        info(common, f"  throughput: end-to-end / env-only = {learn['throughput'].get('ratio')}")
        failed = [k for k, ok in learn["goals"].items() if not ok]
        info(common, f"  goals: {'all met' if not failed else 'not met: ' + ', '.join(failed)}")
        return result

    execute(common, body)


# ----------------------------------------------------------------------------- t2r evolve
PREFERENCES = ("general", "velocity", "energy")


@app.command()
def evolve(
    bank: BankOpt = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder (a run there is resumed)")] = Path("runs/evolve"),
    preference: Annotated[Optional[str], typer.Option("--preference", help="general | velocity | energy (a preference preset)")] = None,
    cache: Annotated[Optional[Path], typer.Option("--cache", help="evaluation archive shared by runs (default: <first bank>/evaluations)")] = None,
    evaluator: EvaluatorOpt = "ppo",
    generations: Annotated[Optional[int], typer.Option("--generations", help="breeding generations (default evolution.generations)")] = None,
    workers: Annotated[Optional[int], typer.Option("--workers", help="evaluation processes (default evolution.workers)")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Evolve robots from part banks: the paper's operators, preference fitness, resumable generations."""
    presets = list(preset or []) + ([preference] if preference in PREFERENCES else [])
    common = Common(presets, config, set, show_config, json_out, debug)
    extra = ([f"evolution.generations={generations}"] if generations is not None else []) + \
            ([f"evolution.workers={workers}"] if workers is not None else [])

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.evolution.banks import BankSet
        from t2r.evolution.evaluators import make_evaluator
        from t2r.evolution.loop import run_evolution

        if preference is not None and preference not in PREFERENCES:
            raise InputError(f"--preference {preference!r}: unknown; choose from {', '.join(PREFERENCES)}")
        banks = BankSet.load(list(bank or []))
        ev = make_evaluator(evaluator)
        e = cfg.evolution
        info(common, f"evolve: {len(banks.designs)} designs from {len(banks.banks)} bank(s), preference "
                     f"{cfg.preference.name}, {e.initial_population} initial, top {e.top_k}, {e.children} children × "
                     f"{e.generations} generations, {evaluator} evaluator, {e.workers} worker(s)")
        summary = run_evolution(banks, cfg, out, ev, cache=cache, progress=evolve_progress(common))
        b = summary["best"]
        info(common, f"best {b['name']} ({b['hash']}): fitness {b['fitness']:.4g}; {summary['evaluated']} robots, "
                     f"{summary['evaluations_computed']} computed / {summary['evaluations_cached']} cached now, "
                     f"Pareto front {len(summary['pareto'])}, {summary['wall_s']:.1f}s → {summary['out']}")
        from t2r.viz.video import best_video

        v = summary["best_video"] = best_video(summary["out"], cfg)  # config viz.best_video
        info(common, f"best robot's video: {v['out']}" if "out" in v else f"best robot's video skipped: {v['skipped']}")
        return summary

    execute(common, body, extra)


def evolve_progress(common: Common) -> Callable[[Any], None]:
    """Progress of ``t2r evolve``: a table row per generation; evaluation lines on stderr."""
    header = [False]

    def report(p) -> None:
        from t2r.evolution.loop import EvaluationDone, GenerationReport

        if isinstance(p, EvaluationDone):
            if not common.json or sys.stderr.isatty():
                how = "cached" if p.cached else "done"
                print(f"[evolve] gen {p.generation}: {p.done}/{p.total} {how} {p.genome_hash} fitness {p.fitness:.4g}",
                      file=sys.stderr, flush=True)
            return
        if not isinstance(p, GenerationReport):
            return
        if not header[0]:
            header[0] = True
            info(common, f"{'gen':>4} {'best':>9} {'mean':>9} {'q1':>9} {'median':>9} {'q3':>9} {'new':>5} "
                         f"{'comp/cache':>10} {'time':>8}  best genome")
        s = p.stats
        t = "-" if p.wall_s is None else f"{p.wall_s:.1f}s"
        cc = "resumed" if p.resumed else f"{p.computed}/{p.cached}"
        info(common, f"{p.generation:>4} {s['best']:>9.4g} {s['mean']:>9.4g} {s['q1']:>9.4g} {s['median']:>9.4g} "
                     f"{s['q3']:>9.4g} {p.new:>5} {cc:>10} {t:>8}  {p.best_name}")

    return report


@bench_app.command("evolve")
def bench_evolve_cmd(
    cost: Annotated[str, typer.Option("--cost", help="cpu (CPU-bound work) | sleep, per evaluation")] = "cpu",
    cost_s: Annotated[float, typer.Option("--cost-s", help="seconds per synthetic evaluation")] = 0.5,
    workers: Annotated[int, typer.Option("--workers", help="pool size compared with 1 worker")] = 2,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Outer-loop throughput: evaluations per hour per core, and the speed-up of N workers over 1 (same run)."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.evolution.bench import bench_evolve

        if workers < 2:
            raise InputError(f"--workers {workers}: compare at least 2 workers with 1")
        r = bench_evolve(cfg, cost_s=cost_s, kind=cost, workers=workers)
        for run in r["runs"]:
            info(common, f"  {run['workers']} worker(s): {run['evaluations']} evaluations in {run['wall_s']:.1f}s "
                         f"({run['evaluations_per_hour_per_core']:.0f} per hour per core)")
        info(common, f"  speed-up {r['speedup']:.2f}x with {workers} workers (goal ≥ {r['goal_speedup']}x: "
                     f"{'met' if r['goal_met'] else 'not met'}; load average before {r['loadavg_before'][0]})")
        return r

    execute(common, body)


def _fmt(x: float | None) -> str:
    """A figure of a benchmark line, ``n/a`` when undefined."""
    return "n/a" if x is None else f"{x:.2f}"


@bench_app.command("fidelity")
def bench_fidelity_cmd(
    bank: BankOpt = None,
    robots: Annotated[int, typer.Option("--robots", help="genomes drawn as generation 0 draws them (issue: ≥ 12)")] = 12,
    seeds: Annotated[str, typer.Option("--seeds", help="PPO seeds, comma-separated (issue: ≥ 2)")] = "0,1",
    rung: Annotated[Optional[float], typer.Option("--rung", help="short budget as a fraction of the full one (default evolution.multi_fidelity.rungs[0])")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder (fidelity.json, fidelity.png)")] = Path("runs/fidelity"),
    cache: CacheOpt = None,
    evaluator: EvaluatorOpt = "ppo",
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Multi-fidelity check: Spearman ρ between short- and full-budget fitness, and the time successive halving saves."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.evolution.fidelity import bench_fidelity

        _check_experiment_args(None, bank)
        try:
            seed_list = tuple(int(x) for x in seeds.split(",") if x.strip())
        except ValueError:
            raise InputError(f"--seeds {seeds!r}: give integers separated by commas, e.g. 0,1") from None
        info(common, f"fidelity: {robots} robots × seeds {list(seed_list)}, {evaluator} evaluator")
        r = bench_fidelity(list(bank), cfg, _experiment_evaluator(evaluator), robots=robots, seeds=seed_list,
                           rung=rung, out=out, cache=cache, progress=lambda msg: info(common, f"  {msg}"))

        info(common, f"  Spearman ρ short ({r['short_frames']} frames) vs full ({r['full_frames']}): {_fmt(r['rho'])} "
                     f"(pooled {_fmt(r['rho_pooled'])}; two full-budget seeds agree at {_fmt(r['rho_full_seed_to_seed'])}); "
                     f"goal ρ ≥ {r['goal_rho']}: {'adopt' if r['adopt'] else 'do not adopt'}")
        info(common, f"  successive halving keeping {r['keep_fraction']:.0%} would save "
                     f"{_fmt(r['time_saved_fraction'])} of the evaluation time → {r.get('plot')}")
        return r

    execute(common, body)


@bench_app.command("inheritance")
def bench_inheritance_cmd(
    bank: BankOpt = None,
    parents: Annotated[int, typer.Option("--parents", help="parents drawn as generation 0 draws them; one mutated child each")] = 6,
    eval_points: Annotated[int, typer.Option("--eval-points", help="validations during each child's training")] = 5,
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder (inheritance.json)")] = Path("runs/inheritance"),
    cache: CacheOpt = None,
    evaluator: EvaluatorOpt = "ppo",
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Weight inheritance: frames each child needs to reach its parent's fitness from scratch and from the parent's policy."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.evolution.inheritance import bench_inheritance

        _check_experiment_args(None, bank)
        info(common, f"inheritance: {parents} parents, one child each, from scratch and inherited ({evaluator} evaluator)")
        r = bench_inheritance(list(bank), cfg, _experiment_evaluator(evaluator), parents=parents,
                              eval_points=eval_points, out=out, cache=cache,
                              progress=lambda msg: info(common, f"  {msg}"))

        for arm in ("scratch", "inherited"):
            a = r[arm]
            info(common, f"  {arm}: {a['reached_parent']}/{r['parents']} reached the parent's validation return "
                         f"(median {a['median_frames_to_parent']} frames), mean fitness {_fmt(a['mean_fitness'])}, "
                         f"{a['wall_s']:.0f} s of evaluation")
        info(common, f"  ρ(scratch, inherited) {_fmt(r['rho_scratch_vs_inherited'])}; inheritance made "
                     f"{_fmt(r['inherited_fitter_fraction'])} of the children fitter → {r.get('out')}")
        return r

    execute(common, body)


@bench_app.command("rerun")
def bench_rerun_cmd(
    prompt: Annotated[str, typer.Argument(help="the prompt of the timed `t2r run`")] = "frog",
    workdir: Annotated[Path, typer.Option("--workdir", help="workdir of the timed runs (emptied first)")] = Path("runs/bench-rerun"),
    evaluator: Annotated[str, typer.Option("--evaluator", help="ppo | synthetic (a cheap stand-in)")] = "ppo",
    preference: Annotated[str, typer.Option("--preference", help="preference of the first run and the identical rerun")] = "velocity",
    other: Annotated[str, typer.Option("--other-preference", help="preference of the third run")] = "energy",
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Cache check as a user meets it: `t2r run` three times as processes (first, identical, another preference)."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from flows.rerun_bench import bench_rerun

        for p in (preference, other):
            if p not in PREFERENCES:
                raise InputError(f"--preference {p!r}: unknown; choose from {', '.join(PREFERENCES)}")
        args = [a for p in preset or [] for a in ("--preset", p)] + (["--config", str(config)] if config else [])
        args += [a for s_ in set or [] for a in ("--set", s_)] + ["--evaluator", evaluator]
        r = bench_rerun(prompt, workdir, args, preference, other, progress=lambda m: info(common, f"  {m}"))
        info(common, f"  identical rerun {r['again_s']:.1f}s of {r['first_s']:.1f}s = {r['rerun_ratio']:.1%} "
                     f"(goal ≤ {r['goal_ratio']:.0%}: {'met' if r['goal_met'] else 'not met'}); another preference "
                     f"{'reused' if r['other_preference_reused_geometry'] else 'did not reuse'} the meshes and banks")
        return r

    execute(common, body)


# ----------------------------------------------------------------------------- t2r experiment
experiment_app = typer.Typer(help="The paper's comparisons: text vs primitive initialisation, diverse vs single bank.",
                             no_args_is_help=True)
app.add_typer(experiment_app, name="experiment")
_EXPERIMENT_PREFERENCES = ("general", "velocity", "energy")


def _experiment_common(preference: str | None, preset, config, set, show_config, json_out, debug) -> Common:
    good = preference in _EXPERIMENT_PREFERENCES
    return Common(list(preset or []) + ([preference] if good else []), config, set, show_config, json_out, debug)


def _check_experiment_args(preference: str | None, banks: list[Path] | None) -> None:
    if preference is not None and preference not in _EXPERIMENT_PREFERENCES:
        raise InputError(f"--preference {preference!r}: unknown; choose from {', '.join(_EXPERIMENT_PREFERENCES)}")
    if not banks:
        raise InputError("no part bank given; pass --bank DIR (a `t2r robot` output folder or its partbank/)")


def _experiment_evaluator(name: str):
    """``--evaluator``: the registry ``t2r evolve`` uses (ppo → PPOEvaluator, synthetic → SyntheticEvaluator)."""
    from t2r.evolution.evaluators import make_evaluator

    return make_evaluator(name)


@experiment_app.command("text-vs-primitive")
def experiment_text_vs_primitive(
    bank: Annotated[Optional[list[Path]], typer.Option("--bank", "-b", help="text robots' part bank: a `t2r robot` output folder or its partbank/ (repeatable)")] = None,
    n: Annotated[int, typer.Option("--n", help="robots of each kind (paper: 150)")] = 8,
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path("runs/text-vs-primitive"),
    evaluator: EvaluatorOpt = "ppo",
    seed: Annotated[Optional[int], typer.Option("--seed", help="draws of text variants and primitive designs (default evolution.seed)")] = None,
    target_mass: Annotated[Optional[float], typer.Option("--target-mass", help="primitive robots' mass, kg (default: mean of the banks' designs)")] = None,
    preference: Annotated[Optional[str], typer.Option("--preference", help="general | velocity | energy (the fitness)")] = None,
    cache: Annotated[Optional[Path], typer.Option("--cache", help="evaluation archive (default: <first bank>/evaluations for text robots, OUT/evaluations for primitive ones)")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Evaluate N text robots of the banks and N mass-matched primitive (RoboGrammar-style) robots at the same budget: table, box plot, Mann–Whitney U."""
    common = _experiment_common(preference, preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.evolution.banks import BankSet
        from t2r.evolution.experiments import text_vs_primitive

        _check_experiment_args(preference, bank)
        BankSet.load(list(bank))  # a missing or empty bank fails before any work
        ev = _experiment_evaluator(evaluator)
        s = cfg.evolution.seed if seed is None else seed
        info(common, f"text vs primitive: {n} + {n} robots, {evaluator} evaluator, preference {cfg.preference.name}")
        r = text_vs_primitive(list(bank), n, out, cfg, ev, s, target_mass_kg=target_mass, cache=cache,
                              progress=lambda msg: info(common, f"  {msg}"))
        for group in ("text", "primitive"):
            st = r["stats"][group]
            if st["n"]:
                info(common, f"  {group:>9}: n {st['n']}, median {st['median']:.4g}, mean {st['mean']:.4g}, "
                             f"q1–q3 {st['q1']:.4g}–{st['q3']:.4g}, best {st['best']:.4g}")
        p = "n/a" if r["mannwhitney_p"] is None else f"{r['mannwhitney_p']:.3g}"
        info(common, f"  Mann–Whitney U (two-sided): U {r['mannwhitney_u']}, p {p}; primitive mass "
                     f"{r['target_mass_kg']:.3f} kg; {r['evaluations_computed']} computed / "
                     f"{r['evaluations_cached']} cached → {r['table']}, {r['plot']}")
        return r

    execute(common, body)


@experiment_app.command("diverse-vs-single")
def experiment_diverse_vs_single(
    bank: Annotated[Optional[list[Path]], typer.Option("--bank", "-b", help="the diverse pool's part banks (repeatable)")] = None,
    single: Annotated[Optional[Path], typer.Option("--single", help="the single design's (species') part bank")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder (OUT/diverse and OUT/single are evolve runs)")] = Path("runs/diverse-vs-single"),
    evaluator: EvaluatorOpt = "ppo",
    seed: Annotated[Optional[int], typer.Option("--seed", help="the outer loop's seed, the same for both runs (default evolution.seed)")] = None,
    generations: Annotated[Optional[int], typer.Option("--generations", help="breeding generations (default evolution.generations)")] = None,
    preference: Annotated[Optional[str], typer.Option("--preference", help="general | velocity | energy (the fitness)")] = None,
    cache: Annotated[Optional[Path], typer.Option("--cache", help="evaluation archive (default: each run's first bank/evaluations)")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """The same evolution budget from a pool of several designs' banks and from one design's bank: best and mean fitness per generation."""
    common = _experiment_common(preference, preset, config, set, show_config, json_out, debug)
    extra = [f"evolution.generations={generations}"] if generations is not None else []

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.evolution.experiments import diverse_vs_single

        _check_experiment_args(preference, bank)
        if single is None:
            raise InputError("no single bank given; pass --single DIR (one design's `t2r robot` folder or partbank/)")
        ev = _experiment_evaluator(evaluator)
        s = cfg.evolution.seed if seed is None else seed
        started: dict[str, bool] = {}  # (``set`` is the --set option here)

        def progress(arm: str, event: Any) -> None:
            if arm not in started:
                started[arm] = True
                info(common, f"  {arm}: {'gen':>4} {'best':>9} {'mean':>9} {'new':>5}")
            if hasattr(event, "stats") and hasattr(event, "generation"):
                info(common, f"  {arm}: {event.generation:>4} {event.stats['best']:>9.4g} {event.stats['mean']:>9.4g} "
                             f"{event.new:>5}")

        r = diverse_vs_single(list(bank), single, out, cfg, ev, s, cache=cache, progress=progress)
        for arm in ("diverse", "single"):
            a = r[arm]
            info(common, f"  {arm:>7}: {len(a['designs'])} design(s), final best {a['final_best']:.4g}, mean "
                         f"{a['final_mean']:.4g}, {a['evaluated']} robots evaluated")
        info(common, f"  → {r['plot']}")
        return r

    execute(common, body, extra)


# ----------------------------------------------------------------------------- t2r compare
@app.command("compare")
def compare_cmd(
    workdir: Annotated[Optional[Path], typer.Option("--workdir", "-w", help="a `t2r run` folder holding mlflow.db (default runs/run)")] = None,
    tracking_uri: Annotated[Optional[str], typer.Option("--tracking-uri", help="tracking store instead: http://HOST:PORT or sqlite:///PATH.db")] = None,
    experiment: Annotated[Optional[list[str]], typer.Option("--experiment", "-e", help="experiment name (repeatable; default: every experiment)")] = None,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="where compare.png and compare.json go (default: WORKDIR/compare, else runs/compare)")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Compare preferences (and experiments) from the MLflow evolution runs: a table and a plot."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from rich.console import Console

        from t2r.tracking.compare import compare, table
        from t2r.tracking.mlflow_log import tracking_uri_for

        if workdir is not None and tracking_uri is not None:
            raise InputError("give --workdir DIR or --tracking-uri URI, not both")
        uri = tracking_uri or (None if workdir is not None else cfg.tracking.tracking_uri)
        wd = workdir if workdir is not None else Path("runs/run")  # `t2r run`'s default workdir
        uri = tracking_uri_for(wd, uri)
        r = compare(uri, out or (wd / "compare" if uri == tracking_uri_for(wd, None) else Path("runs/compare")),
                    experiment)
        Console(file=sys.stderr if common.json else sys.stdout, soft_wrap=True).print(table(r))
        info(common, f"plot → {r['plot']}")
        return r

    execute(common, body)


# ----------------------------------------------------------------------------- t2r serve
@app.command("serve")
def serve_cmd(
    schedule: Annotated[Path, typer.Argument(metavar="SCHEDULE", help="schedule file, e.g. configs/schedules/nightly.yaml")],
    api_url: Annotated[Optional[str], typer.Option("--api-url", help="Prefect server API (default $PREFECT_API_URL), e.g. http://127.0.0.1:4200/api")] = None,
    once: Annotated[bool, typer.Option("--once", help="register, run what is due now, wait for it and exit (schedules stay active)")] = False,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="check the file and the flows' parameters; contact no server")] = False,
    pool: Annotated[Optional[str], typer.Option("--pool", help="register on this process work pool for a worker (infra/prefect-worker.sh) and exit")] = None,
    limit: Annotated[Optional[int], typer.Option("--limit", help="flow runs executed at once here (default: no limit)")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Register the schedule file's deployments (cron + parameters each) on a Prefect server and run them."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        if sum([once, dry_run, pool is not None]) > 1:
            raise InputError("choose at most one of --once, --dry-run, --pool")
        if api_url:
            os.environ["PREFECT_API_URL"] = api_url  # before Prefect is imported; flow runs inherit it
        os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
        from flows.serve import serve_schedules

        mode = "dry_run" if dry_run else "once" if once else "pool" if pool else "serve"
        if mode == "serve":
            info(common, f"serving {schedule} on {api_url or os.environ.get('PREFECT_API_URL') or '?'} (Ctrl-C stops)")
        r = serve_schedules(schedule, mode, pool=pool, limit=limit)
        for d in r["deployments"]:
            info(common, f"  {d['deployment']}: cron {d['cron']} ({d['timezone']}) {d['parameters']}"
                         + (f" [{d['id']}]" if d.get("id") else ""))
        info(common, {"dry_run": "checked, nothing registered", "once": "registered; due runs done",
                      "pool": f"registered on work pool {pool}", "serve": "stopped"}[mode])
        return r

    execute(common, body)


def default_robot_urdf() -> Path:
    """The peer frog URDF from the shared test data (the default benchmark robot)."""
    from t2r.paths import shared_testdata

    path = shared_testdata() / "peer_urdf" / "example_frog" / "frog.urdf"
    if not path.exists():
        raise InputError(f"{path}: default robot not found; pass --robot PATH (a URDF, e.g. from t2r robot)")
    return path


# Commands defined in their own modules register themselves on `app` when imported here.
# (one line per module; keep this block just above main)
# --- command modules ---
from t2r import cli_fabrication  # noqa: E402,F401  (registers commands)
from t2r import cli_hardware  # noqa: E402,F401  (registers commands)
from t2r import cli_visuals  # noqa: E402,F401  (registers commands)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    # `python -m t2r.cli` runs this file as __main__, a second copy whose `app` the command modules
    # above do not register on: run the registered one.
    from t2r.cli import main as _registered_main

    _registered_main()
