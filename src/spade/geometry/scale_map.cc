#include "spade/geometry/scale_map.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "spade/geometry/alignment.h"
#include "spade/util/check.h"

namespace spade {

void ScaleMapOptions::Check() const {
  SPADE_CHECK(window_radius >= 0, "window_radius must be >= 0, got ", window_radius);
  SPADE_CHECK(sigma_spatial_px > 0, "sigma_spatial_px must be > 0, got ", sigma_spatial_px);
  SPADE_CHECK(sigma_range_inv > 0, "sigma_range_inv must be > 0, got ", sigma_range_inv);
  SPADE_CHECK(weight_epsilon >= 0, "weight_epsilon must be >= 0, got ", weight_epsilon);
}

namespace {

void CheckMap(const at::Tensor& t, const char* what) {
  SPADE_CHECK(t.defined() && t.dim() == 4 && t.size(1) == 1, "scale map: ", what, " must be [B, 1, H, W], got ",
              t.defined() ? t.sizes() : at::IntArrayRef{});
}

void CheckFilterInputs(const ScaleMap& m, const at::Tensor& guide, const ScaleMapOptions& o) {
  o.Check();
  CheckMap(m.epsilon, "epsilon");
  CheckMap(guide, "guide");
  SPADE_CHECK(m.valid.defined() && m.valid.sizes() == m.epsilon.sizes(), "scale map: validity mask shape ",
              m.valid.defined() ? m.valid.sizes() : at::IntArrayRef{}, " differs from epsilon ", m.epsilon.sizes());
  SPADE_CHECK(guide.sizes() == m.epsilon.sizes(), "scale map: guide ", guide.sizes(), " differs from epsilon ",
              m.epsilon.sizes());
  SPADE_CHECK(o.window_radius < guide.size(2) && o.window_radius < guide.size(3), "scale map: window radius ",
              o.window_radius, " needs an image larger than ", guide.size(2), "x", guide.size(3),
              " (reflect padding)");
}

at::Tensor Validity(const ScaleMap& m, const ScaleMapOptions& o) {
  at::Tensor valid = m.valid.to(m.epsilon.device(), at::kBool);
  if (o.treat_one_as_empty) valid = at::logical_and(valid, at::ne(m.epsilon, 1.0));
  return valid;
}

// exp(−(dx² + dy²) / (2σs²)) of every window offset, row-major from (−R, −R), in float32 as the filter uses it.
std::vector<float> SpatialWeights(const ScaleMapOptions& o) {
  std::vector<float> weights;
  const int64_t r = o.window_radius;
  for (int64_t dy = -r; dy <= r; ++dy) {
    for (int64_t dx = -r; dx <= r; ++dx) {
      weights.push_back(static_cast<float>(
          std::exp(-static_cast<double>(dx * dx + dy * dy) / (2.0 * o.sigma_spatial_px * o.sigma_spatial_px))));
    }
  }
  return weights;
}

// The device-generic form: (2R+1)² shifted tensor operations over whole maps.
at::Tensor FilterByShiftedMaps(const at::Tensor& eps, const at::Tensor& g, const at::Tensor& valid,
                               const ScaleMapOptions& o) {
  const int64_t r = o.window_radius, h = eps.size(2), w = eps.size(3);
  const at::Tensor eps_pad = at::constant_pad_nd(eps, {r, r, r, r}, 1.0);
  const at::Tensor valid_pad = at::constant_pad_nd(valid.to(at::kFloat), {r, r, r, r}, 0.0);
  const at::Tensor g_pad = at::reflection_pad2d(g, {r, r, r, r});
  const float two_sr2 = static_cast<float>(2.0 * o.sigma_range_inv * o.sigma_range_inv);
  const std::vector<float> spatial = SpatialWeights(o);
  at::Tensor num = at::zeros_like(eps);
  at::Tensor den = at::zeros_like(eps);
  size_t k = 0;
  for (int64_t dy = -r; dy <= r; ++dy) {
    for (int64_t dx = -r; dx <= r; ++dx, ++k) {
      auto shifted = [&](const at::Tensor& t) { return t.narrow(2, r + dy, h).narrow(3, r + dx, w); };
      const at::Tensor diff = shifted(g_pad) - g;
      const at::Tensor weight = at::exp(-(diff * diff) / two_sr2) * spatial[k] * shifted(valid_pad);
      num += weight * shifted(eps_pad);
      den += weight;
    }
  }
  const at::Tensor filtered = num / (den + o.weight_epsilon);
  return at::where(at::lt(den, o.weight_epsilon), at::ones_like(filtered), filtered);
}

// The CPU form for sparse maps: per pixel over the window's valid neighbours only, rows in parallel; a window
// without measurements costs a sliding count and no exp, where the shifted-map form evaluates every term of every
// window. The same float32 terms, summed in the same (dy, dx) order (a skipped neighbour adds an exact 0 there);
// exp may differ from ATen's vectorised one in the last bit. Its cost grows with the measurements, the shifted
// maps' does not. 336x448, random measurements: on one thread 200 of them 7.8 → 0.5-0.8 ms, equal near 5 % of the
// pixels (7.6 ms), 50 % 7.6 → 25-30 ms; on 2 threads 200 → 0.4 ms, 5 % 2.8 against 7.6 ms. The bound
// (kMaxNeighbourFormFraction) is set for one thread, so that the neighbour form never loses.
at::Tensor FilterByValidNeighbours(const at::Tensor& eps_in, const at::Tensor& g_in, const at::Tensor& valid_in,
                                   const ScaleMapOptions& o) {
  const at::Tensor eps = eps_in.contiguous(), g = g_in.contiguous(), valid = valid_in.contiguous();
  const int64_t r = o.window_radius, batch = eps.size(0), h = eps.size(2), w = eps.size(3);
  const float two_sr2 = static_cast<float>(2.0 * o.sigma_range_inv * o.sigma_range_inv);
  const float weight_epsilon = static_cast<float>(o.weight_epsilon);
  const std::vector<float> spatial = SpatialWeights(o);
  at::Tensor out = at::empty_like(eps);
  const float* E = eps.data_ptr<float>();
  const float* G = g.data_ptr<float>();
  const bool* V = valid.data_ptr<bool>();
  float* O = out.data_ptr<float>();
  at::parallel_for(0, batch * h, 16, [&](int64_t begin, int64_t end) {
    // Measurements per column within the window's rows, then per window by a sliding sum along the row: a
    // pixel whose window holds none is 1 without looking at its neighbours.
    std::vector<int> column_count(static_cast<size_t>(w));
    for (int64_t row = begin; row < end; ++row) {
      const int64_t b = row / h, y = row % h, base = b * h * w;
      const int64_t y0 = std::max<int64_t>(0, y - r), y1 = std::min(h - 1, y + r);
      std::fill(column_count.begin(), column_count.end(), 0);
      for (int64_t qy = y0; qy <= y1; ++qy) {
        const bool* v = V + base + qy * w;
        for (int64_t x = 0; x < w; ++x) column_count[static_cast<size_t>(x)] += v[x];
      }
      int window_count = 0;
      for (int64_t x = 0; x < std::min(r, w); ++x) window_count += column_count[static_cast<size_t>(x)];
      for (int64_t x = 0; x < w; ++x) {
        if (x + r < w) window_count += column_count[static_cast<size_t>(x + r)];
        if (x - r - 1 >= 0) window_count -= column_count[static_cast<size_t>(x - r - 1)];
        float* filtered = O + base + y * w + x;
        if (window_count == 0) {
          *filtered = 1.0f;
          continue;
        }
        const float gp = G[base + y * w + x];
        float num = 0.0f, den = 0.0f;
        for (int64_t qy = y0; qy <= y1; ++qy) {
          const int64_t k0 = (qy - y + r) * (2 * r + 1) + r;
          for (int64_t dx = std::max(-r, -x); dx <= std::min(r, w - 1 - x); ++dx) {
            const int64_t q = base + qy * w + x + dx;
            if (!V[q]) continue;
            const float diff = G[q] - gp;
            const float weight = std::exp(-(diff * diff) / two_sr2) * spatial[static_cast<size_t>(k0 + dx)];
            num += weight * E[q];
            den += weight;
          }
        }
        *filtered = den < weight_epsilon ? 1.0f : num / (den + weight_epsilon);
      }
    }
  });
  return out;
}

// Above this fraction of valid pixels the CPU filter uses the shifted-map form (see FilterByValidNeighbours).
constexpr double kMaxNeighbourFormFraction = 0.05;

}  // namespace

ScaleMap SparseScaleMap(const at::Tensor& aligned_inv, const at::Tensor& sparse_m, const at::Tensor& relative,
                        const GlobalAlignmentOptions& range) {
  CheckMap(aligned_inv, "aligned inverse depth");
  SPADE_CHECK(sparse_m.sizes() == aligned_inv.sizes() && relative.sizes() == aligned_inv.sizes(),
              "scale map: shapes differ: aligned ", aligned_inv.sizes(), ", sparse ", sparse_m.sizes(), ", relative ",
              relative.sizes());
  const at::Tensor ga = aligned_inv.to(at::kFloat);
  const at::Tensor d = sparse_m.to(ga.device(), at::kFloat);
  const at::Tensor z = relative.to(ga.device(), at::kFloat);
  ScaleMap out;
  out.valid = at::logical_and(at::logical_and(ValidSparseMask(d, range), at::gt(z, 0)), at::gt(ga, 0));
  // v / z~ with v = 1/d, two float32 roundings like the reference.
  const at::Tensor eps = d.reciprocal() / ga;
  out.epsilon = at::where(out.valid, eps, at::ones_like(ga));
  return out;
}

at::Tensor JointBilateralFilter(const ScaleMap& scale_map, const at::Tensor& guide_inv, const ScaleMapOptions& o) {
  CheckFilterInputs(scale_map, guide_inv, o);
  const at::Tensor eps = scale_map.epsilon.to(at::kFloat);
  const at::Tensor g = guide_inv.to(eps.device(), at::kFloat);
  const at::Tensor valid = Validity(scale_map, o);
  const bool sparse = eps.device().is_cpu() && valid.sum().item<double>() <=
                                                   kMaxNeighbourFormFraction * static_cast<double>(valid.numel());
  return sparse ? FilterByValidNeighbours(eps, g, valid, o) : FilterByShiftedMaps(eps, g, valid, o);
}

at::Tensor JointBilateralFilterReference(const ScaleMap& scale_map, const at::Tensor& guide_inv,
                                         const ScaleMapOptions& o) {
  CheckFilterInputs(scale_map, guide_inv, o);
  const at::Tensor eps = scale_map.epsilon.to(at::kDouble).cpu().contiguous();
  const at::Tensor g = guide_inv.to(at::kDouble).cpu().contiguous();
  const at::Tensor valid = Validity(scale_map, o).cpu().contiguous();
  const int64_t batch = eps.size(0), h = eps.size(2), w = eps.size(3), r = o.window_radius;
  at::Tensor out = at::empty({batch, 1, h, w}, at::kDouble);
  const double* E = eps.data_ptr<double>();
  const double* G = g.data_ptr<double>();
  const bool* V = valid.data_ptr<bool>();
  double* O = out.data_ptr<double>();
  for (int64_t b = 0; b < batch; ++b) {
    const int64_t base = b * h * w;
    for (int64_t y = 0; y < h; ++y) {
      for (int64_t x = 0; x < w; ++x) {
        const double gp = G[base + y * w + x];
        double num = 0, den = 0;
        for (int64_t dy = -r; dy <= r; ++dy) {
          for (int64_t dx = -r; dx <= r; ++dx) {
            const int64_t qy = y + dy, qx = x + dx;
            const bool inside = qy >= 0 && qy < h && qx >= 0 && qx < w;
            // Outside the image ε is empty, so the (reflected) guide there never gets a weight.
            if (!inside || !V[base + qy * w + qx]) continue;
            const double gq = G[base + qy * w + qx];
            const double wgt = std::exp(-(dx * dx + dy * dy) / (2 * o.sigma_spatial_px * o.sigma_spatial_px)) *
                               std::exp(-(gq - gp) * (gq - gp) / (2 * o.sigma_range_inv * o.sigma_range_inv));
            num += wgt * E[base + qy * w + qx];
            den += wgt;
          }
        }
        O[base + y * w + x] = den < o.weight_epsilon ? 1.0 : num / (den + o.weight_epsilon);
      }
    }
  }
  return out.to(at::kFloat);
}

}  // namespace spade
