"""spade.stereo_sparse on the Middlebury 2014 Motorcycle pair python3-skimage ships (stereo/middlebury.h)."""

import pathlib

import numpy as np
import pytest

import spade

DATA = pathlib.Path("/usr/lib/python3/dist-packages/skimage/data")
CALIB = dict(focal=994.978, baseline=0.193001, cx=311.193, cy=254.877, doffs=31.086)

pytestmark = pytest.mark.skipif(not spade.HAVE_OPENCV, reason="this build has no OpenCV (no stereo_sparse)")


@pytest.fixture(scope="module")
def pair():
    if not (DATA / "motorcycle_left.png").exists():
        pytest.skip("skipped: the Motorcycle pair of python3-skimage is not installed")
    return spade.read_image(DATA / "motorcycle_left.png"), spade.read_image(DATA / "motorcycle_right.png")


def test_motorcycle_gives_hundreds_of_metric_points(pair):
    left, right = pair
    points, info = spade.stereo_sparse(left, right, **CALIB)
    assert points.dtype == np.float32 and points.ndim == 2 and points.shape[1] == 3
    assert len(points) > 300, info["summary"]
    assert info["grid"] == len(points) and not info["too_few_matches"]
    assert info["keypoints_left"] >= info["ratio_test"] >= info["depth_range"]
    assert np.all((points[:, 0] >= 0) & (points[:, 0] < left.shape[0]))
    assert np.all((points[:, 1] >= 0) & (points[:, 1] < left.shape[1]))
    assert np.all((points[:, 2] >= 0.1) & (points[:, 2] <= 12.0))
    # Z = f*B / (d + doffs)
    z = CALIB["focal"] * CALIB["baseline"] / (info["disparity_px"].astype(np.float64) + CALIB["doffs"])
    np.testing.assert_allclose(points[:, 2], z, rtol=1e-5)
    # the ground truth (disparity .npz): most points within 10 %
    disp = np.load(DATA / "motorcycle_disp.npz")["arr_0"]
    gt = CALIB["focal"] * CALIB["baseline"] / (disp + CALIB["doffs"])
    g = gt[points[:, 0].astype(int), points[:, 1].astype(int)]
    ok = np.isfinite(g)
    ok &= g > 0
    assert np.median(np.abs(points[ok, 2] - g[ok]) / g[ok]) < 0.05


def test_options_map_onto_the_library(pair):
    left, right = pair
    orb, info = spade.stereo_sparse(left, right, detector="orb", subpixel=True, max_depth=5.0, **CALIB)
    assert info["subpixel_refined"] >= 0 and np.all(orb[:, 2] <= 5.0)
    grey, _ = spade.stereo_sparse(left[:, :, 0].copy(), right[:, :, 0].copy(), **CALIB)  # HxW grey works too
    assert len(grey) > 100
    # 741x500 is detected at full resolution by default; a 100 kpx limit puts SIFT on level 1 (370x250)
    _, full = spade.stereo_sparse(left, right, **CALIB)
    _, coarse = spade.stereo_sparse(left, right, sift_detection_max_pixels=100_000, **CALIB)
    assert full["detection_level"] == 0 and coarse["detection_level"] == 1, coarse["summary"]
    assert coarse["subpixel_refined"] == coarse["grid"] > 0
    with pytest.raises(TypeError, match="unexpected option 'ratio_typo'"):
        spade.stereo_sparse(left, right, ratio_typo=0.7, **CALIB)
    with pytest.raises(TypeError, match="subpixel expects a bool"):
        spade.stereo_sparse(left, right, subpixel=1, **CALIB)
    with pytest.raises(ValueError, match=r"max_features = 1099511627776 is out of range \(-2147483648\.\.2147483647\)"):
        spade.stereo_sparse(left, right, max_features=2**40, **CALIB)
    with pytest.raises(TypeError, match="detector expects a str"):
        spade.stereo_sparse(left, right, detector=3, **CALIB)
    with pytest.raises(ValueError, match="sift"):  # the library lists the detectors
        spade.stereo_sparse(left, right, detector="surf", **CALIB)
    with pytest.raises(TypeError, match="left: expected"):
        spade.stereo_sparse(left.astype(np.float32), right, **CALIB)
