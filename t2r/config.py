"""Typed configuration for every stage, YAML presets and dotted overrides.

One pydantic tree (:class:`Config`) is the single source of truth. Each pipeline stage
receives only its own section (``cfg.text2mesh``, ``cfg.sim`` ...) so that changing, say, a
preference weight does not invalidate the mesh cache.

Resolution order (later wins): model defaults → ``--preset`` YAML files (in the order given)
→ ``--config FILE`` → ``--set a.b=value`` overrides. Unknown keys and bad values raise
:class:`~t2r.errors.InputError` naming the dotted key path.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from t2r.errors import InputError


class Section(BaseModel):
    """Base of every config section: unknown keys are errors, assignments are validated."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


# --------------------------------------------------------------------------- text → mesh
class ProceduralConfig(Section):
    """The offline procedural provider (SDF creatures conditioned on a text embedding)."""

    resolution: int = Field(96, ge=24, le=256, description="marching-cubes grid cells along the longest axis")
    blend_k: int = Field(3, ge=1, le=8, description="number of nearest archetypes blended")
    temperature: float = Field(0.05, gt=0, description="softmax temperature over cosine similarities")
    variation: float = Field(0.12, ge=0, le=0.5, description="per-seed relative jitter of shape parameters")
    target_faces: int = Field(40000, ge=1000, le=400000, description="faces after decimation")
    embedding: Literal["minilm", "hashing"] = Field(
        "minilm", description="text embedding: the offline all-MiniLM-L6-v2 model, or a hashing fallback"
    )


class MeshyConfig(Section):
    """Meshy text-to-3D API client. The key comes from the MESHY_API_KEY env var only."""

    base_url: str = "https://api.meshy.ai"
    api_key_env: str = "MESHY_API_KEY"
    mode: Literal["preview"] = "preview"
    art_style: str | None = Field(
        "realistic", description="the paper's style; Meshy-6 ignores it: null leaves it out of the request"
    )
    negative_prompt: str = "low quality, low resolution, low poly, ugly, thin, brittle"
    ai_model: str | None = None
    format: Literal["glb", "obj", "stl"] = Field(
        "glb", description="model_urls entry to download (fbx/usdz are offered by Meshy but not loadable here)"
    )
    poll_interval_s: float = Field(5.0, gt=0)
    poll_backoff: float = Field(1.5, ge=1.0)
    poll_max_interval_s: float = Field(30.0, gt=0)
    timeout_s: float = Field(600.0, gt=0, description="give up on a task after this long")
    request_timeout_s: float = Field(30.0, gt=0)
    max_retries: int = Field(4, ge=0, le=20, description="retries per request on 429/5xx/network errors")
    retry_base_s: float = Field(2.0, ge=0)
    retry_max_s: float = Field(60.0, gt=0, description="cap of one computed retry back-off (Retry-After is honoured)")
    send_seed: bool = Field(True, description="send seed + i in each request (candidate i) for reproducibility")
    allow_partial: bool = Field(
        False, description="return the candidates that succeeded when some tasks fail (else any failure raises)"
    )


class CommandConfig(Section):
    """Run a local text-to-3D program. argv is a template with {prompt}, {seed}, {out}."""

    argv: list[str] = Field(default_factory=list)
    timeout_s: float = Field(900.0, gt=0)
    output_glob: str = Field("*.{stl,obj,ply,glb,gltf,off}", description="where to find the mesh in {out}")
    stderr_tail_lines: int = Field(20, ge=1, le=1000, description="stderr lines quoted when the command fails")


class ImportConfig(Section):
    """Mesh file import (also used by the `file` provider)."""

    units: Literal["auto", "m", "cm", "mm", "in"] = "auto"
    up_axis: Literal["auto", "x", "y", "z", "-x", "-y", "-z"] = "auto"
    max_faces: int = Field(2_000_000, ge=1)
    max_bytes: int = Field(200 * 1024 * 1024, ge=1)


class ScreeningConfig(Section):
    """Automatic screening of candidate meshes (the paper's manual filter, automated)."""

    fragment_volume_fraction: float = Field(
        0.02, ge=0, lt=0.5, description="floating parts smaller than this fraction of the total are dropped"
    )
    symmetry_threshold: float = Field(0.80, ge=0, le=1, description="minimum bilateral symmetry score")
    leg_count: int = Field(4, ge=1)
    leg_slice_fraction: float = Field(
        0.12, gt=0, lt=1, description="height band above the ground (fraction of height) where legs are counted"
    )
    min_leg_area_fraction: float = Field(0.01, ge=0, lt=1, description="leg blobs smaller than this are noise")
    orient: bool = Field(True, description="normalise orientation: z up, x forward, legs along ±y, centred")
    voxel_resolution: int = Field(80, ge=16, le=256, description="solid voxels along the longest side (probes)")
    symmetry_max_angle_deg: float = Field(10.0, ge=0, le=45, description="sagittal plane search: ± yaw, deg")
    symmetry_max_offset_fraction: float = Field(
        0.05, ge=0, le=0.5, description="sagittal plane search: ± y offset, fraction of the longest side"
    )
    symmetry_steps: int = Field(5, ge=1, le=50, description="search steps on each side of zero (yaw, offset)")
    level_max_tilt_deg: float = Field(
        25.0, ge=0, le=60, description="level the mesh on the largest downward hull facet within this tilt"
    )
    sagittal_tie: float = Field(
        0.03, ge=0, le=1, description="mirror scores closer than this: x = the body's long axis instead"
    )
    forward_ambiguity: float = Field(
        0.05, ge=0, le=1, description="head-end score (overhang + raised head) below this keeps the input sign"
    )
    head_top_fraction: float = Field(
        0.05, gt=0, le=0.5, description="the top-most part (fraction of height) taken as the head cue"
    )
    max_hole_fraction: float = Field(
        1.0, ge=0, description="holes with a rim longer than this × the longest side are not patched"
    )
    up_candidates_from_hull: int = Field(
        6, ge=0, le=32, description="largest convex-hull facets also tried as the stance plane"
    )
    input_axes_prior_deg: float = Field(
        10.0, ge=0, le=90, description="input this close to z-up/legs-±y: keep its y (on ties) and x sign"
    )


class Text2MeshConfig(Section):
    """Text → mesh stage."""

    provider: str = Field("procedural", description="registered provider name")
    candidates: int = Field(4, ge=1, le=64)
    seed: int = 0
    prompt_template: str = 'Quadrupedal walking robot resembling a "{description}"'
    max_prompt_words: int = Field(12, ge=1)
    max_prompt_chars: int = Field(120, ge=1)
    procedural: ProceduralConfig = Field(default_factory=ProceduralConfig)
    meshy: MeshyConfig = Field(default_factory=MeshyConfig)
    command: CommandConfig = Field(default_factory=CommandConfig)
    importer: ImportConfig = Field(default_factory=ImportConfig)
    screening: ScreeningConfig = Field(default_factory=ScreeningConfig)
    render_size: int = Field(320, ge=64, le=2048, description="contact-sheet tile size in pixels")


