#include "spade/geometry/alignment.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <utility>

#include "spade/geometry/random.h"
#include "spade/util/check.h"
#include "spade/util/statistics.h"

namespace spade {

namespace {

void CheckMapPair(const at::Tensor& relative, const at::Tensor& sparse_m) {
  SPADE_CHECK(relative.defined() && sparse_m.defined(), "global alignment: undefined input tensor");
  SPADE_CHECK(relative.dim() == 4 && relative.size(1) == 1, "global alignment: relative depth must be [B, 1, H, W], got ",
              relative.sizes());
  SPADE_CHECK(sparse_m.sizes() == relative.sizes(), "global alignment: sparse depth ", sparse_m.sizes(),
              " does not match relative depth ", relative.sizes());
  SPADE_CHECK(at::isFloatingType(relative.scalar_type()), "global alignment: relative depth must be floating point");
  SPADE_CHECK(at::isFloatingType(sparse_m.scalar_type()), "global alignment: sparse depth must be floating point");
}

// Float32 products and sums without FMA contraction, so the 2x2 solve rounds like the reference's tensors.
float Mul(float a, float b) {
  volatile float p = a * b;
  return p;
}
float Sub(float a, float b) {
  volatile float d = a - b;
  return d;
}
float Div(float a, float b) {
  volatile float q = a / b;
  return q;
}

struct Sample {
  double z, v;
};

// Weighted least squares of s·z + t to v (double). Returns false when the weighted system is singular.
bool WeightedAffine(const std::vector<Sample>& pts, const std::vector<double>& w, double* s, double* t) {
  double s00 = 0, s01 = 0, s11 = 0, r0 = 0, r1 = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    s00 += w[i] * pts[i].z * pts[i].z;
    s01 += w[i] * pts[i].z;
    s11 += w[i];
    r0 += w[i] * pts[i].z * pts[i].v;
    r1 += w[i] * pts[i].v;
  }
  const double det = s00 * s11 - s01 * s01;
  if (!(det > 1e-12 * s00 * s11)) return false;
  *s = (s11 * r0 - s01 * r1) / det;
  *t = (s00 * r1 - s01 * r0) / det;
  return std::isfinite(*s) && std::isfinite(*t);
}

// RANSAC on (s, t) with 2-point samples (s > 0 only), then Tukey IRLS. Returns false if no positive-scale
// model was found.
bool RobustAffine(const std::vector<Sample>& pts, const RobustAlignmentOptions& o, double* s_out, double* t_out,
                  long long* outliers) {
  const size_t n = pts.size();
  if (n < 2) return false;
  SplitMix64 rng(o.seed ^ 0x5A17ADEull);
  double best_s = 0, best_t = 0;
  long long best_count = -1;
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const size_t i = rng.Below(n);
    size_t j = rng.Below(n - 1);
    if (j >= i) ++j;
    const double dz = pts[j].z - pts[i].z;
    if (dz == 0) continue;
    const double s = (pts[j].v - pts[i].v) / dz;
    const double t = pts[i].v - s * pts[i].z;
    if (!(s > 0) || !std::isfinite(t)) continue;
    long long count = 0;
    for (const auto& p : pts) count += std::abs(s * p.z + t - p.v) <= o.ransac_inlier_relative * p.v;
    if (count > best_count) {
      best_count = count;
      best_s = s;
      best_t = t;
    }
  }
  if (best_count < 2) return false;
  // Least squares on the RANSAC inliers, then IRLS with Tukey's biweight.
  std::vector<double> w(n);
  for (size_t i = 0; i < n; ++i) {
    w[i] = std::abs(best_s * pts[i].z + best_t - pts[i].v) <= o.ransac_inlier_relative * pts[i].v ? 1.0 : 0.0;
  }
  double s = best_s, t = best_t;
  WeightedAffine(pts, w, &s, &t);
  std::vector<double> res(n);
  for (int it = 0; it < o.irls_iterations; ++it) {
    for (size_t i = 0; i < n; ++i) res[i] = std::abs(s * pts[i].z + t - pts[i].v);
    // Robust scale from the inliers of the current weights (MAD of all points would count the outliers).
    std::vector<double> in;
    for (size_t i = 0; i < n; ++i) {
      if (w[i] > 0) in.push_back(res[i]);
    }
    if (in.size() < 2) break;
    const double sigma = std::max(1.4826 * Median(std::move(in)), o.min_residual_scale);
    const double c = o.tukey_c * sigma;
    for (size_t i = 0; i < n; ++i) {
      const double u = res[i] / c;
      w[i] = u < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
    }
    double s_new, t_new;
    if (!WeightedAffine(pts, w, &s_new, &t_new)) break;
    const bool converged = std::abs(s_new - s) <= 1e-10 * std::abs(s) && std::abs(t_new - t) <= 1e-10 * (std::abs(t) + 1e-6);
    s = s_new;
    t = t_new;
    if (converged) break;
  }
  if (!(s > 0)) return false;
  long long out = 0;
  for (size_t i = 0; i < n; ++i) out += w[i] == 0.0;
  *s_out = s;
  *t_out = t;
  *outliers = out;
  return true;
}

