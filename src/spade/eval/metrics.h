// Depth-estimation error metrics, exactly as the SPADE evaluation computes them (SPEC §7, the authors'
// `evaluation_on_ranges` / `compute_errors`), tensor-free, accumulated in double precision.
//
// Per frame and per range cap r (metres):
//   1. the prediction is resized to the ground-truth size (bilinear, align_corners = true; resize.h);
//   2. prediction values p < min_depth → min_depth, p = +inf → r, NaN → min_depth (no upper clip);
//   3. valid pixels: ground truth valid and min_depth < g < r;
//   4. over the N valid pixels (g = ground truth, p = prediction, metres):
//        MAE      = mean |p − g|                      RMSE     = sqrt(mean (p − g)²)
//        AbsRel   = mean |p − g|/g                    SqRel    = mean (p − g)²/g
//        RMSE_log = sqrt(mean (ln g − ln p)²)         log10    = mean |log10 g − log10 p|
//        SILog    = sqrt(mean (ln p − ln g + α)²),  α = mean (ln g − ln p)   (std of the log ratio; no ×100)
//        iMAE     = mean |1/g − 1/p|  (1/m)           iRMSE    = sqrt(mean (1/g − 1/p)²)  (1/m)
//        iAbsRel  = mean |1/g − 1/p|·g
//        δk       = fraction with max(g/p, p/g) < 1.25^k, k = 1, 2, 3
//        MdAE     = median |p − g| (mean of the two middle values when N is even)
//        P90      = 90th percentile of |p − g|, NumPy's linear rule: position 0.9·(N − 1) in the sorted
//                   errors, interpolated between its two neighbours.
//   (the logarithms' arguments are clamped at 1e-8, as in the reference; they are ≥ min_depth anyway.)
// A range with no valid pixel is not evaluated for that frame (the reference skips it).
// Aggregation over a data set: per range, each metric averaged over the frames evaluated in that range.
#pragma once

#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"

namespace spade {

struct MetricsOptions {
  std::vector<double> ranges_m = {10.0, 5.0, 2.0};  // range caps r (m): valid ground truth is < r
  double min_depth_m = 0.01;                        // valid ground truth is > this (m); smaller or NaN
                                                    // predictions are raised to it

  // Throws naming the bad field (ranges empty, non-finite or not > min_depth_m; min_depth_m not > 0).
  void Check() const;
};

// The errors of one frame (or their average over frames) in one range.
struct DepthErrors {
  long long num_pixels = 0;  // valid pixels used (summed over frames in an average)
  double mae = 0;            // m
  double rmse = 0;           // m
  double abs_rel = 0;        // unitless
  double sq_rel = 0;         // m
  double rmse_log = 0;       // ln units
  double log10 = 0;          // log10 units
  double silog = 0;          // ln units
  double imae = 0;           // 1/m
  double irmse = 0;          // 1/m
  double iabs_rel = 0;       // unitless
  double delta1 = 0;         // fraction in [0, 1], threshold 1.25
  double delta2 = 0;         // threshold 1.25²
  double delta3 = 0;         // threshold 1.25³
  double mdae = 0;           // m
  double p90 = 0;            // m
};

// One metric's name, unit and field, for writing tables generically.
struct MetricInfo {
  const char* key;          // JSON / CSV key: "mae", "abs_rel", ...
  const char* label;        // table heading: "MAE", "AbsRel", "δ<1.25", ...
  const char* unit;         // "m", "1/m", "" (unitless)
  double DepthErrors::*field;
  bool higher_is_better;    // true for the δ accuracies
};
// All metrics in a fixed order (MAE, RMSE, AbsRel, SqRel, RMSE_log, log10, SILog, iMAE, iRMSE, iAbsRel,
// δ1, δ2, δ3, MdAE, P90).
const std::vector<MetricInfo>& AllMetrics();
// The metric with this key; throws listing the keys when unknown.
const MetricInfo& FindMetric(const std::string& key);

// The metrics over already-selected pixel pairs (ground truth g > 0, prediction p > 0, same length).
// Throws when the lengths differ or the set is empty.
DepthErrors ComputeDepthErrors(const std::vector<double>& gt_m, const std::vector<double>& pred_m);

struct RangeErrors {
  double range_m = 0;      // the cap r
  bool evaluated = false;  // false when no pixel was valid in this range
  DepthErrors errors;      // meaningful when evaluated
};

struct FrameMetrics {
  std::string id;                  // frame id
  std::vector<RangeErrors> ranges;  // one per MetricsOptions::ranges_m, same order
};

// The metrics of one frame. `prediction_m` is a single-channel map of raw predicted depths in metres (NaN and
// infinities allowed, handled as above) of any size; it is resized to gt.size when the sizes differ.
// Ground-truth pixels count only where gt.valid is set. Throws on a bad option, an empty or multi-channel
// prediction or an empty ground truth.
FrameMetrics ComputeFrameMetrics(const DepthMap& gt, const ImageF& prediction_m, const MetricsOptions& options,
                                 const std::string& id = "");
// The same for a DepthMap prediction: its invalid pixels count as NaN (so they become min_depth_m, and a
// resize spreads them to their bilinear neighbours, as NaN would in the reference), except invalid pixels that
// hold +inf in depth_m (a prediction "beyond range", see DepthMap), which count as +inf (→ the cap r).
FrameMetrics ComputeFrameMetrics(const DepthMap& gt, const DepthMap& prediction, const MetricsOptions& options,
                                 const std::string& id = "");

// The data-set result for one range: each metric averaged over the frames evaluated in it.
struct RangeSummary {
  double range_m = 0;
  long long frames = 0;  // frames evaluated in this range (0: `mean` is all zeros)
  DepthErrors mean;      // per-frame average; num_pixels is the total over those frames
};

// Averages frame metrics per range ("per frame, then averaged over frames"). Every frame must have
// options.ranges_m.size() ranges in the same order; throws otherwise.
std::vector<RangeSummary> AverageOverFrames(const std::vector<FrameMetrics>& frames, const MetricsOptions& options);

}  // namespace spade
