"""Renders and walking videos: three views of a robot, a policy filmed into GIF and mp4 (sizes and
frame counts), ``t2r video --json``, and the best-robot video that ``t2r run``/``t2r evolve`` write
(skipped with a reason when there is no trained policy). A meshless box robot and an untrained
network saved through the trainer's own checkpoint code keep every case at a few seconds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from t2r.cli import app
from t2r.config import Config, load_config
from t2r.errors import InputError

from box_robot import box_quadruped_urdf, make_policy_run

torch.set_num_threads(1)
runner = CliRunner()
SMALL = dict(seconds=1.0, fps=10.0, size=(48, 64), shadows=False)


@pytest.fixture(scope="module")
def policy(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("video")
    urdf = box_quadruped_urdf(root / "robot" / "robot.urdf")
    return make_policy_run(root / "train", urdf, gain=50.0, observe=False)


def test_three_views_of_a_robot(policy, tmp_path):
    from PIL import Image

    from t2r.viz.robot_render import VIEWS, render_views, views_strip

    views = render_views(policy.parent.parent / "robot" / "robot.urdf", size=(64, 80))
    assert list(views) == list(VIEWS) and all(v.shape == (64, 80, 3) and v.dtype == np.uint8 for v in views.values())
    imgs = list(views.values())
    assert all(v.std() > 5 for v in imgs)  # robot, floor and sky: not a flat colour
    assert all(np.abs(a.astype(int) - b.astype(int)).mean() > 3 for a, b in zip(imgs, imgs[1:]))  # distinct views
    png = views_strip(views, tmp_path / "views.png", title="boxbot")
    assert Image.open(png).size == (3 * 80, 64 + 18)


def test_gif_and_mp4_of_a_policy(policy, tmp_path):
    import imageio.v3 as iio
    from PIL import Image

    from t2r.viz.video import record_video

    gif = record_video(policy, tmp_path / "walk.gif", **SMALL)
    assert gif["frames"] == 10 and gif["fps"] == pytest.approx(10.0) and gif["seconds"] == pytest.approx(1.0)
    assert gif["robot"].endswith("robot.urdf") and gif["bytes"] > 2000
    im = Image.open(tmp_path / "walk.gif")
    assert im.n_frames == 10 and im.size == (64, 48) and im.info["duration"] == 100
    first = np.asarray(im.convert("RGB")).astype(int)
    im.seek(9)
    last = np.asarray(im.convert("RGB")).astype(int)
    assert first.std() > 5 and np.abs(first - last).mean() > 0.5  # the robot moves in the picture
    mp4 = record_video(policy, tmp_path / "walk.mp4", **{**SMALL, "size": (47, 63)})
    assert mp4["size"] == [46, 62]  # even sides for H.264 4:2:0
    frames = iio.imread(tmp_path / "walk.mp4", plugin="pyav") if _has_pyav() else _ffmpeg_frames(tmp_path / "walk.mp4")
    assert len(frames) == 10 and frames[0].shape[:2] == (46, 62)
    assert not list(tmp_path.glob(".*tmp*"))  # written atomically: no temporary file left


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def _ffmpeg_frames(path: Path) -> list[np.ndarray]:
    import imageio.v2 as imageio

    with imageio.get_reader(path, format="FFMPEG") as r:
        return [f for f in r]


def test_cli_video_json_and_errors(policy, tmp_path):
    out = tmp_path / "w.gif"
    r = runner.invoke(app, ["video", str(policy.parent), "--command", "0.2,0,0.1", "--out", str(out),
                            "--seconds", "0.5", "--fps", "10", "--size", "48x64", "--no-shadows", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert {"out", "frames", "fps", "seconds"} <= set(s) and s["frames"] == 5 and Path(s["out"]) == out
    assert s["command"] == [0.2, 0.0, 0.1] and out.stat().st_size > 1000
    for args, fragment in ((["--out", str(tmp_path / "w.avi")], ".mp4 or .gif"),
                           (["--command", "0.1,0", "--out", str(out)], "three numbers"),
                           (["--size", "big", "--out", str(out)], "HEIGHTxWIDTH")):
        bad = runner.invoke(app, ["video", str(policy), *args])
        lines = bad.stderr.strip().splitlines()
        assert bad.exit_code == 2 and len(lines) == 1 and fragment in lines[0], bad.output
    missing = runner.invoke(app, ["video", str(tmp_path / "nothing"), "--out", str(out)])
    assert missing.exit_code == 2 and "policy not found" in missing.stderr


def test_evolution_best_folder_finds_its_robot_and_config(policy, tmp_path):
    """An evolution's best/ holds policy.pt and robot/; its config is ../evolve.json."""
    import shutil

    from t2r.rl.export_onnx import load_trained, policy_file

    evo = tmp_path / "evo"
    (evo / "best").mkdir(parents=True)
    shutil.copy2(policy, evo / "best" / "policy.pt")
    shutil.copytree(policy.parent.parent / "robot", evo / "best" / "robot")
    cfg = Config().model_dump(mode="json")
    cfg["sim"]["episode_s"] = 7.0
    (evo / "evolve.json").write_text(json.dumps({"config": cfg}))
    assert policy_file(evo) == evo / "best" / "policy.pt"
    tp = load_trained(evo)
    assert tp.urdf == evo / "best" / "robot" / "robot.urdf" and tp.sim.episode_s == 7.0
    with pytest.raises(InputError, match="no policy.pt"):
        policy_file(tmp_path)


def test_best_video_after_an_evolution(policy, tmp_path):
    from t2r.viz.video import best_video

    cfg = load_config(overrides=["viz.video_seconds=0.5", "viz.video_fps=10", "viz.video_size=[48,64]"])
    out = tmp_path / "evo"
    out.mkdir()
    best = {"hash": "abc123", "policy": None, "urdf": None}
    (out / "summary.json").write_text(json.dumps({"best": best}))
    skipped = best_video(out, cfg)
    assert "no trained policy" in skipped["skipped"]
    (out / "summary.json").write_text(json.dumps({"best": {**best, "policy": str(out / "policy.json")}}))
    (out / "policy.json").write_text("{}")  # what the synthetic evaluator writes
    assert "no trained policy" in best_video(out, cfg)["skipped"]
    urdf = policy.parent.parent / "robot" / "robot.urdf"
    (out / "summary.json").write_text(json.dumps({"best": {**best, "policy": str(policy), "urdf": str(urdf)}}))
    made = best_video(out, cfg)
    assert made["out"] == str(out / "video" / "best-abc123.gif") and made["frames"] == 5 and not made["cached"]
    assert best_video(out, cfg) == {"out": made["out"], "cached": True}  # a rerun reuses it
    off = load_config(overrides=["viz.best_video=false"])
    assert best_video(out, off) == {"skipped": "viz.best_video is off"}