# --------------------------------------------------------------------------- later stages
class GeometryConfig(Section):
    """Mesh → kinetic robot (slicing, joints, pockets, URDF, augmentation)."""

    target_volume_cm3: float = Field(6300.0, gt=0, description="printed volume after normalisation (paper)")
    variants: int = Field(30, ge=1, le=30)
    # repair / input
    max_faces: int = Field(
        20000, ge=500, description="decimate the input to about this many faces before processing (speed)"
    )
    fragment_volume_fraction: float = Field(
        0.01, ge=0, lt=0.5, description="floating parts below this fraction of the volume are dropped"
    )
    remesh_resolution: int = Field(
        96, ge=16, le=256, description="grid cells along the longest axis when remeshing"
    )
    # slicing
    strategy: Literal["auto", "paper", "official", "upright"] = Field(
        "auto", description="leg split: paper (area minimum along ±y), official (first 3-piece cut), upright"
    )
    slice_step_m: float = Field(0.004, gt=0, description="step between slicing planes (m)")
    smoothing_sigma_m: float = Field(0.008, ge=0, description="Gaussian smoothing of area curves (m)")
    min_prominence: float = Field(
        0.05, ge=0, lt=1, description="ignore area minima shallower than this fraction of the curve's range"
    )
    min_shoulder_offset_m: float = Field(0.01, ge=0, description="shoulder planes at least this far from the origin")
    knee_ground_margin_m: float = Field(0.02, ge=0, description="knee planes stop this far above the ground (paper)")
    min_leg_volume_fraction: float = Field(
        0.005, gt=0, lt=0.25, description="a leg component must hold at least this fraction of the volume"
    )
    official_steps: int = Field(10, ge=2, le=100, description="planes tried by the official strategies")
    mirror_warn_m: float = Field(0.01, ge=0, description="warn when left/right joints differ more than this from mirrored")
    # clearance, pockets, channel (official code)
    clearance_m: float = Field(0.04, ge=0, description="limb clearance across a joint (half on each side)")
    pocket_size_m: tuple[float, float, float] = Field(
        (0.0444, 0.0444, 0.018), description="servo pocket width × height × depth (m)"
    )
    channel_size_m: tuple[float, float] = Field(
        (0.0705, 0.1285), description="electronics channel width (y) × length (x) (m), cut through the base along z"
    )
    cut_pockets: bool = True
    min_wall_m: float = Field(0.002, ge=0, description="warn when a pocket leaves a thinner wall than this (m)")
    # mass model
    pla_density_g_cm3: float = Field(1.24, gt=0)
    infill: float = Field(
        0.15, gt=0, le=1,
        description="sparse infill of the interior; a solid shell (t2r/data/bom.yaml printing: shells × line width) comes on top",
    )
    # hardware (servos, horns, fasteners, electronics) comes from the bill of materials t2r/data/bom.yaml
    # collision / export
    coacd_threshold: float = Field(0.1, gt=0, le=1)
    coacd_max_hulls: int = Field(8, ge=1, le=64)
    coacd_max_vertices: int = Field(64, ge=8, le=256)
    coacd_preprocess: Literal["off", "on", "auto"] = "off"
    coacd_resolution: int = Field(300, ge=100, le=5000, description="CoACD sampling resolution")
    coacd_max_input_faces: int = Field(2000, ge=100, description="links are decimated to this before CoACD")
    visual_max_faces: int = Field(6000, ge=200, description="faces per link visual mesh")
    joint_limit_rad: float = Field(1.2, gt=0)
    joint_effort_nm: float = Field(3.8, gt=0)
    joint_velocity_rad_s: float = Field(5.4, gt=0)
    shoulder_axis: Literal["x", "y", "z"] = Field("z", description="joint-frame axis of the base URDF's shoulders")
    knee_axis: Literal["x", "y", "z"] = Field("x", description="joint-frame axis of the base URDF's knees")
    # augmentation
    leg_length_step_m: float = Field(0.005, gt=0, description="leg lengthening per augmentation step (paper)")
    leg_length_steps: int = Field(10, ge=1, le=20)
    seed: int = 0


class FabricationConfig(Section):
    """``t2r fabricate``: print bed, print speeds for the time estimate, splitting.

    Material is not set here: PLA density and infill come from ``geometry`` (the mass model),
    shells, line width and layer height from the bill of materials' ``printing`` section."""

    bed_mm: tuple[float, float, float] = Field(
        (300.0, 300.0, 400.0), description="build volume x × y × z (mm): Creality CR-10 Smart Pro"
    )
    bed_margin_mm: float = Field(5.0, ge=0, description="kept free on each side of the bed (mm)")
    shell_speed_mm_s: float = Field(40.0, gt=0, description="print speed of walls and skins (mm/s)")
    infill_speed_mm_s: float = Field(80.0, gt=0, description="print speed of sparse infill (mm/s)")
    max_flow_mm3_s: float = Field(12.0, gt=0, description="hot-end volumetric flow limit (mm³/s)")
    layer_overhead_s: float = Field(3.0, ge=0, description="travel, retraction and layer change per layer (s)")
    orient_candidates: int = Field(12, ge=1, le=200, description="largest flat faces tried as the print base")
    min_base_fraction: float = Field(
        0.25, ge=0, le=1, description="a base that fits the bed must be this share of the largest one, else split"
    )
    max_split_depth: int = Field(3, ge=0, le=6, description="rounds of plane splits for parts larger than the bed")
    render: bool = Field(True, description="write the assembly sheet (PNG)")
    in_pipeline: bool = Field(True, description="`t2r run` writes the best robot's print pack (WORKDIR/fabricate/)")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class RewardTerm(Section):
    """One entry of ``sim.rewards``: the term's weight (0 = not computed) and, in the subclasses,
    the term's own parameters (IsaacLab's shape: one config entry per term).

    A plain number is read as the weight: ``heading_error: -2.0`` is ``heading_error: {weight: -2.0}``
    (the term's parameters keep their defaults).
    """

    weight: float = 0.0

    @model_validator(mode="before")
    @classmethod
    def _number_is_weight(cls, data: Any) -> Any:
        if _is_number(data):
            return {"weight": data}
        return data


class MovingTerm(RewardTerm):
    """A term that is 0 while the xy command is (near) zero."""

    min_command: float = Field(0.1, ge=0, description="the term is 0 while ‖cmd_xy‖ ≤ this, m/s")


class GatedTerm(RewardTerm):
    """A reward that may be paid only in proportion to progress along the commanded path (``gated``)."""

    gated: bool = Field(False, description="× clip(progress along the commanded path / commanded speed, 0, 1) while "
                        "‖cmd_xy‖ > gate_min_command: a robot that stands on a walking command earns nothing from it")
    gate_min_command: float = Field(0.1, ge=0, description="m/s; at or below it the command does not move and the gate is 1")


class TrackingLinVelTerm(GatedTerm):
    """exp(−‖v*_xy − v_xy‖² / sigma)."""

    weight: float = 1.0
    sigma: float = Field(0.25, gt=0, description="(m/s)²; the official 0.25 is for 1 m/s commands")


class TrackingAngVelTerm(GatedTerm):
    """exp(−(ω*_z − ω_z)² / sigma)."""

    weight: float = 0.5
    sigma: float | None = Field(
        None, gt=0, description="(rad/s)²; null = tracking_lin_vel.sigma (the official code's one σ)"
    )


