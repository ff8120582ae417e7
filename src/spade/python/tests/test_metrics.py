"""spade.metrics: the SPEC §7 protocol (eval/metrics.h ComputeFrameMetrics) from NumPy arrays."""

import numpy as np
import pytest

import spade

KEYS = {"mae", "rmse", "abs_rel", "sq_rel", "rmse_log", "log10", "silog", "imae", "irmse", "iabs_rel", "delta1",
        "delta2", "delta3", "mdae", "p90", "num_pixels"}


def ground_truth():
    rng = np.random.default_rng(0)
    gt = rng.uniform(0.3, 12.0, (48, 64)).astype(np.float32)
    gt[:4] = 0  # no ground truth
    gt[5, 5] = np.nan
    return gt


def test_prediction_equal_to_ground_truth_has_no_error():
    gt = ground_truth()
    m = spade.metrics(gt.copy(), gt)
    assert list(m) == [10.0, 5.0, 2.0]
    for r, errors in m.items():
        assert set(errors) == KEYS
        assert errors["mae"] == 0 and errors["rmse"] == 0 and errors["abs_rel"] == 0 and errors["silog"] == 0
        assert errors["delta1"] == 1
        valid = np.isfinite(gt) & (gt > 0.01) & (gt < r)
        assert errors["num_pixels"] == valid.sum()
    assert m[10] is m[10.0]  # int keys work: 10 == 10.0


def test_values_match_numpy():
    gt = ground_truth()
    rng = np.random.default_rng(1)
    pred = (np.nan_to_num(gt, nan=1.0) * rng.uniform(0.8, 1.2, gt.shape)).astype(np.float32) + 0.05
    m = spade.metrics(pred, gt, ranges=(10, 3), min_depth=0.01)
    for r in (10.0, 3.0):
        valid = np.isfinite(gt) & (gt > 0.01) & (gt < r)
        g = gt[valid].astype(np.float64)
        p = pred[valid].astype(np.float64)
        assert m[r]["mae"] == pytest.approx(np.mean(np.abs(p - g)), rel=1e-9)
        assert m[r]["rmse"] == pytest.approx(np.sqrt(np.mean((p - g) ** 2)), rel=1e-9)
        assert m[r]["abs_rel"] == pytest.approx(np.mean(np.abs(p - g) / g), rel=1e-9)
        assert m[r]["delta1"] == pytest.approx(np.mean(np.maximum(g / p, p / g) < 1.25), rel=1e-9)
        assert m[r]["mdae"] == pytest.approx(np.median(np.abs(p - g)), rel=1e-9)
        assert m[r]["p90"] == pytest.approx(np.percentile(np.abs(p - g), 90), rel=1e-9)


def test_a_range_without_pixels_is_none_and_sizes_may_differ():
    gt = np.full((20, 30), 8.0, np.float32)
    m = spade.metrics(np.full((10, 15), 8.0, np.float32), gt, ranges=(10, 5))  # pred resized to gt's size
    assert m[10.0]["mae"] == pytest.approx(0, abs=1e-6) and m[10.0]["num_pixels"] == 600
    assert m[5.0] is None


def test_arguments_are_checked():
    gt = ground_truth()
    with pytest.raises(TypeError, match="pred: expected a C-contiguous HxW float32 array"):
        spade.metrics(gt.astype(np.float64), gt)
    with pytest.raises(ValueError, match="gt: expected"):
        spade.metrics(gt, gt[None])
    with pytest.raises(ValueError, match="ranges"):  # the library's option check
        spade.metrics(gt, gt, ranges=())
