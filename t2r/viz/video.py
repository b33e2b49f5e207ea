"""Walking videos of trained policies: play a ``policy.pt`` in the simulator, film it with a
tracking camera, write an mp4 (imageio-ffmpeg) or a GIF (Pillow) by the file's suffix.

A policy is found from what ``t2r train`` and ``t2r evolve`` write: a ``policy.pt`` file, a
training folder holding one, an evolution's ``best/`` folder or the evolution folder itself.
The robot is ``--robot`` when given, else the training's ``metrics.json`` ``robot``, else the
``robot/*.urdf`` beside the policy (an evolution's ``best/``). The sim config is the one the
policy was trained with — the training's ``config.json`` or the evolution's ``evolve.json`` —
when it is there, else the caller's; the gait prior (a residual policy's) comes from the policy
file's meta (loading is :func:`t2r.rl.export_onnx.load_trained`'s). The env is the training env
(:class:`t2r.sim.batched.BatchedLocomotionEnv`, one env) with the command held fixed; actions are
deterministic. A fall resets the env, as in training, and is counted (an episode also ends at
``sim.episode_s``). Frames are drawn every ``k`` control steps, ``k`` chosen so that the video
plays in real time at about the asked fps (the summary has the exact one).

:func:`best_video` is what ``t2r run`` and ``t2r evolve`` call after an evolution (``viz``
config section): the best robot's short, small video in ``OUT/video/best-<hash>.<format>``,
reused when it exists; skipped with a reason (never an error) when the best robot has no
trained policy (the synthetic evaluator) or no URDF, or when rendering fails.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from t2r.errors import InputError

os.environ.setdefault("MUJOCO_GL", "egl")

FORMATS = (".mp4", ".gif")


# ----------------------------------------------------------------------------- playing and filming
def frame_stride(control_dt: float, fps: float) -> tuple[int, float]:
    """Control steps per frame and the exact fps that plays the video in real time."""
    if not fps > 0:
        raise InputError(f"fps {fps}: must be > 0")
    k = max(1, int(round(1.0 / (fps * control_dt))))
    return k, 1.0 / (k * control_dt)


def play(tp, command: Sequence[float], seconds: float, fps: float = 25.0, size: tuple[int, int] = (240, 320), *,
         seed: int = 0, shadows: bool = True, azimuth: float = 150.0, elevation: float = -20.0,
         sink: Callable[[np.ndarray], None] | None = None) -> tuple[list[np.ndarray], dict[str, Any]]:
    """Film the loaded policy ``tp`` (:func:`t2r.rl.export_onnx.load_trained`) for ``seconds`` at the held ``command``;
    returns the frames (none kept when each goes to ``sink`` as it is drawn) and what happened
    (``frames``, ``fps``, ``steps``, ``falls``, ``distance_m``: the base's displacement in the plane
    since the last reset)."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

    from t2r.viz.robot_render import SceneCamera

    if not seconds > 0:
        raise InputError(f"--seconds {seconds}: must be > 0")
    env = tp.make_env(1, seed=seed)
    try:
        dt = float(env.core.control_dt)
        k, exact_fps = frame_stride(dt, fps)
        n_frames = max(1, int(round(seconds * exact_fps)))
        frames: list[np.ndarray] = []
        put = sink if sink is not None else frames.append
        falls = 0
        with SceneCamera(tp.urdf, tp.sim, size, shadows=shadows) as cam:
            distance = 1.6 * cam.index.size_m + 0.15

            def start_episode():
                td = env.reset()  # the held command applies to every new episode
                qpos, _ = env.qpos_qvel()
                cam.show(qpos[0])
                return td, cam.base_pos

            td = env.reset()
            td["observation"] = env.set_commands(np.asarray(command, dtype=float)[None]).to(td["observation"].dtype)
            qpos, _ = env.qpos_qvel()
            cam.show(qpos[0])
            start = cam.base_pos
            lookat = start.copy()
            put(cam.frame(lookat, azimuth, elevation, distance))
            with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
                for _ in range(1, n_frames):
                    for _ in range(k):
                        td = env.step(tp.actor(td))
                        if bool(td["next", "done"].reshape(-1)[0]):
                            falls += int(td["next", "terminated"].reshape(-1)[0])
                            td, start = start_episode()
                        else:
                            td = step_mdp(td)
                    qpos, _ = env.qpos_qvel()
                    cam.show(qpos[0])
                    lookat = 0.85 * lookat + 0.15 * cam.base_pos  # a smooth follow (a reset glides back)
                    put(cam.frame(lookat, azimuth, elevation, distance))
            moved = cam.base_pos - start
    finally:
        env.close()
    return frames, {"frames": n_frames, "fps": exact_fps, "steps": (n_frames - 1) * k, "control_dt": dt, "falls": falls,
                    "distance_m": float(np.hypot(moved[0], moved[1]))}


