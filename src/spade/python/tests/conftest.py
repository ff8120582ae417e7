"""Shared fixtures of the `spade` module's tests (run by CTest with /usr/bin/python3 -m pytest; PYTHONPATH names
the module's build folder, SPADE_SHARED_DIR the shared fixtures/data, SPADE_PY_REFERENCE the C++ reference
program)."""

import os
import pathlib

import numpy as np
import pytest

import spade

_HERE = pathlib.Path(__file__).resolve().parent
_state = {"shared_skips": 0}


def _shared_dir():
    d = os.environ.get("SPADE_SHARED_DIR") or str(_HERE.parents[4] / "shared")
    return pathlib.Path(d) if (pathlib.Path(d) / "fixtures").is_dir() else None


@pytest.fixture(scope="session")
def shared():
    """../shared (fixtures and FLSea frames): skips the test when absent, fails it under CI=true (as the C++
    SPADE_REQUIRE_SHARED)."""
    d = _shared_dir()
    if d is None:
        if os.environ.get("CI") == "true":
            pytest.fail("../shared (fixtures and FLSea frames) not found and CI=true: set SPADE_SHARED_DIR")
        pytest.skip("skipped: ../shared (fixtures and FLSea frames) not found; set SPADE_SHARED_DIR")
    return d


@pytest.fixture(scope="session")
def flsea_frame(shared):
    """(rgb HxWx3 uint8, points Nx3, frame, paths) of one FLSea frame with its 240x320 sparse CSV."""
    frame_id = "16233044541765633"
    rgb_path = shared / "data" / "flsea" / "rgb" / f"{frame_id}.tiff"
    csv_path = shared / "data" / "flsea" / "sparse_csv" / f"{frame_id}_features.csv"
    rgb = spade.read_image(rgb_path)
    points = spade.read_sparse(csv_path, frame=(240, 320))
    return {"rgb": rgb, "points": points, "frame": (240, 320), "rgb_path": rgb_path, "csv_path": csv_path,
            "gt_path": shared / "data" / "flsea" / "gt_depth" / f"{frame_id}_SeaErra_abs_depth.tif"}


def synthetic_frame(height=120, width=160, n=40, seed=0):
    """A textured image and n points on a tilted plane (metres), in the image's frame."""
    rng = np.random.default_rng(seed)
    r, c = np.mgrid[0:height, 0:width]
    rgb = np.stack([(r * 2) % 256, (c * 3) % 256, ((r + c) * 5) % 256], axis=-1).astype(np.uint8)
    rows = rng.uniform(0, height, n)
    cols = rng.uniform(0, width, n)
    depth = 1.5 + 2.0 * rows / height + 0.5 * cols / width
    return rgb, np.stack([rows, cols, depth], axis=1).astype(np.float32)


def pytest_runtest_logreport(report):
    if report.skipped and "../shared" in str(report.longrepr):
        _state["shared_skips"] += 1


def pytest_sessionfinish(session, exitstatus):
    # Every collected test skipped for a missing ../shared: exit 77, which CTest reports as Skipped.
    if _state["shared_skips"] and session.testsfailed == 0 and _state["shared_skips"] >= session.testscollected:
        session.exitstatus = 77