class LinVelZTerm(RewardTerm):
    """v_z² (m²/s²)."""

    weight: float = -4.0


class AngVelXYTerm(RewardTerm):
    """‖ω_xy‖² (rad²/s²)."""

    weight: float = -0.05


class OrientationTerm(RewardTerm):
    """‖g_xy‖² of the projected gravity (0 when level)."""

    weight: float = -0.5


class TorquesTerm(RewardTerm):
    """‖τ‖² (N²·m²)."""

    weight: float = -2e-5


class DofAccTerm(RewardTerm):
    """‖q̈‖² (rad²/s⁴)."""

    weight: float = -5e-7


class ActionRateTerm(RewardTerm):
    """‖a − a_prev‖²."""

    weight: float = -5e-5


class FeetAirTimeTerm(MovingTerm):
    """Σ_feet (t_air − target_s) at touch-down, while moving."""

    weight: float = 0.1
    target_s: float = Field(0.5, ge=0, description="air time paid 0 at touch-down, s")


class FeetStanceTimeTerm(MovingTerm):
    """Σ_feet (t_stance − target_s) at lift-off, while moving."""

    weight: float = 0.1
    target_s: float = Field(0.5, ge=0, description="stance time paid 0 at lift-off, s")


class JointPowerTerm(RewardTerm):
    """Σ|q̇·τ| (W); 0 in PPO, energy enters through selection."""


class HeadingErrorTerm(RewardTerm):
    """|heading target − heading| in heading mode, rad (negative weight: a linear price on the
    heading error, which the yaw-rate kernel barely sees)."""


class LinVelPathCrossTerm(MovingTerm):
    """Speed across the world direction of the command (the body command turned by the heading
    error, clipped ±0.15 rad) / commanded speed, in [0, 1], while moving (negative weight: prices
    crab and heading offset together, i.e. the forward test's drift rate)."""


class LinVelPathProgressTerm(MovingTerm):
    """Speed along the world direction of the command (the body command turned by the full heading
    error) / commanded speed, clipped to ±1, while moving (dense shaping along the path: turning
    away costs)."""


class HeadingHoldTerm(GatedTerm):
    """exp(−|heading error| / scale_rad) in heading mode: heading_error's price as a reward that
    never drives the clipped total to 0."""

    scale_rad: float = Field(0.25, gt=0, description="e-folding heading error, rad")


class LinVelPathStraightTerm(MovingTerm, GatedTerm):
    """exp(−lin_vel_path_cross's fraction / scale) while moving: the drift price as a reward that
    never drives the clipped total to 0."""

    scale: float = Field(0.2, gt=0, description="e-folding cross-speed fraction")


class RewardsConfig(Section):
    """``sim.rewards``: one entry per reward term (DESIGN §4, official Text2Robot code), its weight
    and its own parameters; the reward of a control step is Σ weight · term · dt (t2r.sim.rewards).

    ``sim.rewards.<term>=W`` sets a weight, ``sim.rewards.<term>.<param>=V`` a parameter.
    """

    tracking_lin_vel: TrackingLinVelTerm = Field(default_factory=TrackingLinVelTerm)
    tracking_ang_vel: TrackingAngVelTerm = Field(default_factory=TrackingAngVelTerm)
    lin_vel_z: LinVelZTerm = Field(default_factory=LinVelZTerm)
    ang_vel_xy: AngVelXYTerm = Field(default_factory=AngVelXYTerm)
    orientation: OrientationTerm = Field(default_factory=OrientationTerm)
    torques: TorquesTerm = Field(default_factory=TorquesTerm)
    dof_acc: DofAccTerm = Field(default_factory=DofAccTerm)
    action_rate: ActionRateTerm = Field(default_factory=ActionRateTerm)
    feet_air_time: FeetAirTimeTerm = Field(default_factory=FeetAirTimeTerm)
    feet_stance_time: FeetStanceTimeTerm = Field(default_factory=FeetStanceTimeTerm)
    joint_power: JointPowerTerm = Field(default_factory=JointPowerTerm)
    heading_error: HeadingErrorTerm = Field(default_factory=HeadingErrorTerm)
    lin_vel_path_cross: LinVelPathCrossTerm = Field(default_factory=LinVelPathCrossTerm)
    lin_vel_path_progress: LinVelPathProgressTerm = Field(default_factory=LinVelPathProgressTerm)
    heading_hold: HeadingHoldTerm = Field(default_factory=HeadingHoldTerm)
    lin_vel_path_straight: LinVelPathStraightTerm = Field(default_factory=LinVelPathStraightTerm)


