"""Collision geometry: CoACD convex decomposition per link with a bounded hull count and a
bounded vertex count per hull; falls back to the link's convex hull if CoACD fails."""

from __future__ import annotations

import logging

import numpy as np
import trimesh

from t2r.config import GeometryConfig
from t2r.util.meshops import simplify

log = logging.getLogger(__name__)


def _bound_vertices(hull: trimesh.Trimesh, max_vertices: int) -> trimesh.Trimesh:
    """Convex hull with at most ``max_vertices`` vertices (farthest-point subsample if needed)."""
    hull = hull.convex_hull
    if len(hull.vertices) <= max_vertices:
        return hull
    pts = np.asarray(hull.vertices)
    chosen = [int(np.argmax(np.linalg.norm(pts - pts.mean(0), axis=1)))]
    dist = np.linalg.norm(pts - pts[chosen[0]], axis=1)
    while len(chosen) < max_vertices:
        i = int(np.argmax(dist))
        chosen.append(i)
        dist = np.minimum(dist, np.linalg.norm(pts - pts[i], axis=1))
    return trimesh.convex.convex_hull(pts[chosen])


def convex_decomposition(mesh: trimesh.Trimesh, cfg: GeometryConfig) -> list[trimesh.Trimesh]:
    """Convex pieces of ``mesh`` (≤ ``cfg.coacd_max_hulls``, each ≤ ``cfg.coacd_max_vertices``).
    A nearly convex link (volume ≥ (1 − threshold/2) × its hull's) is its own hull, without CoACD."""
    import coacd

    hull = mesh.convex_hull
    if hull.volume > 0 and mesh.volume / hull.volume >= 1.0 - 0.5 * cfg.coacd_threshold:
        return [_bound_vertices(hull, cfg.coacd_max_vertices)]  # nearly convex already
    coacd.set_log_level("error")
    src = simplify(mesh, cfg.coacd_max_input_faces)
    try:
        parts = coacd.run_coacd(
            coacd.Mesh(np.asarray(src.vertices, dtype=np.float64), np.asarray(src.faces, dtype=np.int32)),
            threshold=cfg.coacd_threshold,
            max_convex_hull=cfg.coacd_max_hulls,
            preprocess_mode=cfg.coacd_preprocess,
            resolution=cfg.coacd_resolution,
            mcts_iterations=60,
            mcts_nodes=10,
            mcts_max_depth=2,
            max_ch_vertex=cfg.coacd_max_vertices,
            decimate=True,
            seed=cfg.seed,
        )
        hulls = [trimesh.Trimesh(np.asarray(v), np.asarray(f)) for v, f in parts]
        hulls = [h for h in hulls if len(h.vertices) >= 4]
    except Exception as exc:  # noqa: BLE001 - CoACD raises bare RuntimeErrors; fall back
        log.warning("CoACD failed (%s); using the convex hull", exc)
        hulls = []
    if not hulls:
        hulls = [mesh.convex_hull]
    hulls = sorted(hulls, key=lambda h: -h.convex_hull.volume)[: cfg.coacd_max_hulls]
    return [_bound_vertices(h, cfg.coacd_max_vertices) for h in hulls]
