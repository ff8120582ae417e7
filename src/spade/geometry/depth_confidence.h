// A per-pixel standard deviation σ (metres) for a dense depth map built from sparse metric samples: how far each
// pixel can be trusted, from the samples alone (LibTorch-free). Used by every method: the weight-free
// interpolants (nn, linear, guided, edge-aware) and the network paths (GA, GA + scale map, SPADE).
//
// Per sample s (ln depth y_s, prediction d̂ at its pixel):
//   loo_s = | y_s − mean_{n ∈ N(s)} y_n |     leave-one-out disagreement with its Delaunay neighbours N(s)
//                                             (how much depth varies at that sample's scale)
//   res_s = | ln d̂(s) − y_s |                  the prediction's own residual there (0 for interpolants; the
//                                             global-alignment residual for the network paths)
//   v_s   = sqrt(loo_s² + res_s²)
// Per pixel p: v(p) = Delaunay-linear interpolation of v_s (nearest sample outside the hull), δ(p) = distance to
// the nearest sample in units of the mean sample spacing a = sqrt(H·W / N), ρ = k · a / sqrt(H² + W²) (how sparse
// the support is, relative to the image), and
//   σ_ln(p) = g · sqrt(f² + (v(p)² + ρ²) · (δ₀ + δ(p))²)     (a relative, ln-depth standard deviation)
//   σ(p)    = d̂(p) · σ_ln(p)                                metres
// so σ grows linearly with the distance to the support (strictly), with the local disagreement of the samples,
// and with their sparsity (the leave-one-out term alone underestimates the error between far-apart samples).
// g is fixed per method, f, δ₀, k for all (calibrated once on the FLSea frames at 400, 50 and 10 points,
// docs/weight-free.md).
#pragma once

#include <string>
#include <vector>

#include "spade/geometry/interpolation.h"

namespace spade {

struct SupportConfidenceOptions {
  double gain = 0.41;             // g
  double floor_log = 0.01;        // f: the σ_ln at a sample with perfectly consistent neighbours
  double distance_offset = 0.3;   // δ₀: the reach at a sample (δ = 0)
  double density_weight = 2.0;    // k
  // A sample with no neighbour to compare with (a single sample) gets this loo (ln depth; 0.3 ≈ ±35 %).
  double isolated_loo_log = 0.3;
  void Check() const;
};

// The calibration of each built-in method (same formula, its own gain): "nn", "linear", "guided",
// "edge-aware", "ga", "ga-scalemap", "spade". Unknown names get the defaults.
SupportConfidenceOptions ConfidenceOptionsFor(const std::string& method);

// prediction_m: H·W metres (values ≤ 0 or non-finite: invalid, σ = 0 there). Returns σ, H·W metres (0 where the
// prediction is invalid; +inf everywhere when there is no sample: no support, σ unknown, which the estimator and
// the evaluation report as invalid σ).
std::vector<float> SupportConfidence(const std::vector<SparseSample>& samples, const SampleTriangulation& tri,
                                     const NearestSampleMap& nearest, const std::vector<float>& prediction_m,
                                     const SupportConfidenceOptions& options);
// The same from the H·W sample raster (metres, 0 = empty): triangulates it first (at most
// kMaxConfidenceSupportSamples of them, ThinSamples, so dense inputs stay fast).
constexpr int kMaxConfidenceSupportSamples = 3000;
std::vector<float> SupportConfidence(const std::vector<float>& sparse_m, int height, int width,
                                     const std::vector<float>& prediction_m, const SupportConfidenceOptions& options);

}  // namespace spade