class GaitPriorConfig(Section):
    """Open-loop gait prior (trajectory generator) added to the policy's joint targets.

    When enabled, training first searches one periodic joint pattern per direction
    (:mod:`t2r.sim.gait_search`, cross-entropy-style elite search on the batched env) at the
    clock frequency ``sim.gait_clock_hz``; the env then plays the command-blended patterns and
    the policy learns the residual (:mod:`t2r.sim.gait_prior`). Off by default (the paper's
    plain PPO).
    """

    enabled: bool = False
    use: Literal["residual", "clone"] = Field(
        "residual", description="residual: the env adds the prior to the policy's targets; clone: the policy network "
        "is behaviour-cloned from the prior (t2r.rl.imitation) and then acts alone"
    )
    clone_steps: int = Field(250, ge=1, description="control steps of every training env recorded as demonstrations")
    clone_epochs: int = Field(30, ge=1, description="regression passes over the demonstrations")
    clone_batch: int = Field(4096, ge=1, description="regression minibatch (the library preset: 512, 8× the gradient "
                             "steps; its fit to the lattice teacher 0.11 → 0.07-0.08 rad)")
    clone_noise: float = Field(0.05, ge=0, description="joint-target noise (rad) while recording (DART)")
    dagger_rounds: int = Field(2, ge=0, description="DAgger rounds after the first fit: the network drives, the "
                                                    "prior labels the states it visits, refit on all (t2r.rl.imitation)")
    directions: list[Literal["x+", "x-", "y+", "y-", "yaw+", "yaw-"]] = Field(
        default_factory=lambda: ["x+", "x-", "y+", "y-", "yaw+", "yaw-"]
    )
    population: int = Field(96, ge=4, description="candidate patterns per direction and round")
    rounds: int = Field(5, ge=1, description="search rounds (the first samples at random)")
    elite_frac: float = Field(0.125, gt=0, le=0.5)
    episode_s: float = Field(3.0, gt=0, description="open-loop test length per candidate, s (5 s finds the procedural "
                             "frog a far better prior, but PPO then drifts on the peer frog's; see the README)")
    warmup_s: float = Field(1.0, ge=0, description="speed is measured after this transient, s")
    amp_max: float = Field(1.0, gt=0, description="joint oscillation amplitude bound, rad")
    bias_max: float = Field(0.5, ge=0, description="joint offset bound around the default pose, rad")
    drift_weight: float = Field(1.0, ge=0, description="score = progress − this × (sideways speed + L·|yaw rate|)")
    drift_lever_m: float = Field(
        2.0, ge=0, description="L: metres of sideways error per radian of heading drift (≈ speed × test length / 2: "
        "0.2 m/s over 20 s → 2 m), so a slowly turning gait scores as the drift it causes"
    )
    observe_weights: bool = Field(
        False, description="append the prior's blend weights (which tested gait plays, how strongly) to the "
        "observation, so the residual can condition on the gait mode (PMTG feeds its generator's state too)"
    )
    full_at: float = Field(0.5, gt=0, le=1, description="a pattern plays in full from this fraction of its speed up")
    blend: Literal["sum", "dominant"] = Field(
        "sum", description="sum: linear gaits share one amplitude, turning adds on top; dominant: only the "
        "best-matching tested gait plays"
    )
    mirror: list[Literal["x+", "x-", "y+", "y-", "yaw+", "yaw-"]] = Field(
        default_factory=lambda: ["x+", "x-"], description="directions that also search mirror-symmetric gaits (right "
        "legs play the left legs' motion mirrored, at once or half a cycle later: no crab, no turn); the better "
        "of the free and the symmetric winner is kept"
    )
    mirror_transfer: bool = Field(False, description="after the validation, replay each of y+/y-/yaw+/yaw- beside "
                                  "the mirror image of its opposite's winner (a left/right symmetric robot walks "
                                  "both ways alike) and keep the better; the search often finds one side only")
    mirror_tol: float = Field(0.15, gt=0, le=1, description="a joint's mirror partner lies within this × robot size")
    validate_top: int = Field(4, ge=1, description="best candidates per direction replayed for validation")
    validate_s: float = Field(6.0, gt=0, description="validation episode length (several envs per candidate), s")
    steer: bool = Field(True, description="calibrate a left/right stride differential that turns the walking gait "
                                          "by the yaw command (t2r.sim.steering)")
    steer_max: float = Field(0.4, ge=0, lt=1, description="largest stride differential u (amplitudes × 1 ± u)")
    library: bool = Field(False, description="measure a library of open-loop gaits made from the searched patterns "
                          "(amplitudes, stride differentials, walking + sideways/turning pairs) and play, per command, "
                          "the one of least expected error (t2r.sim.gait_library); needs use: clone")
    library_lookup: Literal["nearest", "lattice"] = Field(
        "nearest", description="nearest: each command plays its entry of least expected error (irregular in the "
        "command); lattice: entries are picked at library_lattice's nodes only and blended trilinearly between them "
        "(a teacher continuous in the command, which the cloned network can fit)")
    library_lattice: list[list[float]] = Field(
        default_factory=lambda: [[-0.3, -0.15, 0.0, 0.15, 0.3], [-0.15, 0.0, 0.15], [-0.5, -0.2, 0.0, 0.2, 0.5]],
        description="library_lookup lattice: increasing node values of the vx (m/s), vy (m/s) and yaw-rate (rad/s) "
        "axes (the reachable grid's, and yaw ±0.2 for the small turns that hold a heading)")
    node_search: bool = Field(False, description="library_lookup lattice: search a gait for each lattice node whose "
                              "library entry misses its command by more than node_search_tol (t2r.sim.node_search)")
    node_search_nodes: int = Field(24, ge=1, description="node search: at most this many nodes, the worst served first")
    node_search_population: int = Field(32, ge=4, description="node search: candidates per node and round")
    node_search_rounds: int = Field(4, ge=1, description="node search: rounds of episode_s before the validation")
    node_search_tol: float = Field(0.05, ge=0, description="node search: a node whose entry's error (m/s, yaw rate × "
                                   "node_search_lever_m, spread included) exceeds this is searched")
    node_search_lever_m: float = Field(1.0, ge=0, description="node search: metres per rad/s of yaw-rate error (the "
                                       "library's lever_m, 0.25 m, lets a walking node take a gait that turns "
                                       "0.26 rad/s off its command)")
    restart_below_score: float = Field(0.0, ge=0, description="when the restart_on pattern's validation score (m/s: its "
                                       "speed less the drift price) is below this, search again with restart_episode_s "
                                       "episodes and keep, per direction, the better validated pattern of the two "
                                       "(0: never restart)")
    restart_on: Literal["x+", "x-", "y+", "y-"] = "x+"
    restart_episode_s: float = Field(5.0, gt=0, description="candidate episode length of the restart, s")
    seed: int = 0

    @model_validator(mode="after")
    def _lattice_axes(self) -> GaitPriorConfig:
        ax = self.library_lattice
        if len(ax) != 3 or any(len(a) < 2 or any(b <= a_ for a_, b in zip(a, a[1:])) for a in ax):
            raise ValueError("library_lattice: give three axes (vx, vy, yaw rate), each of ≥ 2 increasing values")
        return self


