"""The module returns exactly what the C++ API returns on the same inputs (bit for bit): the reference program
spade_py_reference (py_reference.cc) runs the same DepthEstimator calls with the C++ readers and writes depth and
sigma as .npy. Needs ../shared (an FLSea frame, the hashinit key table)."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import spade


def reference(tmp_path, *args):
    exe = os.environ.get("SPADE_PY_REFERENCE")
    if not exe or not pathlib.Path(exe).exists():
        pytest.skip("skipped: SPADE_PY_REFERENCE (the spade_py_reference program) not built")
    out = tmp_path / "ref"
    out.mkdir()
    subprocess.run([exe, *map(str, args), "--out-dir", str(out)], check=True, capture_output=True, text=True)
    return np.load(out / "depth.npy"), np.load(out / "sigma.npy")


def assert_bits_equal(got, want):
    assert got.dtype == want.dtype == np.float32 and got.shape == want.shape
    assert np.array_equal(got.view(np.uint32), want.view(np.uint32)), \
        f"max |diff| {np.nanmax(np.abs(got - want))}"


def test_weight_free_matches_the_cpp_api(tmp_path, flsea_frame):
    f = flsea_frame
    want_depth, want_sigma = reference(tmp_path, "--image", f["rgb_path"], "--sparse", f["csv_path"],
                                       "--sparse-frame", "240x320", "--weight-free")
    got = spade.DepthEstimator(weight_free=True).estimate(f["rgb"], f["points"], frame=f["frame"])
    assert got.depth.shape == f["rgb"].shape[:2]
    assert_bits_equal(got.depth, want_depth)
    assert_bits_equal(got.confidence, want_sigma)


def test_sparse_depth_map_matches_the_cpp_reader(tmp_path, flsea_frame):
    f = flsea_frame
    sparse = np.zeros((240, 320), np.float32)
    pts = f["points"]
    sparse[pts[:, 0].astype(int), pts[:, 1].astype(int)] = pts[:, 2]
    np.save(tmp_path / "sparse.npy", sparse)
    want_depth, want_sigma = reference(tmp_path, "--image", f["rgb_path"], "--sparse", tmp_path / "sparse.npy",
                                       "--weight-free")
    got = spade.DepthEstimator(weight_free=True).estimate(f["rgb"], sparse)
    assert_bits_equal(got.depth, want_depth)
    assert_bits_equal(got.confidence, want_sigma)


def test_hashinit_networks_match_the_cpp_api(tmp_path, shared, flsea_frame):
    f = flsea_frame
    table = shared / "fixtures" / "spade_keys.tsv"
    want_depth, want_sigma = reference(tmp_path, "--image", f["rgb_path"], "--sparse", f["csv_path"],
                                       "--sparse-frame", "240x320", "--hashinit", table, "--threads", "2")
    # The hashinit table fixes the network size to SPADE's 336x448 (its attention tables are sized for it).
    est = spade.DepthEstimator(hashinit_table=table, threads=2)
    assert est.stage2 == "spade" and est.has_refinement and "hashinit" in est.weights_summary
    got = est.estimate(f["rgb"], f["points"], frame=f["frame"])
    assert got.stage2 == "spade" and got.alignment.points_used > 100
    assert got.relative.shape == (336, 448) and got.network_inverse.shape == (336, 448)
    assert_bits_equal(got.depth, want_depth)
    assert_bits_equal(got.confidence, want_sigma)
    # and the metrics of the result against FLSea's ground truth are finite numbers
    m = spade.metrics(got.depth, spade.read_depth(f["gt_path"]))
    assert all(np.isfinite(v["mae"]) for v in m.values() if v is not None)
