#include "spade/geometry/edge_aware_completion.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "spade/util/check.h"

namespace spade {

void EdgeAwareCompletionOptions::Check() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  SPADE_CHECK(positive(colour_sigma), "edge-aware completion: colour_sigma must be > 0, got ", colour_sigma);
  SPADE_CHECK(positive(smoothness), "edge-aware completion: smoothness must be > 0, got ", smoothness);
  SPADE_CHECK(positive(data_weight), "edge-aware completion: data_weight must be > 0, got ", data_weight);
  SPADE_CHECK(std::isfinite(prior_weight) && prior_weight >= 0, "edge-aware completion: prior_weight must be >= 0, got ",
              prior_weight);
  SPADE_CHECK(positive(prior_spread_log), "edge-aware completion: prior_spread_log must be > 0, got ",
              prior_spread_log);
  SPADE_CHECK(positive(min_edge_weight), "edge-aware completion: min_edge_weight must be > 0, got ", min_edge_weight);
  SPADE_CHECK(max_support_samples >= 3, "edge-aware completion: max_support_samples must be >= 3, got ",
              max_support_samples);
  SPADE_CHECK(iterations >= 0 && iterations <= 100000, "edge-aware completion: iterations must be in [0, 100000], got ",
              iterations);
}

EdgeAwareCompletion CompleteDepthEdgeAware(const std::vector<float>& sparse_m, const ImageF& guide,
                                           const EdgeAwareCompletionOptions& options) {
  options.Check();
  const int h = guide.size.height, w = guide.size.width;
  const size_t np = static_cast<size_t>(h) * w;
  SPADE_CHECK(h > 0 && w > 0 && guide.channels >= 1, "edge-aware completion: empty guide image");
  SPADE_CHECK(sparse_m.size() == np, "edge-aware completion: sparse raster of ", sparse_m.size(),
              " pixels for a guide of ", guide.size.ToString());
  for (float v : guide.data) SPADE_CHECK(std::isfinite(v), "edge-aware completion: guide contains NaN or infinity");

  EdgeAwareCompletion out;
  const std::vector<SparseSample> all_samples = SamplesFromRaster(sparse_m.data(), h, w);
  out.samples = ThinSamples(all_samples, h, w, options.max_support_samples);
  out.depth_m.assign(np, 0.0f);
  out.linear_m.assign(np, 0.0f);
  out.nearest = NearestSamples(out.samples, h, w);
  out.triangulation = TriangulateSamples(out.samples, h, w);
  if (out.samples.empty()) return out;

  std::vector<float> log_samples(out.samples.size());
  for (size_t i = 0; i < out.samples.size(); ++i) log_samples[i] = std::log(out.samples[i].depth_m);
  // Linear interpolation of depth itself (not of ln depth): exact for planar depth fields.
  std::vector<float> depths(out.samples.size());
  for (size_t i = 0; i < out.samples.size(); ++i) depths[i] = out.samples[i].depth_m;
  out.linear_m = InterpolateOnTriangulation(out.triangulation, out.nearest, depths);
  const std::vector<float> spread = TriangleSpread(out.triangulation, log_samples);

  // Diagonal terms (data + prior) and right-hand side.
  std::vector<float> diag(np, 0.0f), rhs(np, 0.0f), x(np);
  for (size_t i = 0; i < np; ++i) {
    x[i] = std::log(std::max(out.linear_m[i], 1e-6f));
    const double s = spread[i] / options.prior_spread_log;
    const float kappa = std::isfinite(spread[i]) ? static_cast<float>(options.prior_weight * std::exp(-s * s)) : 0.0f;
    diag[i] = kappa;
    rhs[i] = kappa * x[i];
  }
  for (const SparseSample& s : all_samples) {
    const size_t i = static_cast<size_t>(s.y) * w + s.x;
    diag[i] += static_cast<float>(options.data_weight);
    rhs[i] += static_cast<float>(options.data_weight * std::log(s.depth_m));
  }
  const std::vector<float> data_prior = diag;  // c_p + κ_p; diag gains the edge weights (the preconditioner)
  // Edge weights (λ folded in): horizontal (p, p+1) and vertical (p, p+w).
  const int c = guide.channels;
  const double inv_two_sigma2 = 1.0 / (2.0 * options.colour_sigma * options.colour_sigma);
  std::vector<float> wh(np, 0.0f), wv(np, 0.0f);
  const auto weight = [&](size_t p, size_t q) {
    double d2 = 0;
    for (int k = 0; k < c; ++k) {
      const double d = guide.data[p * c + k] - guide.data[q * c + k];
      d2 += d * d;
    }
    return static_cast<float>(options.smoothness * (std::exp(-d2 * inv_two_sigma2) + options.min_edge_weight));
  };
  for (int y = 0; y < h; ++y) {
    for (int xx = 0; xx < w; ++xx) {
      const size_t p = static_cast<size_t>(y) * w + xx;
      if (xx + 1 < w) {
        wh[p] = weight(p, p + 1);
        diag[p] += wh[p];
        diag[p + 1] += wh[p];
      }
      if (y + 1 < h) {
        wv[p] = weight(p, p + w);
        diag[p] += wv[p];
        diag[p + w] += wv[p];
      }
    }
  }
  // A·v in difference form, (c_p + κ_p)·v_p + Σ_q w_pq (v_p − v_q): exact zero smoothness term on a constant field.
  const auto apply = [&](const std::vector<float>& v, std::vector<float>& av) {
    for (int y = 0; y < h; ++y) {
      const size_t row = static_cast<size_t>(y) * w;
      for (int xx = 0; xx < w; ++xx) {
        const size_t p = row + xx;
        const float vp = v[p];
        float s = data_prior[p] * vp;
        if (xx + 1 < w) s += wh[p] * (vp - v[p + 1]);
        if (xx > 0) s += wh[p - 1] * (vp - v[p - 1]);
        if (y + 1 < h) s += wv[p] * (vp - v[p + w]);
        if (y > 0) s += wv[p - w] * (vp - v[p - w]);
        av[p] = s;
      }
    }
  };
  // Jacobi-preconditioned conjugate gradients from x = ln L.
  std::vector<float> r(np), z(np), d(np), ad(np);
  apply(x, ad);
  double rz = 0, rhs_norm = 0;  // rhs_norm: Σ rhs²/diag, the problem's scale in the preconditioned norm
  for (size_t i = 0; i < np; ++i) {
    rhs_norm += static_cast<double>(rhs[i]) * rhs[i] / diag[i];
    r[i] = rhs[i] - ad[i];
    z[i] = r[i] / diag[i];
    d[i] = z[i];
    rz += static_cast<double>(r[i]) * z[i];
  }
  // Float32 vectors: a residual at rounding level (ε² relative) is converged; stepping on it would amplify noise.
  const double converged = 1e-14 * rhs_norm;
  for (int it = 0; it < options.iterations && rz > converged; ++it) {
    apply(d, ad);
    double dad = 0;
    for (size_t i = 0; i < np; ++i) dad += static_cast<double>(d[i]) * ad[i];
    if (!(dad > 0)) break;
    const float alpha = static_cast<float>(rz / dad);
    double rz_next = 0;
    for (size_t i = 0; i < np; ++i) {
      x[i] += alpha * d[i];
      r[i] -= alpha * ad[i];
      z[i] = r[i] / diag[i];
      rz_next += static_cast<double>(r[i]) * z[i];
    }
    const float beta = static_cast<float>(rz_next / rz);
    rz = rz_next;
    for (size_t i = 0; i < np; ++i) d[i] = z[i] + beta * d[i];
  }
  for (size_t i = 0; i < np; ++i) out.depth_m[i] = std::exp(x[i]);
  return out;
}