class SimConfig(Section):
    """Simulation: timing, actuators, commands, observation scales, reward terms."""

    dt: float = Field(0.005, gt=0)
    decimation: int = Field(4, ge=1)
    episode_s: float = Field(20.0, gt=0)
    n_envs: int = Field(256, ge=1)
    seed: int = 0
    # servo (Hiwonder HTD-45H as in the paper) and PD law
    kp: float = Field(21.1, ge=0, description="servo position-loop stiffness, N·m/rad (t2r.robot.servo: why)")
    kd: float = Field(0.3, ge=0, description="servo position-loop damping, N·m·s/rad (on top of back-EMF)")
    effort: float = Field(3.8, gt=0, description="servo torque limit (stall torque), N·m")
    velocity: float = Field(5.4, gt=0, description="servo speed limit, rad/s (PD set-point rate limit)")
    no_load_speed: float = Field(4.4, gt=0, description="speed where the drive torque reaches 0, rad/s (below the "
                                 "5.4 limit: loads carry light limbs faster; t2r.robot.servo)")
    back_emf: bool = Field(True, description="torque–speed derating as back-EMF damping effort/no_load_speed")
    joint_range: float = Field(1.2, gt=0, description="joint limit ±, rad")
    armature: float = Field(0.01, ge=0, description="reflected rotor inertia per joint, kg·m²")
    frictionloss: float = Field(0.05, ge=0, description="dry friction of the servo's gear train per joint, N·m")
    action_scale: float = Field(0.5, gt=0, description="target = action_scale·a + default")
    action_clip: float = Field(2.4, gt=0, description="|a| bound of the action spec")
    # commands
    cmd_lin_vel_x: float = Field(0.5, ge=0, description="vx ∈ ±this (m/s) before size scaling")
    cmd_lin_vel_y: float = Field(0.5, ge=0, description="vy ∈ ±this (m/s) before size scaling")
    cmd_ang_vel_yaw: float = Field(1.0, ge=0, description="yaw rate ∈ ±this (rad/s) before size scaling")
    cmd_scale_by_size: bool = Field(True, description="scale ranges by sqrt(max bbox extent / 0.5 m)")
    cmd_zero_below: float = Field(0.0, ge=0, description="‖cmd_xy‖ below this is set to 0 (m/s)")
    heading_mode: bool = Field(True, description="yaw command from a heading target (legged_gym)")
    cmd_heading_relative: bool = Field(False, description="heading targets drawn within ±cmd_heading_max of the "
                                       "current heading (else absolute in ±π, legged_gym)")
    cmd_heading_max: float = Field(3.141592653589793, gt=0, le=3.141592653589793, description="rad, with cmd_heading_relative")
    cmd_forward_fraction: float = Field(0.0, ge=0, le=1, description="share of command draws that are straight ahead "
                                        "(vx ≥ 0, vy 0, heading kept), like the forward test")
    cmd_yaw_rate_fraction: float = Field(0.0, ge=0, le=1, description="share of the other draws that hold their yaw "
                                         "rate (no heading target), like the command grid's episodes: heading mode "
                                         "alone rarely asks for the grid's ±0.5 rad/s")
    cmd_lattice_fraction: float = Field(0.0, ge=0, le=1, description="share of the draws that are not straight "
                                        "ahead taken at a node of gait_prior.library_lattice (holding its yaw rate): "
                                        "the commands where the library's teacher plays a measured gait")
    heading_stiffness: float = Field(0.5, ge=0, description="yaw cmd = clip(k·wrap(heading*−heading), ±max)")
    resampling_s: float = Field(10.0, gt=0, description="command resampling period, s")
    # observation scales
    obs_lin_vel: float = 2.0
    obs_ang_vel: float = 0.25
    obs_commands: list[float] = Field(default_factory=lambda: [2.0, 2.0, 0.25])
    obs_dof_pos: float = 1.0
    obs_dof_vel: float = 0.05
    obs_clip: float = Field(100.0, gt=0)
    # rewards
    rewards: RewardsConfig = Field(default_factory=RewardsConfig)
    tracking_window_s: float = Field(
        0.0, ge=0, description="tracking terms compare the command with the velocity averaged (EMA) over this "
        "window, s (0 = instantaneous, the paper's)"
    )
    only_positive_rewards: bool = True
    gait_clock_hz: float = Field(
        0.0, ge=0, description="gait clock (Hz): adds sin/cos of its phase to the observation (0 = off, the paper's)"
    )
    gait_prior: GaitPriorConfig = Field(default_factory=GaitPriorConfig)
    # resets and physics
    reset_joint_noise: float = Field(0.1, ge=0, description="± rad")
    reset_joint_vel_noise: float = Field(0.1, ge=0, description="± rad/s")
    spawn_clearance: float = Field(0.02, ge=0, description="m between the lowest point and the ground at spawn")
    self_collision: bool = True
    maxhullvert: int = Field(64, ge=-1, description="vertices per collision hull (-1: MuJoCo's full hull)")
    integrator: Literal["implicitfast", "euler"] = "implicitfast"
    solver_iterations: int = Field(50, ge=1)
    ls_iterations: int = Field(20, ge=1)
    unstable_vel: float = Field(1e3, gt=0, description="|qvel| above this (or NaN) counts as unstable")
    nthreads: int = Field(1, ge=1, description="mujoco.rollout worker threads of the batched env")

    @model_validator(mode="after")
    def _prior_needs_clock(self) -> SimConfig:
        if self.gait_prior.enabled and self.gait_clock_hz <= 0:
            raise ValueError("sim.gait_prior.enabled needs sim.gait_clock_hz > 0 (the prior's frequency)")
        if self.gait_prior.enabled and self.gait_prior.library and self.gait_prior.use != "clone":
            raise ValueError("sim.gait_prior.library needs sim.gait_prior.use=clone (the network learns the library's "
                             "command map; a residual would observe blend weights that the library does not use)")
        return self


class EvaluationConfig(Section):
    """What the held-out evaluation of a trained robot measures (``t2r.rl.protocol``).

    The full protocol (the defaults, ``t2r train``) is the forward test, the command grid and the
    reachable grid for the policy and for each baseline. The outer loop's fitness needs only the
    forward test (return, energy, gait bounds) and the policy's reachable grid (velocity term
    against a robot that does not move), so ``evolution.evaluation`` drops the rest by default:
    the test then plays 61 episodes instead of ≈ 300.
    """

    command_grid: bool = Field(True, description="the 27-command grid over the training ranges in validation and "
                               "test (off: validation scores the forward test alone)")
    validation_grid: Literal["training_ranges", "reachable"] = Field(
        "training_ranges", description="the grid validation plays to choose the kept policy: the 27 commands over the "
        "training ranges, or the 45 of the reachable grid the test reports (t2r.rl.evaluate.reachable_grid; peer "
        "frog, library preset, seed 0: reachable 0.217 -> 0.180 m/s, lateral 1.89 -> 2.95 m)")
    baselines: list[Literal["zero_action", "random_action", "open_loop", "open_loop_search"]] = Field(
        default_factory=lambda: ["zero_action", "random_action", "open_loop", "open_loop_search"],
        description="baselines played on the test episodes (open_loop: the gait prior the network is cloned from, "
                    "steering and library included; open_loop_search: the searched patterns alone, by the dominant "
                    "blend, when steering or the library is on)")


class TerrainConfig(Section):
    """Terrain arena and curriculum (legged_gym lineage; see ``t2r.sim.terrain``).

    The arena is a grid of square tiles: rows are difficulty levels (d = level / levels), columns
    are terrain types allocated by ``proportions``. legged_gym uses 8 m tiles for ~1 m-long
    ANYmal/A1-class robots; our robots are ~0.4 m long and command ≤ ~0.5 m/s, so the default
    tile is 4 m (promotion at half a tile = 2 m, i.e. 0.1 m/s held over a 20 s episode, against
    legged_gym's 4 m at up to 1 m/s) and the horizontal feature sizes (platform, obstacle
    rectangles) are halved with it. Only slopes use the heightfield (stairs, obstacles and
    stones are boxes), so legged_gym's 0.1 m sample spacing is kept.
    Vertical sizes keep the paper's numbers unless ``height_scale`` < 1 (0.5 suits a robot whose
    base stands ~0.2 m high; a 0.23 m stair riser is taller than its legs).
    """

    kind: Literal["flat", "curriculum"] = "flat"
    levels: int = Field(10, ge=1, description="rows of the arena = difficulty levels")
    cols: int = Field(10, ge=1, description="columns of the arena; each column holds one terrain type")
    tile_size_m: float = Field(4.0, ge=1.0, le=20.0, description="side of a square tile (legged_gym: 8 m)")
    horizontal_scale_m: float = Field(
        0.1, gt=0, le=0.5, description="heightfield sample spacing (only slopes use the heightfield)"
    )
    vertical_scale_m: float = Field(0.005, ge=0, le=0.1, description="heightfield height quantum (0 = none)")
    border_m: float = Field(5.0, ge=0, description="flat margin around the tile grid")
    platform_size_m: float = Field(1.5, gt=0, description="side of the flat spawn platform at tile centres")
    proportions: dict[str, float] = Field(
        default_factory=lambda: {
            "smooth_slope": 0.1,
            "rough_slope": 0.1,
            "stairs_up": 0.3,
            "stairs_down": 0.2,
            "discrete_obstacles": 0.2,
            "stepping_stones": 0.1,
        },
        description="terrain type (generator registry key) -> column share",
    )
    height_scale: float = Field(1.0, gt=0, le=2.0, description="multiplies stair, obstacle and noise heights")
    slope_per_difficulty: float = Field(0.4, ge=0, description="pyramid slope (rise/run) = this x d")
    rough_noise_m: float = Field(0.05, ge=0, description="rough slope: uniform noise amplitude (+/-)")
    rough_noise_cell_m: float = Field(0.2, gt=0, description="rough slope: noise grid spacing (interpolated)")
    stair_depth_m: float = Field(0.31, gt=0, description="stair tread depth")
    stair_height_m: float = Field(0.05, ge=0, description="stair riser at d = 0")
    stair_height_per_difficulty_m: float = Field(0.18, ge=0, description="stair riser increase per unit d")
    obstacle_count: int = Field(20, ge=0, description="discrete obstacles: rectangles per tile")
    obstacle_size_m: tuple[float, float] = Field(
        (0.5, 1.0), description="obstacle side range (legged_gym: 1-2 m on 8 m tiles)"
    )
    obstacle_height_m: float = Field(0.05, ge=0, description="obstacle height at d = 0")
    obstacle_height_per_difficulty_m: float = Field(0.2, ge=0, description="obstacle height growth per unit d")
    stone_size_m: float = Field(1.5, gt=0, description="stepping stone side = this x (1.05 - d)")
    stone_gap_m: float = Field(0.1, ge=0, description="gap between stones (half of it at d = 0)")
    stone_pit_depth_m: float = Field(0.5, gt=0, description="depth of the pit between stepping stones")
    promote_fraction: float = Field(0.5, gt=0, description="promote when walked > this x tile size")
    demote_fraction: float = Field(0.5, ge=0, description="demote when walked < this x commanded distance")
    initial_max_level: int = Field(5, ge=0, description="initial levels are drawn from 0..this (capped)")
    eval_level: int = Field(3, ge=0, description="level at which a curriculum-trained policy is tested per terrain type")
    seed: int = 0