std::string Fmt(double x) {
  std::ostringstream s;
  s.precision(7);
  s << x;
  return s.str();
}

void ScaleOnly(AlignmentResult* r, float a00, float b0, float eps, const std::string& why) {
  if (!(a00 > 0)) {
    r->mode = AlignmentMode::kDegenerate;
    r->scale = 1.0;
    r->shift = 0.0;
    r->reason = why + "; every valid point has relative depth 0: degenerate, scale 1, shift 0";
    return;
  }
  r->mode = AlignmentMode::kScaleOnly;
  r->scale = Div(b0, a00 + eps);
  r->shift = 0.0;
  r->reason = why + ": scale only, s = b0/a00 = " + Fmt(r->scale);
}

}  // namespace

at::Tensor ValidSparseMask(const at::Tensor& sparse_m, const GlobalAlignmentOptions& options) {
  const at::Tensor d = sparse_m.to(at::kFloat);
  return at::logical_and(at::gt(d, options.min_depth_m), at::lt(d, options.max_depth_m));
}

std::vector<AlignmentResult> FitGlobalAlignment(const at::Tensor& relative, const at::Tensor& sparse_m,
                                                const GlobalAlignmentOptions& options) {
  options.Check();
  CheckMapPair(relative, sparse_m);
  const at::Tensor z = relative.to(at::kFloat);
  const at::Tensor d = sparse_m.to(z.device(), at::kFloat);
  SPADE_CHECK(at::isfinite(z).all().item<bool>(), "global alignment: relative depth contains NaN or infinity");
  const int64_t batch = z.size(0);

  const at::Tensor valid = ValidSparseMask(d, options);
  const at::Tensor mask = valid.to(at::kFloat);
  const at::Tensor v = at::where(valid, d.reciprocal(), at::zeros_like(d));
  const std::vector<int64_t> dims = {1, 2, 3};
  // Same float32 reductions as the reference (LeastSquaresEstimatorTorch).
  const at::Tensor sums = at::stack({(mask * z * z).sum(dims), (mask * z).sum(dims), mask.sum(dims),
                                     (mask * z * v).sum(dims), (mask * v).sum(dims)})
                              .cpu();
  const at::Tensor nonzero = at::ne(d, 0);
  const at::Tensor counts =
      at::stack({valid.sum(dims), at::logical_and(nonzero, at::logical_not(valid)).sum(dims),
                 at::logical_and(valid, at::le(z, 0)).sum(dims)})
          .to(at::kLong)
          .cpu();
  const auto S = sums.accessor<float, 2>();
  const auto C = counts.accessor<int64_t, 2>();
  const float eps = static_cast<float>(options.det_epsilon);

  std::vector<AlignmentResult> results(batch);
  for (int64_t b = 0; b < batch; ++b) {
    AlignmentResult& r = results[b];
    const float a00 = S[0][b], a01 = S[1][b], a11 = S[2][b], b0 = S[3][b], b1 = S[4][b];
    r.a00 = a00;
    r.a01 = a01;
    r.a11 = a11;
    r.b0 = b0;
    r.b1 = b1;
    r.points_used = C[0][b];
    r.rejected_range = C[1][b];
    r.rejected_zero_relative = C[2][b];
    const float det = Sub(Mul(a00, a11), Mul(a01, a01));
    r.det = det;
    const long long n = r.points_used;
    if (n == 0) {
      r.mode = AlignmentMode::kDegenerate;
      r.scale = 1.0;
      r.shift = 0.0;
      r.reason = "no valid sparse point (" + Fmt(options.min_depth_m) + " < d < " + Fmt(options.max_depth_m) +
                 " m): degenerate, scale 1, shift 0";
      continue;
    }
    if (n < options.min_points) {
      ScaleOnly(&r, a00, b0, eps,
                std::to_string(n) + " valid points < min_points " + std::to_string(options.min_points));
      continue;
    }
    if (!(static_cast<double>(det) > options.min_det_relative * static_cast<double>(a00) * a11)) {
      ScaleOnly(&r, a00, b0, eps,
                n == 1 ? std::string("one valid point")
                       : std::to_string(n) + " valid points at one relative depth (det " + Fmt(det) + ")");
      continue;
    }
    const float den = det + eps;
    const float s_full = Div(Sub(Mul(a11, b0), Mul(a01, b1)), den);
    const float t_full = Div(Sub(Mul(a00, b1), Mul(a01, b0)), den);
    r.scale_full = s_full;
    r.shift_full = t_full;
    if (options.robust.enabled && n >= 2) {
      const at::Tensor zv = at::stack({z.masked_select(valid), v.masked_select(valid)}).to(at::kDouble).cpu();
      const auto A = zv.accessor<double, 2>();
      std::vector<Sample> pts(n);
      for (long long i = 0; i < n; ++i) pts[i] = {A[0][i], A[1][i]};
      double s, t;
      long long outliers = 0;
      if (RobustAffine(pts, options.robust, &s, &t, &outliers)) {
        r.mode = AlignmentMode::kAffine;
        r.scale = s;
        r.shift = t;
        r.robust_outliers = outliers;
        r.reason = "robust affine fit (RANSAC + Tukey IRLS), " + std::to_string(outliers) + " of " +
                   std::to_string(n) + " points rejected";
        continue;
      }
      r.reason = "robust fit found no positive scale; ";
    }
    if (s_full < 0) {
      ScaleOnly(&r, a00, b0, eps, r.reason + "full solve gave scale " + Fmt(s_full) + " < 0");
      continue;
    }
    r.mode = AlignmentMode::kAffine;
    r.scale = s_full;
    r.shift = t_full;
    r.reason += "affine least squares on " + std::to_string(n) + " points";
  }
  return results;
}

