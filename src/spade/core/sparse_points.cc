#include "spade/core/sparse_points.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <vector>

namespace spade {

SparsePoints SparsePoints::ScaledTo(ImageSize target) const {
  SPADE_CHECK(!frame.Empty(), "sparse points have no source frame size");
  SPADE_CHECK(!target.Empty(), "target frame ", target.ToString(), " is empty");
  const double sv = static_cast<double>(target.height) / frame.height;
  const double su = static_cast<double>(target.width) / frame.width;
  SparsePoints out;
  out.frame = target;
  out.own_frame = own_frame;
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
  const std::vector<SparsePoint>& in = points.points;
  std::vector<size_t> usable;  // finite, depth > 0, inside the frame
  usable.reserve(in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    const SparsePoint& p = in[i];
    if (!std::isfinite(p.u) || !std::isfinite(p.v) || !std::isfinite(p.depth_m)) {
      ++local.non_finite;
    } else if (p.depth_m <= 0.0f) {
      ++local.non_positive;
    } else if (p.u < 0 || p.v < 0 || p.u >= points.frame.width || p.v >= points.frame.height) {
      ++local.outside_frame;
    } else {
      usable.push_back(i);
    }
  }
  // Duplicates (same u, v and depth) keep their first occurrence. Sorting indices, not a std::set of tuples: a
  // dense map handed over as millions of rows took seconds in the tree's allocations.
  std::vector<size_t> by_key = usable;
  const auto key_less = [&](size_t a, size_t b) {
    const SparsePoint& p = in[a];
    const SparsePoint& q = in[b];
    if (p.u != q.u) return p.u < q.u;
    if (p.v != q.v) return p.v < q.v;
    if (p.depth_m != q.depth_m) return p.depth_m < q.depth_m;
    return a < b;
  };
  std::sort(by_key.begin(), by_key.end(), key_less);
  std::vector<bool> duplicate(in.size(), false);
  for (size_t k = 1; k < by_key.size(); ++k) {
    const SparsePoint& p = in[by_key[k - 1]];
    const SparsePoint& q = in[by_key[k]];
    if (p.u == q.u && p.v == q.v && p.depth_m == q.depth_m) duplicate[by_key[k]] = true;
  }
  SparsePoints out;
  out.frame = points.frame;
  out.own_frame = points.own_frame;
  out.points.reserve(usable.size());
  for (size_t i : usable) {
    if (duplicate[i]) {
      ++local.duplicates;
    } else {
      out.points.push_back(in[i]);
    }
  }
  if (rejections != nullptr) *rejections = local;
  return out;
}

namespace {
std::string ThreeDigits(double v) {
  std::ostringstream s;
  s << std::setprecision(3) << v;
  return s.str();
}
}  // namespace

FrameFit FitFrameToImage(ImageSize frame, ImageSize image, std::string* message, const std::string& what) {
  const double frame_aspect = static_cast<double>(frame.height) / frame.width;
  const double image_aspect = static_cast<double>(image.height) / image.width;
  const double factor = std::max(frame_aspect / image_aspect, image_aspect / frame_aspect);
  const double transposed_factor = std::max(frame_aspect * image_aspect, 1.0 / (frame_aspect * image_aspect));
  const std::string seen = "the " + frame.ToString() + " " + what + " on the " + image.ToString() + " image";
  FrameFit fit = FrameFit::kFits;
  std::string text;
  if (factor > 1.25 && transposed_factor <= 1.03) {
    fit = FrameFit::kTransposed;
    text = seen + ": its height and width are the image's swapped (transposed " + what + "?)";
  } else if (factor > 2.0) {
    fit = FrameFit::kIncompatible;
    text = seen + ": aspect ratios " + ThreeDigits(frame_aspect) + " and " + ThreeDigits(image_aspect) +
           " (height / width) differ " + ThreeDigits(factor) + "x, not the image's frame";
    // 320x240 given for a 240x320 frame (width x height): swapped, it would fit.
    if (transposed_factor <= 1.25) {
      text += " (" + ImageSize{frame.width, frame.height}.ToString() + " would fit: sizes are height x width)";
    }
  } else if (factor > 1.25) {
    fit = FrameFit::kStretched;
    text = seen + ": aspect ratios " + ThreeDigits(frame_aspect) + " and " + ThreeDigits(image_aspect) +
           " (height / width) differ " + ThreeDigits(factor) + "x, so " +
           (what == "ground truth" || what == "prediction" ? "the " + what + " is" : std::string("the points are")) +
           " stretched unevenly";
  }
  if (message != nullptr) *message = text;
  return fit;
}

std::string CheckFrameFits(ImageSize frame, ImageSize image, const std::string& what, const std::string& owner,
                           const std::string& advice) {
  std::string seen;
  const FrameFit fit = FitFrameToImage(frame, image, &seen, what);
  SPADE_CHECK(fit == FrameFit::kFits || fit == FrameFit::kStretched, owner, ": ", seen, advice);
  return fit == FrameFit::kStretched ? seen : std::string();
}

}  // namespace spade
