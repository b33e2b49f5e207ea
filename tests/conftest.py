"""Shared fixtures. Real inputs come from ../shared/testdata (absent in a user's clone: those
tests skip with a reason; in CI, where it must be present, its absence is an error)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

from t2r.paths import shared_testdata

SHARED_TESTDATA = shared_testdata()


@pytest.fixture(scope="session")
def testdata() -> Path:
    """Path of ../shared/testdata; skips (or fails in CI) when it is missing."""
    if not SHARED_TESTDATA.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"CI must provide the shared test data at {SHARED_TESTDATA}")
        pytest.skip(f"shared test data not found at {SHARED_TESTDATA} (only present in the team checkout/CI)")
    return SHARED_TESTDATA


@pytest.fixture(scope="session")
def meshy_stls(testdata: Path) -> list[Path]:
    """The two real Meshy meshes (bug, insect)."""
    return sorted((testdata / "meshy").glob("*.stl"))


@pytest.fixture(scope="session")
def peer_frog_urdf(testdata: Path) -> Path:
    """The peer robot from the official Text2Robot pipeline."""
    return testdata / "peer_urdf" / "example_frog" / "frog.urdf"


@pytest.fixture(scope="session")
def meshy_decimated(meshy_stls) -> list:
    """The Meshy meshes imported in metres and decimated to ~10 k faces (for speed)."""
    from t2r.config import ImportConfig
    from t2r.text2mesh.fileimport import load_mesh_file
    from t2r.util.meshops import simplify

    return [simplify(load_mesh_file(p, ImportConfig()), 10_000) for p in meshy_stls]


@pytest.fixture(scope="session")
def prefect_harness(tmp_path_factory):
    """One temporary Prefect API (SQLite) for every flow test of the session (it takes ~10 s to start).

    Task results (the cache) go to a session folder; yields the API URL and that folder, which a
    test running a flow in a subprocess passes on as PREFECT_API_URL and
    PREFECT_RESULTS_LOCAL_STORAGE_PATH.
    """
    from prefect.settings import PREFECT_API_URL, PREFECT_RESULTS_LOCAL_STORAGE_PATH, temporary_settings
    from prefect.testing.utilities import prefect_test_harness

    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    storage = tmp_path_factory.mktemp("prefect-results")
    with prefect_test_harness(server_startup_timeout=90):
        with temporary_settings({PREFECT_RESULTS_LOCAL_STORAGE_PATH: storage}):
            yield {"api_url": PREFECT_API_URL.value(), "storage": storage}