at::Tensor ApplyAlignment(const at::Tensor& relative, const std::vector<AlignmentResult>& fits,
                          const GlobalAlignmentOptions& options) {
  SPADE_CHECK(relative.dim() == 4 && relative.size(1) == 1, "alignment: relative depth must be [B, 1, H, W], got ",
              relative.sizes());
  SPADE_CHECK(static_cast<int64_t>(fits.size()) == relative.size(0), "alignment: ", fits.size(),
              " fits for a batch of ", relative.size(0));
  const at::Tensor z = relative.to(at::kFloat);
  std::vector<float> s(fits.size()), t(fits.size());
  for (size_t i = 0; i < fits.size(); ++i) {
    s[i] = static_cast<float>(fits[i].scale);
    t[i] = static_cast<float>(fits[i].shift);
  }
  const int64_t b = static_cast<int64_t>(fits.size());
  const at::Tensor st = at::from_blob(s.data(), {b, 1, 1, 1}, at::kFloat).to(z.device());
  const at::Tensor tt = at::from_blob(t.data(), {b, 1, 1, 1}, at::kFloat).to(z.device());
  return at::clamp(z * st + tt, options.clamp_min_inv, options.clamp_max_inv);
}

at::Tensor GlobalAlign(const at::Tensor& relative, const at::Tensor& sparse_m, const GlobalAlignmentOptions& options,
                       std::vector<AlignmentResult>* results) {
  std::vector<AlignmentResult> fits = FitGlobalAlignment(relative, sparse_m, options);
  at::Tensor out = ApplyAlignment(relative, fits, options);
  if (results != nullptr) *results = std::move(fits);
  return out;
}