class PPOConfig(Section):
    """PPO inner loop (paper table; sized per budget preset)."""

    lr: float = Field(1e-3, gt=0)
    hidden: list[int] = Field(default_factory=lambda: [512, 256, 128])
    total_frames: int = Field(24_576_000, ge=1)
    steps_per_env: int = Field(24, ge=1)
    epochs: int = Field(5, ge=1)
    minibatches: int = Field(4, ge=1)
    gamma: float = Field(0.99, gt=0, le=1)
    lmbda: float = Field(0.95, ge=0, le=1)
    clip_epsilon: float = Field(0.2, gt=0)
    entropy_coeff: float = Field(0.001, ge=0)
    critic_coeff: float = Field(2.0, ge=0)
    kl_target: float = Field(0.008, gt=0)
    max_grad_norm: float = Field(1.0, gt=0)
    keep_best: str | None = Field(
        None, description="eval metric to maximise (e.g. grid_mean_return): evaluate at frame 0 too and keep the "
        "best-scoring evaluated policy as the result (early stopping on a validation set of commands)"
    )
    patience: int = Field(
        0, ge=0, description="with keep_best: stop once this many evaluations in a row found no better policy "
        "(early stopping; 0 = train to total_frames)"
    )
    critic_lr: float | None = Field(
        None, gt=0, description="fixed lr of the critic in its own optimizer group; None = the actor's (adaptive) "
        "lr, as rsl_rl"
    )
    critic_warmup_iters: int = Field(
        0, ge=0, description="first iterations train the critic only (actor frozen): keeps a gait prior intact "
        "while the value function learns what it is worth"
    )
    seed: int = 0
    minibatch_size: int = Field(
        0, ge=0, description="samples per minibatch; 0 = frames per batch / minibatches (paper: 4096 × 24 / 4)"
    )
    lr_schedule: Literal["adaptive", "fixed"] = Field(
        "adaptive", description="adaptive: lr ÷1.5 when KL > 2·kl_target, ×1.5 when KL < kl_target/2 (rsl_rl)"
    )
    kl_estimator: Literal["analytic", "sample"] = Field(
        "analytic",
        description="KL for the lr rule: exact Gaussian KL (one extra actor forward per minibatch) or the loss's sample mean",
    )
    lr_min: float = Field(1e-5, gt=0, description="lower bound of the adaptive lr")
    lr_max: float = Field(1e-2, gt=0, description="upper bound of the adaptive lr")
    activation: Literal["elu", "relu", "tanh"] = Field("elu", description="hidden activation of actor and critic")
    critic_hidden: list[int] | None = Field(None, description="critic MLP sizes; None = same as hidden")
    loss_critic_type: Literal["l2", "smooth_l1", "l1"] = "l2"
    value_clip: float = Field(0.2, ge=0, description="value-loss clipping around the old value (0 = off)")
    normalize_advantage: bool = True
    obs_norm: bool = Field(True, description="running mean/std observation normaliser (saved with the policy)")
    obs_clip: float = Field(10.0, gt=0, description="normalised observations are clipped to ± this")
    init_log_std: float = Field(0.0, description="initial log-std of the pre-tanh Gaussian (gSDE: its mean over "
                                "states of unit features)")
    exploration: Literal["white", "gsde"] = Field(
        "white", description="white: a state-independent std, noise drawn anew at every step; gsde: a "
        "state-dependent std whose noise is a function of the state held for each batch (t2r.rl.networks)")
    phase_harmonics: int = Field(
        0, ge=0, le=4, description="> 0: a gait + feedback actor — a network of the command outputs the Fourier "
        "coefficients of the gait clock up to this harmonic, plus a feedback network of the whole observation "
        "(needs sim.gait_clock_hz > 0); 0: one MLP"
    )
    gait_hidden: list[int] = Field(
        default_factory=lambda: [128, 128, 128, 128],
        description="hidden sizes of a gait + feedback actor's gait network (its feedback network uses hidden): the "
        "gait is a kinked function of 3 commands, which depth fits far better than width",
    )
    device: Literal["cpu", "cuda"] = "cpu"
    compile: bool = Field(False, description="torch.compile the collection policy")
    async_collection: bool = Field(
        False, description="collect the next batch in a second thread during the update (a policy lag of one "
        "update; see t2r.rl.collection)")
    threads: int = Field(0, ge=0, description="torch intra-op threads during training (0 = leave as is)")
    eval_every_frames: int = Field(0, ge=0, description="call eval_fn every this many frames (0 = at the end only)")
    checkpoint_every_frames: int = Field(0, ge=0, description="write a checkpoint every this many frames (0 = end)")
    log_every_iters: int = Field(1, ge=1, description="progress callback period in iterations")


class MultiFidelityConfig(Section):
    """Successive halving over each batch of new genomes (opt-in; see ``t2r.evolution.loop``).

    Every new genome is first evaluated at ``rungs[0]`` × the full budget; the best
    ``keep_fraction`` of them continue to the next rung (resuming from their checkpoint in the
    evaluation's work folder), and so on up to the full budget. A genome that stopped early keeps
    its short-budget fitness and ranks below every full-budget genome in selection.
    """

    enabled: bool = Field(False, description="successive halving of new genomes (off: every genome at the full budget)")
    rungs: list[float] = Field(
        default_factory=lambda: [0.25], description="short budgets as fractions of the full one, increasing, each in (0, 1)"
    )
    keep_fraction: float = Field(0.5, gt=0, le=1, description="share of a rung's genomes continued to the next rung")

    @model_validator(mode="after")
    def _increasing(self) -> MultiFidelityConfig:
        r = self.rungs
        if any(not 0 < f < 1 for f in r) or any(b <= a for a, b in zip(r, r[1:])):
            raise ValueError("evolution.multi_fidelity.rungs must increase strictly within (0, 1)")
        return self