class VideoWriter:
    """Frames ((H, W, 3) uint8) into an mp4 (H.264, imageio-ffmpeg; streamed) or a GIF (Pillow; each
    frame kept as a palette image) by ``out``'s suffix, through a temporary sibling renamed into place
    when the ``with`` block ends without an error (removed otherwise)."""

    def __init__(self, out: str | Path, fps: float) -> None:
        self.out = Path(out)
        self.suffix = self.out.suffix.lower()
        if self.suffix not in FORMATS:
            raise InputError(f"{self.out}: choose a .mp4 or .gif file name")
        self.fps = float(fps)
        self.count = 0
        self._gif: list[Any] = []
        self._mp4 = None
        self.tmp = self.out.with_name(f".{self.out.stem}.tmp-{os.getpid()}{self.suffix}")

    def __enter__(self) -> "VideoWriter":
        self.out.parent.mkdir(parents=True, exist_ok=True)
        if self.suffix == ".mp4":
            import imageio.v2 as imageio

            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise InputError(f"{self.out}: mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg), or write "
                                 "a .gif") from None
            self._mp4 = imageio.get_writer(self.tmp, format="FFMPEG", mode="I", fps=self.fps, codec="libx264",
                                           pixelformat="yuv420p", macro_block_size=2, ffmpeg_log_level="error")
        return self

    def add(self, frame: np.ndarray) -> None:
        """Append one frame."""
        img = np.asarray(frame, dtype=np.uint8)
        if self._mp4 is not None:
            self._mp4.append_data(img)
        else:
            from PIL import Image

            self._gif.append(Image.fromarray(img).quantize(256))
        self.count += 1

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if self._mp4 is not None:
                self._mp4.close()
            if exc_type is None:
                if not self.count:
                    raise InputError("no frames to write")
                if self._gif:
                    self._gif[0].save(self.tmp, save_all=True, append_images=self._gif[1:], loop=0,
                                      duration=max(20, int(round(1000 / self.fps))))
                os.replace(self.tmp, self.out)
        finally:
            self._gif = []
            if self.tmp.exists():
                self.tmp.unlink()


def write_video(frames: Sequence[np.ndarray], out: str | Path, fps: float) -> Path:
    """Write ``frames`` ((H, W, 3) uint8) as an mp4 or a GIF by ``out``'s suffix, atomically (:class:`VideoWriter`)."""
    with VideoWriter(out, fps) as w:
        for f in frames:
            w.add(f)
    return w.out


def record_video(policy: str | Path, out: str | Path, *, command: Sequence[float] = (0.3, 0.0, 0.0),
                 seconds: float = 10.0, fps: float = 25.0, size: tuple[int, int] = (240, 320),
                 robot: str | Path | None = None, cfg=None, seed: int = 0, shadows: bool = True) -> dict[str, Any]:
    """Play ``policy`` and write its video to ``out`` (``.mp4`` or ``.gif``); returns the summary:
    ``out``, ``frames``, ``fps``, ``seconds`` (of video), ``size`` [h, w], ``command``, ``policy``,
    ``robot``, ``falls``, ``distance_m``, ``bytes``, ``wall_s``. ``cfg`` is the config to play in when
    the policy's folder does not hold the one it was trained with."""
    from t2r.rl.export_onnx import load_trained

    t0 = time.perf_counter()
    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise InputError(f"--out {out}: choose a .mp4 or .gif file name")
    h, w = (int(size[0]), int(size[1]))
    if out.suffix.lower() == ".mp4":
        h, w = h - h % 2, w - w % 2  # H.264 with 4:2:0 chroma takes even sizes
    tp = load_trained(policy, robot, cfg)  # a policy.pt, a `t2r train` folder or a `t2r evolve` folder
    _, exact_fps = frame_stride(tp.sim.dt * tp.sim.decimation, fps)  # the env's control period
    with VideoWriter(out, exact_fps) as writer:
        _, info = play(tp, command, seconds, fps, (h, w), seed=seed, shadows=shadows, sink=writer.add)
    return {"out": str(out), "frames": info["frames"], "fps": round(info["fps"], 4),
            "seconds": round(info["frames"] / info["fps"], 3), "size": [h, w], "command": [float(c) for c in command],
            "policy": str(tp.path), "robot": str(tp.urdf), "falls": info["falls"],
            "distance_m": round(info["distance_m"], 4), "bytes": out.stat().st_size,
            "wall_s": round(time.perf_counter() - t0, 2)}


# ----------------------------------------------------------------------------- after an evolution
def best_video(evolve_out: str | Path, cfg) -> dict[str, Any]:
    """The best robot's video of the evolution folder ``evolve_out`` (``cfg.viz``), or why there is none.

    Returns ``{"out", "frames", "fps", "seconds", "cached"}`` or ``{"skipped": reason}``; never raises.
    """
    v = cfg.viz
    if not v.best_video:
        return {"skipped": "viz.best_video is off"}
    out = Path(evolve_out)
    try:
        best = json.loads((out / "summary.json").read_text())["best"]
    except (OSError, ValueError, KeyError, TypeError):
        return {"skipped": f"{out}: no readable summary.json"}
    policy, urdf = best.get("policy"), best.get("urdf")
    if not policy or not str(policy).endswith(".pt") or not Path(policy).is_file():
        return {"skipped": "the best robot has no trained policy (the synthetic evaluator trains none)"}
    if not urdf or not Path(urdf).is_file():
        return {"skipped": "the best robot has no URDF to film"}
    path = out / "video" / f"best-{best.get('hash', 'robot')}.{v.video_format}"
    if path.is_file():
        return {"out": str(path), "cached": True}
    try:
        s = record_video(policy, path, command=v.video_command, seconds=v.video_seconds, fps=v.video_fps,
                         size=tuple(v.video_size), robot=urdf, cfg=cfg, shadows=False)
    except Exception as exc:  # noqa: BLE001 - a picture must never fail the run that made the robot
        return {"skipped": f"video failed: {type(exc).__name__}: {exc}".replace("\n", " ")[:300]}
    return {"out": s["out"], "frames": s["frames"], "fps": s["fps"], "seconds": s["seconds"], "cached": False,
            "wall_s": s["wall_s"]}
