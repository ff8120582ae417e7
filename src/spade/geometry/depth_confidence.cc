#include "spade/geometry/depth_confidence.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "spade/util/check.h"

namespace spade {

void SupportConfidenceOptions::Check() const {
  SPADE_CHECK(std::isfinite(gain) && gain > 0, "confidence: gain must be > 0, got ", gain);
  SPADE_CHECK(std::isfinite(floor_log) && floor_log >= 0, "confidence: floor_log must be >= 0, got ", floor_log);
  SPADE_CHECK(std::isfinite(distance_offset) && distance_offset >= 0, "confidence: distance_offset must be >= 0, got ",
              distance_offset);
  SPADE_CHECK(std::isfinite(density_weight) && density_weight >= 0, "confidence: density_weight must be >= 0, got ",
              density_weight);
  SPADE_CHECK(std::isfinite(isolated_loo_log) && isolated_loo_log >= 0,
              "confidence: isolated_loo_log must be >= 0, got ", isolated_loo_log);
}

SupportConfidenceOptions ConfidenceOptionsFor(const std::string& method) {
  SupportConfidenceOptions o;
  // Gains: the ±1σ coverage of each weight-free method on the FLSea frames brought near 68 % (docs/weight-free.md).
  if (method == "nn") o.gain = 0.58;
  if (method == "guided") o.gain = 0.56;
  return o;
}

std::vector<float> SupportConfidence(const std::vector<SparseSample>& samples, const SampleTriangulation& tri,
                                     const NearestSampleMap& nearest, const std::vector<float>& prediction_m,
                                     const SupportConfidenceOptions& options) {
  options.Check();
  const int h = tri.height, w = tri.width;
  const size_t np = static_cast<size_t>(h) * w;
  SPADE_CHECK(prediction_m.size() == np && nearest.index.size() == np && tri.points.size() == samples.size(),
              "confidence: prediction, triangulation and nearest-sample map of different sizes");
  const size_t n = samples.size();
  // No sample: nothing supports any depth (a network's output is then not metric): σ unknown.
  if (n == 0) return std::vector<float>(np, std::numeric_limits<float>::infinity());
  std::vector<float> sigma(np, 0.0f);
  const auto valid = [](float d) { return std::isfinite(d) && d > 0; };

  std::vector<float> y(n);
  for (size_t i = 0; i < n; ++i) y[i] = std::log(samples[i].depth_m);
  std::vector<float> v(n);
  for (size_t i = 0; i < n; ++i) {
    double loo = options.isolated_loo_log;
    const std::vector<int>& nb = tri.neighbours[i];
    if (!nb.empty()) {
      double mean = 0;
      for (int j : nb) mean += y[j];
      loo = std::abs(y[i] - mean / nb.size());
    } else if (n >= 2) {  // no triangulation (fewer than 3 or collinear samples): the nearest other sample
      double best = std::numeric_limits<double>::infinity();
      for (size_t j = 0; j < n; ++j) {
        if (j == i) continue;
        const double dx = samples[j].x - samples[i].x, dy = samples[j].y - samples[i].y, d2 = dx * dx + dy * dy;
        if (d2 < best) {
          best = d2;
          loo = std::abs(y[i] - y[j]);
        }
      }
    }
    const float pred = prediction_m[static_cast<size_t>(samples[i].y) * w + samples[i].x];
    const double res = valid(pred) ? std::abs(std::log(pred) - y[i]) : 0.0;
    v[i] = static_cast<float>(std::sqrt(loo * loo + res * res));
  }
  const std::vector<float> v_map = InterpolateOnTriangulation(tri, nearest, v);
  const double spacing = std::sqrt(static_cast<double>(np) / static_cast<double>(n));
  const double f2 = options.floor_log * options.floor_log;
  const double density = options.density_weight * spacing / std::hypot(static_cast<double>(h), static_cast<double>(w));
  const double density2 = density * density;
  for (size_t p = 0; p < np; ++p) {
    if (!valid(prediction_m[p])) continue;
    const double delta = nearest.distance_px[p] / spacing;
    const double vp = v_map[p];
    const double reach = options.distance_offset + delta;
    const double s_ln = options.gain * std::sqrt(f2 + (vp * vp + density2) * reach * reach);
    sigma[p] = static_cast<float>(prediction_m[p] * s_ln);
  }
  return sigma;
}

std::vector<float> SupportConfidence(const std::vector<float>& sparse_m, int height, int width,
                                     const std::vector<float>& prediction_m, const SupportConfidenceOptions& options) {
  SPADE_CHECK(sparse_m.size() == static_cast<size_t>(height) * width, "confidence: sparse raster of ",
              sparse_m.size(), " pixels for ", height, "x", width);
  const std::vector<SparseSample> samples =
      ThinSamples(SamplesFromRaster(sparse_m.data(), height, width), height, width, kMaxConfidenceSupportSamples);
  return SupportConfidence(samples, TriangulateSamples(samples, height, width), NearestSamples(samples, height, width),
                           prediction_m, options);
}

}  // namespace spade
