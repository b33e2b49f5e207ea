"""Render the split robot (MuJoCo offscreen, ``MUJOCO_GL=egl``) with its joint frames drawn
as RGB arrows (x red, y green, z blue), like the paper's Fig. 3B/C."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def _arrow(scene, pos, direction, rgba, length=0.05, width=0.004) -> None:
    import mujoco

    if scene.ngeom >= scene.maxgeom:
        return
    z = np.asarray(direction, float) / np.linalg.norm(direction)
    x = np.cross(z, [0, 0, 1.0]) if abs(z[2]) < 0.9 else np.cross(z, [1.0, 0, 0])
    x /= np.linalg.norm(x)
    mat = np.column_stack([x, np.cross(z, x), z])
    g = scene.geoms[scene.ngeom]
    size = np.array([width, width, length])
    mujoco.mjv_initGeom(
        g, mujoco.mjtGeom.mjGEOM_ARROW, size, np.asarray(pos, float), mat.ravel(), np.asarray(rgba, np.float32)
    )
    scene.ngeom += 1


def _stage(spec) -> None:
    """Sky, light and a checker floor (visual group 1) so the robot reads as standing on the ground."""
    import mujoco

    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.96, 0.97, 1.0], rgb2=[0.80, 0.86, 0.93], width=64, height=64)
    tex = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                           rgb1=[0.86, 0.88, 0.90], rgb2=[0.74, 0.77, 0.80], width=256, height=256)
    mat = spec.add_material(name="grid", texrepeat=[10, 10])
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.55, 0.55, 0.55]
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1], diffuse=[0.5, 0.5, 0.5])
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1], material="grid", group=1,
                            contype=0, conaffinity=0)


def staged_model(urdf: str | Path, size: tuple[int, int], base_height: float = 0.0):
    """``urdf`` (floating base) on the render stage, its base origin ``base_height`` m above the
    floor, in the zero pose: ``(model, data)`` after ``mj_forward``, offscreen buffer ≥ ``size``."""
    import mujoco

    from t2r.geometry.urdf import mujoco_spec

    spec = mujoco_spec(Path(urdf), floating=True, floor=True)
    _stage(spec)
    spec.visual.global_.offwidth = max(size[1], 640)
    spec.visual.global_.offheight = max(size[0], 480)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[2] = base_height
    mujoco.mj_forward(model, data)
    return model, data


def render_robot(
    urdf: str | Path, out_png: str | Path, joints=None, size: tuple[int, int] = (480, 640), base_height: float = 0.0
) -> Path:
    """Render ``urdf`` in its zero pose with the base origin ``base_height`` m above the floor;
    ``joints`` (JointFrame list, robot frame) are drawn as arrows."""
    import imageio.v3 as iio
    import mujoco

    model, data = staged_model(urdf, size, base_height)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = data.xpos[1]
    cam.distance = 0.9
    cam.azimuth = 135
    cam.elevation = -25
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[1] = 1  # visual meshes only
    with mujoco.Renderer(model, size[0], size[1]) as r:
        r.update_scene(data, camera=cam, scene_option=opt)
        for j in joints or []:
            for k, rgba in enumerate(((1, 0, 0, 1), (0, 1, 0, 1), (0, 0, 1, 1))):
                _arrow(r.scene, np.asarray(j.origin) + [0, 0, base_height], j.rotation[:, k], rgba)
        img = r.render()
    out_png = Path(out_png)
    iio.imwrite(out_png, img)
    return out_png


# ----------------------------------------------------------------------------- the sim's scene, rendered
#: named camera views (azimuth, elevation) in degrees; the robot walks along +x
VIEWS: dict[str, tuple[float, float]] = {"iso": (135.0, -25.0), "side": (90.0, -8.0), "top": (90.0, -89.0)}
#: faces per mesh in the render-only model (the sim's meshes can have 20 k each: llvmpipe draws every one)
RENDER_FACES = 2000
ROBOT_RGBA = (0.80, 0.62, 0.45, 1.0)


def _decimate_meshes(root, faces: int) -> None:
    """Replace every mesh asset of ``root`` by a quadric decimation to at most ``faces`` faces (in place)."""
    import io

    meshes = root.find_all("mesh")
    if not meshes:
        return
    import trimesh

    from t2r.util.dm import mjcf

    for mesh in meshes:
        asset = getattr(mesh, "file", None)
        if asset is None or not getattr(asset, "contents", None):
            continue
        try:
            tm = trimesh.load(io.BytesIO(asset.contents), file_type=asset.extension.strip("."), force="mesh")
            if len(tm.faces) <= faces:
                continue
            small = tm.simplify_quadric_decimation(face_count=faces)
            if len(small.faces) >= 4:
                mesh.file = mjcf.Asset(small.export(file_type="stl"), ".stl")
        except Exception:  # noqa: BLE001 - a mesh that does not decimate is drawn as it is
            continue


def _dress(root, width: int, height: int) -> None:
    """Sky, a light checker floor and the offscreen buffer size on a scene's MJCF root (in place)."""
    root.asset.add("texture", name="t2r_sky", type="skybox", builtin="gradient", rgb1=[0.96, 0.97, 1.0],
                   rgb2=[0.80, 0.86, 0.93], width=64, height=64)
    for tex in root.asset.find_all("texture"):
        if tex.name == "grid":
            tex.rgb1, tex.rgb2 = [0.86, 0.88, 0.90], [0.74, 0.77, 0.80]
    for mat in root.asset.find_all("material"):
        if mat.name == "grid":  # squares of about 0.25 m on the 20 m floor: motion reads at a glance
            mat.texrepeat, mat.reflectance = [80, 80], 0.0
    for geom in root.worldbody.geom:  # the floor: group 2, drawn beside the robot's visual geoms (group 1)
        geom.group = 2
        if geom.type == "plane" and geom.size is not None:  # fewer, larger render quads: a 50 m plane at 0.1 m
            geom.size = [min(float(geom.size[0]), 20.0), min(float(geom.size[1]), 20.0), 1.0]  # spacing costs 0.5 M
    g = getattr(root.visual, "global")
    g.offwidth, g.offheight = max(width, 640), max(height, 480)
    root.visual.headlight.ambient = [0.35, 0.35, 0.35]
    root.visual.headlight.diffuse = [0.55, 0.55, 0.55]


