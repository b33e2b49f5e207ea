"""BENCHMARKS.md from the benchmarks' own JSON summaries (``t2r bench … --json`` outputs).

Each JSON file in a results folder is recognised by its keys and turned into one table row
(benchmark, subject, figure, baseline measured in the same run); the table is written, never
edited by hand, so it cannot drift from what was measured. Files it does not recognise are
listed as skipped.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

Row = tuple[str, str, str, str]  # benchmark, subject, figure, same-run baseline


def _f(x: Any, nd: int = 2) -> str:
    return "—" if x is None else f"{x:.{nd}f}"


def _subject(d: dict[str, Any]) -> str:
    """A result's ``subject`` (added when it was saved), else its robot file's name."""
    return d.get("subject") or Path(d.get("robot", "robot")).stem


def _servo(d: dict[str, Any]) -> Row:
    amp = ", ".join(f"{hz} Hz {r:.2f}" for hz, r in d["amplitude_ratio"].items())
    s = d["servo"]
    return ("`t2r bench servo`", _subject(d),
            f"amplitude ratio (worst joint) {amp}; rise {d['rise_time_s'] * 1000:.0f} ms; peak {d['max_speed_rad_s']:.2f} "
            f"rad/s, drive torque {d['max_torque_nm']:.2f} N·m (kp {s['kp']}, kd {s['kd']}, armature {s['armature']})",
            f"limits {d['limits']['speed_rad_s']} rad/s, {d['limits']['effort_nm']} N·m; goal ≥ 0.8 at 2 Hz")


def _learn(d: dict[str, Any]) -> Row:
    t, b = d["trained"], d["baselines"]
    ol = b.get("open_loop")
    seed = d.get("ppo", {}).get("seed")
    fig = (f"{d.get('action_source', 'policy')}: {t['distance_m']:.2f} m forward, lateral {t['lateral_m']:.2f} m, "
           f"falls {t['falls']}, reachable-grid error {_f(t.get('reachable_vel_error_mps'), 3)} m/s, "
           f"slip {_f(t.get('foot_slip_mps'))} m/s, {d['budget_wall_s']:.0f} s, e2e/env-only "
           f"{_f(d['throughput'].get('ratio'))}")
    def loop(name: str, row: dict[str, Any] | None) -> str:
        return (f"{name} {row['distance_m']:.2f} m (lateral {row['lateral_m']:.2f}, reachable "
                f"{_f(row.get('reachable_vel_error_mps'), 3)})" if row else "")

    # files before v0.13 call the searched patterns alone "open_loop_unsteered"
    search = b.get("open_loop_search", b.get("open_loop_unsteered"))
    gp = d.get("gait_prior", {})
    kind = ("library lattice" if gp.get("lattice") else "library") if gp.get("blend") == "library" else "steered"
    parts = [f"{name} {b[key]['distance_m']:.2f} m" for name, key in (("zero", "zero_action"),
                                                                    ("random", "random_action")) if key in b]
    parts += [p for p in (loop(f"{kind} open loop" if search else "open loop", ol),
                          loop("searched patterns alone", search)) if p]
    base = ", ".join(parts)
    return ("`t2r bench learn`", f"{_subject(d)} seed {seed}", fig, base)


def _train_dmc(d: dict[str, Any]) -> Row:
    ref = d.get("reference")
    steps = d.get("control_steps", d["frames"] * d.get("frame_skip", 1))
    base = "goal ≥ 1000 frames/s"
    if ref:
        base = f"CleanRL PPO {ref['return']:.0f} ± {ref['std']:.0f} at {ref['control_steps']:,} control steps; " + base
    return ("`t2r train --dmc`", d["dmc"],
            f"return {_f(d['eval'].get('mean_return'), 1)} after {steps:,} control steps (frame skip "
            f"{d.get('frame_skip', 1)}), {d['frames_per_s']:.0f} frames/s end to end ({d.get('n_envs', 1)} envs, "
            f"{d.get('stepper', 'DMControlEnv')})", base)


def _env(d: dict[str, Any]) -> Row:
    cases = "; ".join(f"N={c['n_envs']} {c['terrain']} {c['steps_per_s']:.0f}/s ({c['ratio_to_ceiling']:.2f} × ceiling)"
                      for c in d["cases"])
    return ("`t2r bench env`", _subject(d), cases, "mujoco.rollout ceiling, DMControlWrapper")


def _evolve(d: dict[str, Any]) -> Row:
    return ("`t2r bench evolve`", d.get("evaluator", "evaluator"),
            f"{_f(d.get('evaluations_per_hour_per_core'), 0)} evaluations/h/core; 2 workers {_f(d.get('speedup'))}× of 1",
            "goal ≥ 1.7×")


def _rerun(d: dict[str, Any]) -> Row:
    other = d["phases"][2]
    return ("`t2r bench rerun`", f"`t2r run {d['prompt']}` {' '.join(d['run_args'])}",
            f"identical rerun {d['again_s']:.1f} s ({d['again_tasks_computed']} tasks computed) = "
            f"{d['rerun_ratio']:.1%} of the first; other preference {other['wall_s']:.1f} s, geometry "
            f"{'reused' if d['other_preference_reused_geometry'] else 'recomputed'}",
            f"first run {d['first_s']:.1f} s; goal ≤ {d['goal_ratio']:.0%}")


def _fidelity(d: dict[str, Any]) -> Row:
    per = ", ".join(f"seed {k} {_f(v.get('rho'))}" for k, v in d["per_seed"].items())
    return ("`t2r bench fidelity`", f"{d['robots']} robots, {d['short_frames']} vs {d['full_frames']} frames",
            f"Spearman ρ {_f(d['rho'])} ({per}; pooled {_f(d.get('rho_pooled'))}); successive halving keeping "
            f"{d['keep_fraction']:.0%} saves {_f(d.get('time_saved_fraction'))} of the evaluation time",
            f"two full-budget seeds agree at {_f(d.get('rho_full_seed_to_seed'))}; adopt at ρ ≥ {d['goal_rho']}")


def _inheritance(d: dict[str, Any]) -> Row:
    s, i = d["scratch"], d["inherited"]
    ops = ", ".join(sorted({r["operator"] for r in d.get("rows", []) if r.get("operator")})) or "mutated"
    return ("`t2r bench inheritance`", f"{d['parents']} parent/child pairs ({ops} children), {d['full_frames']} frames",
            f"inherited: {i['reached_parent']}/{d['parents']} reach the parent's validation return (median "
            f"{i['median_frames_to_parent']} frames), mean fitness {_f(i['mean_fitness'])}; ρ(scratch, inherited) "
            f"{_f(d.get('rho_scratch_vs_inherited'))}",
            f"from scratch: {s['reached_parent']}/{d['parents']} (median {s['median_frames_to_parent']} frames), "
            f"mean fitness {_f(s['mean_fitness'])}")


def _curriculum(d: dict[str, Any]) -> Row:
    t, e = d["terrain"], d["eval"]
    by = ", ".join(f"{k} {v:.1f}" for k, v in t["by_type"].items())
    per = ", ".join(f"{k} {v['distance_m']:.1f} m/{v['falls']} falls" for k, v in t["eval"].items())
    return ("`t2r train --terrain curriculum`", f"{_subject(d)}, {d['frames']:,} frames",
            f"mean level {t['mean_level']:.2f} at the end ({by}); flat forward test {e['distance_m']:.2f} m, "
            f"falls {e['falls']}; at level {t['eval_level']}: {per}; {d['wall_s']:.0f} s",
            "goal: mean level ≥ 3 within 2× the quick budget, flat forward ≥ 4.5 m")


#: (recogniser, row maker) in the order tried
KINDS: list[tuple[Callable[[dict], bool], Callable[[dict], Row]]] = [
    (lambda d: "amplitude_ratio_2hz" in d, _servo),
    (lambda d: "trained" in d and "baselines" in d, _learn),
    (lambda d: "terrain" in d and "eval" in d, _curriculum),
    (lambda d: "dmc" in d and "eval" in d, _train_dmc),
    (lambda d: "cases" in d, _env),
    (lambda d: "speedup" in d, _evolve),
    (lambda d: d.get("benchmark") == "rerun", _rerun),
    (lambda d: "rho_full_seed_to_seed" in d and "per_seed" in d, _fidelity),
    (lambda d: "rho_scratch_vs_inherited" in d, _inheritance),
]


def table_rows(results: list[Path]) -> tuple[list[tuple[Row, str]], list[str]]:
    """Rows (with their file name) of the recognised JSON files, and the names of those skipped."""
    rows, skipped = [], []
    for path in sorted(results):
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            skipped.append(path.name)
            continue
        maker = next((m for ok, m in KINDS if isinstance(data, dict) and ok(data)), None)
        if maker is None:
            skipped.append(path.name)
            continue
        try:
            rows.append((maker(data), path.name))
        except (KeyError, TypeError):
            skipped.append(path.name)
    return rows, skipped


def write_benchmarks_md(results_dir: Path, out: Path, machine: str) -> dict[str, Any]:
    """Write ``out`` (Markdown) from every ``*.json`` in ``results_dir``; returns a summary."""
    rows, skipped = table_rows(list(Path(results_dir).glob("*.json")))
    lines = [
        "# Benchmarks",
        "",
        f"Written by `t2r bench table {results_dir} --out {out.name}` from the JSON each benchmark printed "
        f"(`--json`); do not edit by hand. Machine: {machine}. Timings on a shared machine are noisy: compare "
        "figures with the baselines measured in the same run.",
        "",
        "| benchmark | subject | figure | same-run baseline / goal | source |",
        "|---|---|---|---|---|",
    ]
    for (bench, subject, fig, base), name in rows:
        lines.append(f"| {bench} | {subject} | {fig} | {base} | `{name}` |")
    out.write_text("\n".join(lines) + "\n")
    return {"out": str(out), "rows": len(rows), "skipped": skipped}