class DmcConfig(Section):
    """`t2r train --dmc`: the batch of dm-control suite envs PPO collects from."""

    n_envs: int = Field(16, ge=1, description="copies of the task stepped as one batch (EnvPool, else a torchrl SerialEnv)")
    threads: int = Field(0, ge=0, description="EnvPool threads stepping the copies (0 = one per copy, capped at the cores)")
    frame_skip: int = Field(1, ge=1, description="action repeat (an agent frame is this many control steps; "
                                                 "1 = CleanRL's published dm_control runs)")


class EvolutionConfig(Section):
    """Evolutionary outer loop (paper §IV; DESIGN §4 "Evolution").

    Generation 0 evaluates ``initial_population`` genomes drawn from the banks' 30-variant designs;
    each later generation keeps the ``top_k`` best of population + children (μ + λ) after making
    ``children`` new genomes, ``mutation_fraction`` of them by mutation, the rest by crossover.
    ``population`` is the older name of ``top_k`` (an explicit ``top_k`` wins; both are kept equal).
    """

    generations: int = Field(20, ge=0, description="breeding generations after the initial one (paper: 20 and 50)")
    top_k: int = Field(100, ge=1, description="genomes kept each generation (paper 100)")
    population: int = Field(100, ge=1, description="older name of top_k (kept equal to it)")
    children: int = Field(100, ge=0, description="new genomes per generation (paper 100)")
    initial_population: int = Field(150, ge=1, description="genomes of generation 0 (paper 150, from the 30-variant banks)")
    initial_mix_fraction: float = Field(
        0.0, ge=0, le=1, description="share of generation 0 drawn as random part mixes instead of a design's variants "
        "(variants run out first: the rest are mixes anyway)"
    )
    mutation_fraction: float = Field(0.5, ge=0, le=1, description="share of children made by mutation (rest: crossover)")
    mutation: dict[str, float] = Field(
        default_factory=lambda: {"limb_length": 0.15, "limb_shape": 0.15, "body_shape": 0.25, "joint_axis": 0.40,
                                 "none": 0.05},
        description="mutation operator (t2r.evolution.operators.MUTATIONS key) -> probability (paper mix)",
    )
    length_delta: int = Field(1, ge=1, le=9, description="limb-length mutation: step change drawn from ±1..±this")
    length_levels: list[Literal["upper", "lower"]] = Field(
        default_factory=lambda: ["lower"], description="limb levels whose length step mutates (assembly lengthens the "
        "lower limbs only: an upper length step changes no robot)"
    )
    crossover_swap: float = Field(0.5, ge=0, le=1, description="crossover: chance to swap a gene from a second robot")
    crossover: dict[str, float] = Field(
        default_factory=lambda: {"joint": 0.5, "limb": 0.5},
        description="what a crossover swaps (t2r.evolution.operators.CROSSOVERS key) -> probability",
    )
    dedupe_retries: int = Field(
        5, ge=0, description="a child equal to an evaluated genome is drawn again up to this many times (0: keep it)"
    )
    seed: int = Field(0, description="seed of the outer loop's one numpy Generator")
    penalty_fitness: float = Field(-100.0, description="fitness of a failed robot or one whose gait is out of bounds")
    gait_bounds: dict[str, tuple[float | None, float | None]] = Field(
        default_factory=lambda: {"gait_hz": (None, 4.0), "speed_limit_frac": (None, 0.05)},
        description="evaluation metric -> [min, max] (None: unbounded) a playable gait stays within; "
        "missing metrics are not checked",
    )
    inner_frames: int | None = Field(
        None, ge=1, description="PPO frames per robot in evolution (None: ppo.total_frames)"
    )
    workers: int = Field(1, ge=1, description="evaluation processes (spawned; 1 = evaluate in this process)")
    multi_fidelity: MultiFidelityConfig = Field(default_factory=MultiFidelityConfig)
    inherit_weights: bool = Field(False, description="a child starts from its parent's policy (opt-in)")
    evaluation: EvaluationConfig = Field(
        default_factory=lambda: EvaluationConfig(command_grid=False, baselines=[]),
        description="what each robot's held-out evaluation plays (fitness needs the forward test and the "
        "policy's reachable grid only; the full protocol's extras multiply an evaluation's cost by ≈ 5)",
    )

    @model_validator(mode="after")
    def _sizes(self) -> EvolutionConfig:
        given = self.model_fields_set
        if "top_k" not in given and "population" in given:
            object.__setattr__(self, "top_k", self.population)
        elif self.population != self.top_k:
            object.__setattr__(self, "population", self.top_k)
        for name, probs in (("mutation", self.mutation), ("crossover", self.crossover)):
            if any(p < 0 for p in probs.values()) or sum(probs.values()) <= 0:
                raise ValueError(f"evolution.{name} probabilities must be >= 0 with a positive sum")
        for key, (lo, hi) in self.gait_bounds.items():
            if lo is not None and hi is not None and lo > hi:
                raise ValueError(f"evolution.gait_bounds.{key}: min {lo} > max {hi}")
        return self


class PreferenceConfig(Section):
    """Performance preference: fitness = w_return × episode return + w_velocity × velocity term
    + w_energy × energy term (paper: general 1/0/0, velocity 1/20/0, energy 1/0/10; the terms are
    per-episode normalised, see :class:`t2r.evolution.evaluation.Evaluation`)."""

    name: Literal["general", "velocity", "energy"] = "general"
    w_return: float = Field(1.0, description="weight of the mean test episode return")
    w_velocity: float = Field(0.0, description="weight of the normalised velocity-tracking term (paper velocity: 20)")
    w_energy: float = Field(0.0, description="weight of the normalised energy term, ≤ 0 (paper energy: 10)")


class TrackingConfig(Section):
    """MLflow tracking (see :mod:`t2r.tracking.mlflow_log`)."""

    enabled: bool = True
    tracking_uri: str | None = Field(
        None, description="sqlite:///PATH.db or http://HOST:PORT (None: sqlite:///<workdir>/mlflow.db)")
    experiment: str = "text2robot"
    robot_artifacts: bool = Field(True, description="log each robot's URDF folder (meshes) and training metrics")
    policies: Literal["none", "best", "all"] = Field("best", description="which robots' policy files to log")


class VizConfig(Section):
    """Pictures and videos (:mod:`t2r.viz`): the best robot's walking video that ``t2r run`` and
    ``t2r evolve`` write after an evolution (:func:`t2r.viz.video.best_video`)."""

    best_video: bool = Field(True, description="film the best robot's policy into OUT/video/best-<hash>.<format> "
                             "(skipped, with the reason in the summary, when it has no trained policy)")
    video_format: Literal["gif", "mp4"] = "gif"
    video_seconds: float = Field(4.0, gt=0, le=120, description="length of the best robot's video, s")
    video_fps: float = Field(12.5, gt=0, le=60, description="frames per second (rounded to whole control steps)")
    video_size: list[int] = Field(default_factory=lambda: [144, 192], min_length=2, max_length=2,
                                  description="height, width in pixels")
    video_command: list[float] = Field(default_factory=lambda: [0.3, 0.0, 0.0], min_length=3, max_length=3,
                                       description="held command vx, vy (m/s), yaw rate (rad/s): the forward test's")