AlignmentResult FitLaserScale(const at::Tensor& relative, const LaserSpots& spots, double fx, double cx,
                              const LaserAlignmentOptions& options) {
  options.Check();
  SPADE_CHECK(fx > 0 && std::isfinite(fx), "laser alignment: fx must be > 0, got ", fx);
  SPADE_CHECK(std::isfinite(cx), "laser alignment: cx is not finite");
  SPADE_CHECK(relative.defined() && relative.dim() >= 2, "laser alignment: relative depth must be [H, W] or [1, 1, H, W]");
  SPADE_CHECK(relative.numel() == relative.size(-2) * relative.size(-1),
              "laser alignment: one frame expected, got ", relative.sizes());
  const at::Tensor z = relative.reshape({relative.size(-2), relative.size(-1)}).to(at::kFloat).cpu();
  const int64_t h = z.size(0), w = z.size(1);
  auto read = [&](double u, double v) {
    SPADE_CHECK(std::isfinite(u) && std::isfinite(v), "laser alignment: non-finite spot coordinate");
    const int64_t r = static_cast<int64_t>(v), c = static_cast<int64_t>(u);
    SPADE_CHECK(r >= 0 && r < h && c >= 0 && c < w, "laser alignment: spot (u ", u, ", v ", v,
                ") is outside the ", h, "x", w, " relative map");
    return static_cast<double>(z[r][c].item<float>());
  };
  double u1 = spots.u1, v1 = spots.v1, u2 = spots.u2, v2 = spots.v2;
  if (u1 > u2) {
    std::swap(u1, u2);
    std::swap(v1, v2);
  }
  const double z1 = read(u1, v1), z2 = read(u2, v2);
  AlignmentResult r;
  r.points_used = 2;
  if (!(z1 > 0) || !(z2 > 0)) {
    r.mode = AlignmentMode::kDegenerate;
    r.reason = "laser spot with relative depth <= 0: degenerate, scale 1, shift 0";
    return r;
  }
  const double c1 = (u1 - 0.5) - cx, c2 = (u2 - 0.5) - cx;
  const double s = (c2 / (fx * z2) - c1 / (fx * z1)) / options.baseline_m;
  if (!(s > 0) || !std::isfinite(s)) {
    r.mode = AlignmentMode::kDegenerate;
    r.reason = "laser scale " + Fmt(s) + " is not positive: degenerate, scale 1, shift 0";
    return r;
  }
  r.mode = AlignmentMode::kLaser;
  r.scale = s;
  r.shift = 0.0;
  const double d1 = 1.0 / (s * z1), d2 = 1.0 / (s * z2);
  r.reason = "laser scale from spots at " + Fmt(d1) + " m and " + Fmt(d2) + " m";
  if (std::max(d1, d2) > options.max_depth_m) {
    r.reason += " (beyond the laser's " + Fmt(options.max_depth_m) + " m range: unreliable)";
  }
  return r;
}

at::Tensor LaserAlign(const at::Tensor& relative, const std::vector<LaserSpots>& spots, double fx, double cx,
                      const LaserAlignmentOptions& laser_options, const GlobalAlignmentOptions& clamp_options,
                      std::vector<AlignmentResult>* results) {
  clamp_options.Check();
  SPADE_CHECK(relative.dim() == 4 && relative.size(1) == 1, "laser alignment: relative depth must be [B, 1, H, W], got ",
              relative.sizes());
  SPADE_CHECK(static_cast<int64_t>(spots.size()) == relative.size(0), "laser alignment: ", spots.size(),
              " spot pairs for a batch of ", relative.size(0));
  std::vector<AlignmentResult> fits;
  for (int64_t b = 0; b < relative.size(0); ++b) {
    fits.push_back(FitLaserScale(relative[b], spots[b], fx, cx, laser_options));
  }
  at::Tensor out = ApplyAlignment(relative, fits, clamp_options);
  if (results != nullptr) *results = std::move(fits);
  return out;
}

}  // namespace spade
