// Scores of a per-pixel confidence estimate σ (a standard deviation of the depth, metres): sparsification curves,
// AUSE and coverage (issue 21). Tensor-free, accumulated in double precision.
//
// Pixels: those the depth metrics use in each range (metrics.h): ground truth valid and min_depth < g < r, the
// prediction p raised to min_depth when below it or NaN and set to r when +inf (the same rules, the same order),
// the error e = |p − g|. Of these, pixels whose σ is invalid (not finite, negative, or marked invalid / NaN after
// resizing) are counted in `invalid_sigma_pixels` and left out of every confidence metric below; the depth
// metrics still use them. Over the N remaining pixels:
//
//   Sparsification (Ilg et al. 2018, Poggi et al. 2020), raw metres, not normalised: for the fractions
//   f_k = k / num_fractions, k = 0 .. num_fractions − 1 (default 20: 0, 0.05, ..., 0.95), remove the
//   m_k = floor(k·N / num_fractions) pixels ranked least confident and score the K_k = N − m_k kept ones:
//     curve_mae[k]  = mean of e over the kept pixels    curve_rmse[k] = sqrt(mean of e² over the kept pixels)
//   with three rankings:
//     curve_*   by σ (largest σ removed first). Pixels of equal σ are interchangeable: where the cut falls inside
//               a group of equal σ, the group contributes the kept share of its sums (its expected contribution
//               under a random order within the group), so a constant σ gives a flat curve at the full MAE/RMSE;
//     oracle_*  by the true error e (largest removed first): the best any σ can do;
//     random_*  in a seeded random order (Fisher–Yates with std::mt19937(random_seed), j = ⌊u·(i+1)/2³²⌋ for
//               the 32-bit draw u: the same on every platform).
//   AUSE (area under the sparsification error), trapezoid rule over f ∈ [f_0, f_last] = [0, 0.95]:
//     ause_mae = Σ_{k=0}^{n−2} (f_{k+1} − f_k) · (d_k + d_{k+1}) / 2,   d_k = curve_mae[k] − oracle_mae[k]
//   and likewise ause_rmse (RMSE curves), ause_random_mae and ause_random_rmse (random_* − oracle_*: the AURG-style
//   baseline; a useful σ has ause < ause_random, AURG = ause_random − ause). Units: metres·fraction (shown as m).
//   Coverage: coverage_1sigma = fraction with e ≤ σ, coverage_2sigma = fraction with e ≤ 2σ (a Gaussian error
//   with the right σ: 0.683 and 0.954).
// A range with no scored pixel (none valid, or every σ invalid) is not evaluated for the frame.
// Aggregation over frames: per range, every value (each curve point-wise) averaged over the frames evaluated in
// that range; pixel counts summed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/eval/metrics.h"

namespace spade {

struct ConfidenceOptions {
  int num_fractions = 20;              // curve points f_k = k / num_fractions, k = 0 .. num_fractions − 1 (>= 2)
  std::uint32_t random_seed = 20211;   // seed of the random-order curve

  // Throws naming the bad field (num_fractions < 2).
  void Check() const;
  // f_0 .. f_{n−1}: 0, 0.05, ..., 0.95 by default.
  std::vector<double> Fractions() const;
};

// The confidence scores of one frame in one range (or their average over frames).
struct ConfidenceMetrics {
  long long num_pixels = 0;            // pixels scored (valid σ); summed over frames in an average
  long long invalid_sigma_pixels = 0;  // pixels of the depth metrics' selection left out for an invalid σ (summed)
  double coverage_1sigma = 0;          // fraction in [0, 1] with |p − g| ≤ σ
  double coverage_2sigma = 0;          // fraction in [0, 1] with |p − g| ≤ 2σ
  double ause_mae = 0;                 // m: area of curve_mae − oracle_mae over [0, f_last]
  double ause_rmse = 0;                // m: area of curve_rmse − oracle_rmse
  double ause_random_mae = 0;          // m: area of random_mae − oracle_mae
  double ause_random_rmse = 0;         // m: area of random_rmse − oracle_rmse
  std::vector<double> fractions;       // f_k (fraction of pixels removed)
  std::vector<double> curve_mae, oracle_mae, random_mae;     // m, one per fraction
  std::vector<double> curve_rmse, oracle_rmse, random_rmse;  // m, one per fraction
};

// The scores over already-selected pixels: absolute errors |p − g| (m, finite, >= 0) and σ (m), same length.
// Entries with an invalid σ (not finite or < 0) are counted in invalid_sigma_pixels and left out. Throws when the
// lengths differ, an error is invalid or no entry has a valid σ.
ConfidenceMetrics ComputeConfidenceMetrics(const std::vector<double>& abs_error_m, const std::vector<double>& sigma_m,
                                           const ConfidenceOptions& options = {});

struct RangeConfidence {
  double range_m = 0;         // the cap r
  bool evaluated = false;     // false when no pixel of the range had a valid σ (metrics.invalid_sigma_pixels
                              // still counts the pixels left out)
  ConfidenceMetrics metrics;  // meaningful when evaluated
};

// One frame's confidence scores, one entry per MetricsOptions::ranges_m in the same order; `ranges` empty when the
// method gave no σ for the frame.
struct FrameConfidence {
  std::string id;
  std::vector<RangeConfidence> ranges;
};

// The scores of one frame in every range. `prediction_m`: raw predicted depths as ComputeFrameMetrics' ImageF
// overload takes them (NaN / ±inf allowed), `sigma_m`: σ in metres (NaN, infinities and negative values are
// invalid), both single-channel and of gt.size (ScoredPrediction / SigmaAtSize bring them there). Ranks once per
// frame (stable radix sorts, O(N); the oracle by the error rounded to float32, so only errors within one float32
// step of each other may trade places), then O(N) per range. Throws on bad options or sizes.
FrameConfidence ComputeFrameConfidence(const DepthMap& gt, const ImageF& prediction_m, const ImageF& sigma_m,
                                       const MetricsOptions& metrics, const ConfidenceOptions& options = {},
                                       const std::string& id = "");

// A DepthMap prediction as the metrics score it (invalid pixels → NaN, except invalid +inf, kept: the range cap),
// resized to `target` (bilinear, align_corners = true; resize.h) when its size differs: what
// ComputeFrameMetrics(gt, DepthMap, ...) scores, so ComputeFrameMetrics(gt, ScoredPrediction(p, gt.size), ...)
// gives the same numbers.
ImageF ScoredPrediction(const DepthMap& prediction, ImageSize target);
// A σ map (metres) with its invalid pixels as NaN, resized to `target` the same way as the prediction. Throws when
// σ is empty.
ImageF SigmaAtSize(const DepthMap& sigma_m, ImageSize target);

// The data-set result for one range: each value averaged over the frames evaluated in it.
struct ConfidenceSummary {
  double range_m = 0;
  long long frames = 0;    // frames evaluated in this range (0: `mean` holds zeros and empty curves)
  ConfidenceMetrics mean;  // per-frame average (curves point-wise); pixel counts are totals over the frames
};

// Averages per range over the frames that have confidence (frames with empty `ranges` are skipped). Every other
// frame must have options.ranges_m.size() ranges in order; throws otherwise.
std::vector<ConfidenceSummary> AverageConfidenceOverFrames(const std::vector<FrameConfidence>& frames,
                                                           const MetricsOptions& metrics,
                                                           const ConfidenceOptions& options = {});

}  // namespace spade