class ExecutorConfig(Section):
    """Where a flow's tasks (the evaluations) run: see ``flows.runners.make_task_runner``.

    ``local``: a Prefect process pool on this machine (evaluations in processes, so timeouts
    can stop blocking C/torch code); ``dask`` / ``ray``: a temporary local cluster, or the one
    at ``address`` (``tcp://host:8786`` for Dask, ``ray://host:10001`` or ``auto`` for Ray).
    """

    kind: Literal["local", "dask", "ray"] = "local"
    address: str | None = Field(None, description="attach to this cluster (None: start a local one)")
    max_workers: int | None = Field(None, ge=1, description="processes / local-cluster workers (None: the cores)")
    cpus_per_task: float = Field(1.0, gt=0, description="CPUs one evaluation needs (Ray num_cpus, Dask CPU resource)")
    gpus_per_task: float = Field(0.0, ge=0, description="GPUs one evaluation needs (Ray num_gpus, Dask GPU resource)")

    @model_validator(mode="before")
    @classmethod
    def _legacy_runner(cls, data: Any) -> Any:
        """Accept the old ``runner: thread|process|ray|dask`` key (thread/process → local)."""
        if isinstance(data, dict) and "runner" in data:
            data = dict(data)
            runner = data.pop("runner")
            if runner not in ("thread", "process", "ray", "dask"):
                raise ValueError(f"executor.runner {runner!r}: use executor.kind local|dask|ray")
            data.setdefault("kind", "local" if runner in ("thread", "process") else runner)
        return data


class Config(Section):
    """The whole resolved configuration of one run."""

    preset: list[str] = Field(default_factory=list, description="presets applied, in order")
    text2mesh: Text2MeshConfig = Field(default_factory=Text2MeshConfig)
    geometry: GeometryConfig = Field(default_factory=GeometryConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    terrain: TerrainConfig = Field(default_factory=TerrainConfig)
    evaluation: EvaluationConfig = Field(default_factory=EvaluationConfig)
    ppo: PPOConfig = Field(default_factory=PPOConfig)
    dmc: DmcConfig = Field(default_factory=DmcConfig)
    evolution: EvolutionConfig = Field(default_factory=EvolutionConfig)
    preference: PreferenceConfig = Field(default_factory=PreferenceConfig)
    tracking: TrackingConfig = Field(default_factory=TrackingConfig)
    executor: ExecutorConfig = Field(default_factory=ExecutorConfig)
    fabrication: FabricationConfig = Field(default_factory=FabricationConfig)
    viz: VizConfig = Field(default_factory=VizConfig)


# --------------------------------------------------------------------------- loading
def config_dir() -> Path:
    """Folder holding the YAML presets (``$T2R_CONFIG_DIR`` or ``<repo>/configs``)."""
    env = os.environ.get("T2R_CONFIG_DIR")
    return Path(env) if env else Path(__file__).resolve().parent.parent / "configs"


def available_presets() -> dict[str, Path]:
    """Map preset name → YAML file, from every sub-folder of :func:`config_dir`."""
    found: dict[str, Path] = {}
    root = config_dir()
    if root.is_dir():
        for path in sorted(root.rglob("*.yaml")):
            found.setdefault(path.stem, path)
    return found


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: config file not found") from None
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" (line {line + 1})" if line is not None else ""
        raise InputError(f"{path}: not valid YAML{where}; fix the syntax") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise InputError(f"{path}: a config file must be a mapping of sections, got {type(data).__name__}")
    return data


def deep_merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """Recursively merge ``update`` into a copy of ``base`` (mappings merge, values replace)."""
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def parse_override(item: str) -> dict[str, Any]:
    """Turn ``"a.b.c=value"`` into ``{"a": {"b": {"c": value}}}``; the value is parsed as YAML."""
    if "=" not in item:
        raise InputError(f"--set {item!r}: expected KEY=VALUE, e.g. --set ppo.lr=1e-3")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise InputError(f"--set {item!r}: empty key path")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    if isinstance(value, str):  # YAML 1.1 reads "1e-3" as a string; numbers should be numbers
        try:
            value = float(value) if any(c in value for c in ".eE") else int(value)
        except ValueError:
            pass
    nested: dict[str, Any] = {}
    cursor = nested
    parts = key.split(".")
    for part in parts[:-1]:
        cursor = cursor.setdefault(part, {})
    cursor[parts[-1]] = value
    return nested


def _reward_numbers_as_weights(data: dict[str, Any]) -> dict[str, Any]:
    """``sim.rewards.<term>: W`` → ``{weight: W}`` in one config source (preset, file or ``--set``).

    So that a number merged over a term entry that sets parameters (``--set sim.rewards.tracking_lin_vel=2``
    over the quick preset's ``tracking_lin_vel: {sigma: 0.1}``) replaces only its weight.
    """
    sim = data.get("sim")
    rewards = sim.get("rewards") if isinstance(sim, dict) else None
    if isinstance(rewards, dict):
        for term, value in rewards.items():
            if _is_number(value):
                rewards[term] = {"weight": value}
    return data


def _format_validation_error(exc: ValidationError, source: str) -> str:
    first = exc.errors()[0]
    path = ".".join(str(p) for p in first["loc"]) or "<root>"
    if first["type"] == "extra_forbidden":
        msg = f"{source}: unknown config key '{path}'; see `t2r config --show-config` for valid keys"
    else:
        msg = f"{source}: bad value for '{path}': {first['msg']}"
    more = len(exc.errors()) - 1
    return msg + (f" (+{more} more)" if more else "")


def load_config(
    presets: list[str] | None = None,
    config_file: str | Path | None = None,
    overrides: list[str] | None = None,
) -> Config:
    """Resolve a :class:`Config` from presets, a YAML file and dotted overrides."""
    data: dict[str, Any] = {}
    known = available_presets()
    applied: list[str] = []
    for name in presets or []:
        path = known.get(name)
        if path is None:
            raise InputError(f"--preset {name!r}: unknown preset; available: {', '.join(sorted(known)) or 'none'}")
        section = _read_yaml(path)
        section.pop("preset", None)
        data = deep_merge(data, _reward_numbers_as_weights(section))
        applied.append(name)
    if config_file is not None:
        file_data = _read_yaml(Path(config_file))
        applied += [p for p in file_data.pop("preset", []) or [] if p not in applied]
        data = deep_merge(data, _reward_numbers_as_weights(file_data))
    for item in overrides or []:
        data = deep_merge(data, _reward_numbers_as_weights(parse_override(item)))
    data["preset"] = applied
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        source = str(config_file) if config_file else "config"
        raise InputError(_format_validation_error(exc, source)) from None


def config_to_flat(cfg: BaseModel, prefix: str = "") -> dict[str, Any]:
    """Flatten a config into ``{"a.b.c": value}`` (for MLflow params and `--show-config`)."""
    flat: dict[str, Any] = {}
    for key, value in cfg.model_dump(mode="json").items():
        _flatten(flat, f"{prefix}{key}", value)
    return flat


def _flatten(out: dict[str, Any], key: str, value: Any) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(out, f"{key}.{k}", v)
    else:
        out[key] = value