ImageF GuideImage(const ImageU8& rgb, ImageSize size) {
  SPADE_CHECK(!rgb.Empty() && !size.Empty(), "GuideImage: empty image or size");
  const int h0 = rgb.size.height, w0 = rgb.size.width, c = rgb.channels;
  ImageF out(size, c);
  const double sy = size.height > 1 ? double(h0 - 1) / (size.height - 1) : 0.0;
  const double sx = size.width > 1 ? double(w0 - 1) / (size.width - 1) : 0.0;
  for (int r = 0; r < size.height; ++r) {
    const double fy = r * sy;
    const int y0 = std::min(static_cast<int>(fy), h0 - 1), y1 = std::min(y0 + 1, h0 - 1);
    const double ty = fy - y0;
    for (int col = 0; col < size.width; ++col) {
      const double fx = col * sx;
      const int x0 = std::min(static_cast<int>(fx), w0 - 1), x1 = std::min(x0 + 1, w0 - 1);
      const double tx = fx - x0;
      for (int k = 0; k < c; ++k) {
        const double top = rgb.at(y0, x0, k) * (1 - tx) + rgb.at(y0, x1, k) * tx;
        const double bottom = rgb.at(y1, x0, k) * (1 - tx) + rgb.at(y1, x1, k) * tx;
        out.at(r, col, k) = static_cast<float>((top * (1 - ty) + bottom * ty) / 255.0);
      }
    }
  }
  return out;
}

}  // namespace spade
