#include "spade/geometry/patterns.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "spade/geometry/random.h"
#include "spade/util/check.h"

namespace spade {

namespace {

// Salts for the per-pattern seeds (subsampling uses the point count itself).
constexpr std::uint64_t kGridSalt = 0x6772696400000000ull;   // "grid"
constexpr std::uint64_t kSonarSalt = 0x736F6E6172000000ull;  // "sonar"

bool HasGt(const DepthMap& gt, int r, int c) {
  return r >= 0 && c >= 0 && r < gt.size.height && c < gt.size.width && gt.IsValid(r, c) && gt.at(r, c) > 0.0f;
}

void AddPixel(SparsePoints* pts, const DepthMap& gt, int r, int c) {
  pts->points.push_back({static_cast<float>(c + 0.5), static_cast<float>(r + 0.5), gt.at(r, c)});
}

void CheckGt(const DepthMap& gt) {
  SPADE_CHECK(!gt.size.Empty(), "sparsity pattern: empty ground-truth map");
  SPADE_CHECK(static_cast<long long>(gt.depth_m.size()) == gt.size.NumPixels() && gt.valid.size() == gt.depth_m.size(),
              "sparsity pattern: ground-truth buffers do not match its size ", gt.size.ToString());
}

PatternResult Finish(SparsePoints pts, const std::string& what) {
  PatternResult r;
  r.kept = !pts.points.empty();
  r.reason = r.kept ? std::to_string(pts.size()) + " " + what + " points with ground truth"
                    : "no " + what + " point has ground truth";
  r.points = std::move(pts);
  return r;
}

}  // namespace

void SparsitySweepOptions::Check() const {
  SPADE_CHECK(!counts.empty(), "sparsity sweep: counts is empty");
  for (int n : counts) SPADE_CHECK(n >= 1, "sparsity sweep: counts must be >= 1, got ", n);
}

void SparsityPatternOptions::Check() const {
  SPADE_CHECK(grid_rows >= 1 && grid_cols >= 1, "grid_rows and grid_cols must be >= 1, got ", grid_rows, "x",
              grid_cols);
  SPADE_CHECK(grid_spacing_px >= 1, "grid_spacing_px must be >= 1, got ", grid_spacing_px);
  SPADE_CHECK(sonar_column_spacing_px >= 1, "sonar_column_spacing_px must be >= 1, got ", sonar_column_spacing_px);
  SPADE_CHECK(sonar_row_fraction >= 0 && sonar_row_fraction <= 1, "sonar_row_fraction must be in [0, 1], got ",
              sonar_row_fraction);
  SPADE_CHECK(sonar_row_sigma_px >= 0, "sonar_row_sigma_px must be >= 0, got ", sonar_row_sigma_px);
  SPADE_CHECK(dvl_square_px >= 1, "dvl_square_px must be >= 1, got ", dvl_square_px);
  SPADE_CHECK(laser_max_residual_px > 0, "laser_max_residual_px must be > 0, got ", laser_max_residual_px);
  laser.Check();
}

SparsePoints SubsamplePoints(const SparsePoints& points, int n, const std::string& frame_id) {
  SPADE_CHECK(n >= 1, "subsample: point count must be >= 1, got ", n);
  if (points.size() <= static_cast<size_t>(n)) return points;
  // Partial Fisher–Yates over the indices, then the chosen ones in file order.
  std::vector<size_t> idx(points.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  SplitMix64 rng(SeedFor(frame_id, static_cast<std::uint64_t>(n)));
  for (size_t i = 0; i < static_cast<size_t>(n); ++i) {
    const size_t j = i + static_cast<size_t>(rng.Below(idx.size() - i));
    std::swap(idx[i], idx[j]);
  }
  idx.resize(n);
  std::sort(idx.begin(), idx.end());
  SparsePoints out;
  out.frame = points.frame;
  for (size_t i : idx) out.points.push_back(points.points[i]);
  return out;
}

PatternResult UniformGridPattern(const DepthMap& gt, const std::string& frame_id, const SparsityPatternOptions& o) {
  o.Check();
  CheckGt(gt);
  const int span_r = (o.grid_rows - 1) * o.grid_spacing_px, span_c = (o.grid_cols - 1) * o.grid_spacing_px;
  SPADE_CHECK(span_r < gt.size.height && span_c < gt.size.width, "uniform grid: ", o.grid_rows, "x", o.grid_cols,
              " samples ", o.grid_spacing_px, " px apart do not fit the ", gt.size.ToString(), " frame");
  SplitMix64 rng(SeedFor(frame_id, kGridSalt));
  const int r0 = static_cast<int>(rng.Below(static_cast<std::uint64_t>(gt.size.height - span_r)));
  const int c0 = static_cast<int>(rng.Below(static_cast<std::uint64_t>(gt.size.width - span_c)));
  SparsePoints pts;
  pts.frame = gt.size;
  for (int i = 0; i < o.grid_rows; ++i) {
    for (int j = 0; j < o.grid_cols; ++j) {
      const int r = r0 + i * o.grid_spacing_px, c = c0 + j * o.grid_spacing_px;
      if (HasGt(gt, r, c)) AddPixel(&pts, gt, r, c);
    }
  }
  return Finish(std::move(pts), "grid");
}

PatternResult SonarPattern(const DepthMap& gt, const std::string& frame_id, const SparsityPatternOptions& o) {
  o.Check();
  CheckGt(gt);
  SplitMix64 rng(SeedFor(frame_id, kSonarSalt));
  const double mean_row = o.sonar_row_fraction * gt.size.height;
  SparsePoints pts;
  pts.frame = gt.size;
  for (int c = 0; c < gt.size.width; c += o.sonar_column_spacing_px) {
    // One draw per column whether or not it has GT, so a hole does not shift the other columns' noise.
    const double row = std::round(mean_row + o.sonar_row_sigma_px * rng.Normal());
    const int r = static_cast<int>(std::clamp(row, 0.0, gt.size.height - 1.0));
    if (HasGt(gt, r, c)) AddPixel(&pts, gt, r, c);
  }
  return Finish(std::move(pts), "sonar");
}

PatternResult DvlPattern(const DepthMap& gt, const SparsityPatternOptions& o) {
  o.Check();
  CheckGt(gt);
  const int half = o.dvl_square_px / 2;
  const int rc = gt.size.height / 2, cc = gt.size.width / 2;
  PatternResult res;
  res.points.frame = gt.size;
  for (int dr : {-half, half}) {
    for (int dc : {-half, half}) {
      const int r = rc + dr, c = cc + dc;
      if (!HasGt(gt, r, c)) {
        res.points.points.clear();
        res.reason = "DVL corner (row " + std::to_string(r) + ", column " + std::to_string(c) + ") has no ground truth";
        return res;
      }
      AddPixel(&res.points, gt, r, c);
    }
  }
  res.kept = true;
  res.reason = "4 DVL corners with ground truth";
  return res;
}

PatternResult LaserPattern(const DepthMap& gt, const Intrinsics& intrinsics, const SparsityPatternOptions& o) {
  o.Check();
  CheckGt(gt);
  SPADE_CHECK(intrinsics.fx > 0 && std::isfinite(intrinsics.cx) && std::isfinite(intrinsics.cy),
              "laser pattern: intrinsics need fx > 0 and finite cx, cy");
  SPADE_CHECK(intrinsics.size.Empty() || intrinsics.size == gt.size, "laser pattern: intrinsics refer to ",
              intrinsics.size.ToString(), ", ground truth is ", gt.size.ToString());
  PatternResult res;
  res.points.frame = gt.size;
  const int r = static_cast<int>(std::lround(intrinsics.cy));
  if (r < 0 || r >= gt.size.height) {
    res.reason = "principal row outside the frame";
    return res;
  }
  for (double x_beam : {-0.5 * o.laser.baseline_m, 0.5 * o.laser.baseline_m}) {
    int best_c = -1;
    double best = std::numeric_limits<double>::infinity();
    for (int c = 0; c < gt.size.width; ++c) {
      if (!HasGt(gt, r, c)) continue;
      const double expected_c = intrinsics.cx + intrinsics.fx * x_beam / gt.at(r, c);
      const double residual = std::abs(c - expected_c);
      if (residual < best) {
        best = residual;
        best_c = c;
      }
    }
    if (best_c < 0 || best > o.laser_max_residual_px) {
      res.points.points.clear();
      res.reason = "no laser spot found for the beam at X = " + std::to_string(x_beam) + " m";
      return res;
    }
    if (gt.at(r, best_c) > o.laser.max_depth_m) {
      res.points.points.clear();
      res.reason = "laser spot at " + std::to_string(gt.at(r, best_c)) + " m is beyond " +
                   std::to_string(o.laser.max_depth_m) + " m";
      return res;
    }
    AddPixel(&res.points, gt, r, best_c);
  }
  res.kept = true;
  res.reason = "2 laser spots within range";
  return res;
}

PatternResult GeneratePattern(SparsePattern pattern, const DepthMap& gt, const std::string& frame_id,
                              const SparsityPatternOptions& o, const Intrinsics* intrinsics) {
  switch (pattern) {
    case SparsePattern::kUniformGrid: return UniformGridPattern(gt, frame_id, o);
    case SparsePattern::kSonar: return SonarPattern(gt, frame_id, o);
    case SparsePattern::kDvl: return DvlPattern(gt, o);
    case SparsePattern::kLaser:
      SPADE_CHECK(intrinsics != nullptr, "laser pattern needs camera intrinsics");
      return LaserPattern(gt, *intrinsics, o);
  }
  SPADE_THROW("unknown sparse pattern");
}

LaserSpots LaserSpotsIn(const SparsePoints& laser_points, ImageSize target) {
  SPADE_CHECK(laser_points.size() == 2, "laser spots: expected 2 points, got ", laser_points.size());
  const SparsePoints p = laser_points.ScaledTo(target);
  return {p.points[0].u, p.points[0].v, p.points[1].u, p.points[1].v};
}

}  // namespace spade
