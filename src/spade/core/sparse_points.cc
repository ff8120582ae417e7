#include "spade/core/sparse_points.h"

#include <cmath>
#include <set>
#include <sstream>
#include <tuple>

namespace spade {

SparsePoints SparsePoints::ScaledTo(ImageSize target) const {
  SPADE_CHECK(!frame.Empty(), "sparse points have no source frame size");
  SPADE_CHECK(!target.Empty(), "target frame ", target.ToString(), " is empty");
  const double sv = static_cast<double>(target.height) / frame.height;
  const double su = static_cast<double>(target.width) / frame.width;
  SparsePoints out;
  out.frame = target;
  out.points.reserve(points.size());
  for (const auto& p : points) {
    out.points.push_back({static_cast<float>(p.u * su), static_cast<float>(p.v * sv), p.depth_m});
  }
  return out;
}

std::string SparseRejections::Summary(ImageSize frame) const {
  if (Total() == 0) return "none dropped";
  std::ostringstream s;
  s << Total() << " dropped:";
  const char* sep = " ";
  if (non_finite) { s << sep << non_finite << " NaN/inf"; sep = ", "; }
  if (non_positive) { s << sep << non_positive << " with depth <= 0"; sep = ", "; }
  if (outside_frame) { s << sep << outside_frame << " outside the " << frame.ToString() << " frame"; sep = ", "; }
  if (duplicates) { s << sep << duplicates << " duplicates"; }
  return s.str();
}

SparsePoints CleanSparsePoints(const SparsePoints& points, SparseRejections* rejections) {
  SparseRejections local;
  SparsePoints out;
  out.frame = points.frame;
  std::set<std::tuple<float, float, float>> seen;
  for (const auto& p : points.points) {
    if (!std::isfinite(p.u) || !std::isfinite(p.v) || !std::isfinite(p.depth_m)) {
      ++local.non_finite;
    } else if (p.depth_m <= 0.0f) {
      ++local.non_positive;
    } else if (p.u < 0 || p.v < 0 || p.u >= points.frame.width || p.v >= points.frame.height) {
      ++local.outside_frame;
    } else if (!seen.insert({p.u, p.v, p.depth_m}).second) {
      ++local.duplicates;
    } else {
      out.points.push_back(p);
    }
  }
  if (rejections != nullptr) *rejections = local;
  return out;
}

}  // namespace spade
