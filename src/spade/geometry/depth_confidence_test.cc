#include "spade/geometry/depth_confidence.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "spade/util/check.h"

namespace spade {
namespace {

TEST(DepthConfidence, ShapeUnitsAndMonotoneInDistanceToSupport) {
  const int h = 30, w = 50;
  std::vector<float> sparse(static_cast<size_t>(h) * w, 0.0f);
  sparse[10 * w + 5] = 2.0f;   // two samples disagreeing in depth: v > 0 everywhere
  sparse[10 * w + 15] = 3.0f;
  std::vector<float> pred(sparse.size(), 2.5f);
  pred[0] = 0.0f;  // an invalid prediction pixel
  const SupportConfidenceOptions o;
  const std::vector<float> sigma = SupportConfidence(sparse, h, w, pred, o);
  ASSERT_EQ(sigma.size(), sparse.size());
  EXPECT_EQ(sigma[0], 0.0f);
  for (size_t i = 1; i < sigma.size(); ++i) EXPECT_GT(sigma[i], 0.0f);
  // Along row 10 to the right of the second sample, σ grows strictly with the distance.
  for (int x = 16; x < w; ++x) EXPECT_GT(sigma[10 * w + x], sigma[10 * w + x - 1]) << x;
  // Metres: the same scene in other units (every depth doubled) doubles σ (a relative, ln-depth model).
  std::vector<float> pred2 = pred, sparse2 = sparse;
  for (float& p : pred2) p *= 2.0f;
  for (float& p : sparse2) p *= 2.0f;
  const std::vector<float> sigma2 = SupportConfidence(sparse2, h, w, pred2, o);
  for (size_t i = 0; i < sigma.size(); ++i) EXPECT_NEAR(sigma2[i], 2.0f * sigma[i], 1e-5f * (1 + sigma[i]));
  // The hand-computed value at distance 5 from the second sample (pixel (20, 10)): loo = |ln 3 − ln 2| at both
  // samples, residual |ln 2.5 − ln 3| / |ln 2.5 − ln 2| there; outside the hull (fewer than 3 samples) v is
  // the nearest sample's.
  const double loo = std::log(3.0 / 2.0), res = std::log(3.0 / 2.5);
  const double v = std::sqrt(loo * loo + res * res);
  const double spacing = std::sqrt(double(h) * w / 2.0);
  const double rho = o.density_weight * spacing / std::hypot(double(h), double(w));
  const double reach = o.distance_offset + 5.0 / spacing;
  const double expected = 2.5 * o.gain * std::sqrt(o.floor_log * o.floor_log + (v * v + rho * rho) * reach * reach);
  EXPECT_NEAR(sigma[10 * w + 20], expected, 1e-5);
}

TEST(DepthConfidence, NoSamplesAndBadOptions) {
  const std::vector<float> none = SupportConfidence(std::vector<float>(20, 0.0f), 4, 5, std::vector<float>(20, 1.0f), {});
  for (float s : none) EXPECT_EQ(s, std::numeric_limits<float>::infinity());  // unknown, never "certain"
  SupportConfidenceOptions bad;
  bad.gain = -1;
  EXPECT_THROW(bad.Check(), Error);
  EXPECT_THROW(SupportConfidence(std::vector<float>(20, 0.0f), 4, 4, std::vector<float>(20, 1.0f), {}), Error);
  EXPECT_EQ(ConfidenceOptionsFor("unknown").gain, SupportConfidenceOptions().gain);
}

}  // namespace
}  // namespace spade