class SceneCamera:
    """Offscreen pictures of a robot in the simulator's scene (:func:`t2r.robot.model.build_scene`).

    The render model is compiled from the same URDF and ``sim`` config as the training env, with
    only visual changes (sky, floor colour, meshes decimated to ``faces`` each), so the env's
    ``qpos`` rows can be shown as they are (:meth:`show`). Only the visual geoms (group 1) are
    drawn (the collision geoms of a robot without visuals). Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, urdf: str | Path, sim=None, size: tuple[int, int] = (240, 320), *,
                 faces: int = RENDER_FACES, shadows: bool = True) -> None:
        import mujoco

        from t2r.config import SimConfig
        from t2r.robot.model import build_scene, scene_index

        h, w = int(size[0]), int(size[1])
        if h < 16 or w < 16:
            raise ValueError(f"render size {h}×{w}: at least 16×16 pixels")
        scene = build_scene(urdf, sim or SimConfig())
        if faces > 0:
            _decimate_meshes(scene.robot.mjcf_model, faces)
        _dress(scene.root, w, h)
        self._physics = scene.physics()  # owns the model: keep it alive
        self.model = self._physics.model.ptr
        self.index = scene_index(scene, self._physics)
        m = self.model
        shown = 1 if (m.geom_group == 1).any() else 0  # a robot of collision geoms only: draw those
        rgb = m.geom_rgba[:, :3]
        grey = (m.geom_group == shown) & (m.geom_matid < 0) & np.all(np.isclose(rgb, rgb[:, :1]), axis=1)
        m.geom_rgba[grey] = ROBOT_RGBA  # grey (uncoloured) visual meshes: printed-plastic tan, as t2r.viz.render
        self.data = mujoco.MjData(m)
        self.size = (h, w)
        self.shadows = shadows
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 0
        self.option.geomgroup[shown] = 1  # the robot's visual meshes (its collision copies are group 0)
        self.option.geomgroup[2] = 1  # the floor (see _dress)
        self._renderer = mujoco.Renderer(self.model, h, w)
        self.default_pose()

    def default_pose(self) -> np.ndarray:
        """Base at the spawn height, joints at their defaults; returns qpos."""
        qpos = self.model.qpos0.copy()
        b = self.index.base_qpos
        qpos[b: b + 7] = [0.0, 0.0, self.index.spawn_height, 1.0, 0.0, 0.0, 0.0]
        qpos[self.index.joint_qpos] = self.index.default_joint_pos
        return self.show(qpos)

    def show(self, qpos: np.ndarray) -> np.ndarray:
        """Put the robot in ``qpos`` (one row of the env's qpos); returns it."""
        import mujoco

        self.data.qpos[:] = np.asarray(qpos, dtype=float)
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.qpos

    @property
    def base_pos(self) -> np.ndarray:
        """World position of the base (m)."""
        b = self.index.base_qpos
        return self.data.qpos[b: b + 3].copy()

    def frame(self, lookat: np.ndarray | None = None, azimuth: float = 135.0, elevation: float = -25.0,
              distance: float | None = None) -> np.ndarray:
        """One (H, W, 3) uint8 picture; ``lookat`` defaults to the base, ``distance`` to the robot's size."""
        import mujoco

        cam = mujoco.MjvCamera()
        cam.lookat[:] = self.base_pos if lookat is None else lookat
        cam.distance = float(distance if distance is not None else 2.0 * self.index.size_m + 0.15)
        cam.azimuth, cam.elevation = float(azimuth), float(elevation)
        r = self._renderer
        r.update_scene(self.data, camera=cam, scene_option=self.option)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(self.shadows)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        return r.render().copy()

    def views(self, names: tuple[str, ...] = tuple(VIEWS)) -> dict[str, np.ndarray]:
        """The named :data:`VIEWS` of the current pose, looking at the base."""
        unknown = [n for n in names if n not in VIEWS]
        if unknown:
            raise ValueError(f"view {unknown[0]!r}: choose from {', '.join(VIEWS)}")
        return {n: self.frame(azimuth=VIEWS[n][0], elevation=VIEWS[n][1]) for n in names}

    def close(self) -> None:
        """Free the GL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> "SceneCamera":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def render_views(urdf: str | Path, sim=None, size: tuple[int, int] = (240, 320),
                 names: tuple[str, ...] = tuple(VIEWS)) -> dict[str, np.ndarray]:
    """The robot of ``urdf`` standing in its default pose, from each named view (:data:`VIEWS`)."""
    with SceneCamera(urdf, sim, size) as cam:
        return cam.views(names)


def views_strip(views: dict[str, np.ndarray], path: str | Path, title: str = "") -> Path:
    """Tile the views side by side into one PNG with their names (and ``title``) written on."""
    from PIL import Image, ImageDraw

    imgs = list(views.values())
    h, w = imgs[0].shape[:2]
    top = 18 if title else 0
    sheet = Image.new("RGB", (w * len(imgs), h + top), "white")
    draw = ImageDraw.Draw(sheet)
    if title:
        draw.text((4, 3), title[:120], fill=(20, 20, 20))
    for i, (name, img) in enumerate(views.items()):
        sheet.paste(Image.fromarray(np.asarray(img, dtype=np.uint8)), (i * w, top))
        draw.text((i * w + 4, top + 3), name, fill=(30, 30, 30))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    sheet.save(tmp)
    os.replace(tmp, path)
    return path
