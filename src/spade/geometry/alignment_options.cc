#include "spade/geometry/alignment_options.h"

#include "spade/util/check.h"

namespace spade {

void RobustAlignmentOptions::Check() const {
  SPADE_CHECK(ransac_iterations >= 1, "robust.ransac_iterations must be >= 1, got ", ransac_iterations);
  SPADE_CHECK(ransac_inlier_relative > 0, "robust.ransac_inlier_relative must be > 0, got ", ransac_inlier_relative);
  SPADE_CHECK(irls_iterations >= 0, "robust.irls_iterations must be >= 0, got ", irls_iterations);
  SPADE_CHECK(tukey_c > 0, "robust.tukey_c must be > 0, got ", tukey_c);
  SPADE_CHECK(min_residual_scale > 0, "robust.min_residual_scale must be > 0, got ", min_residual_scale);
}

void GlobalAlignmentOptions::Check() const {
  SPADE_CHECK(min_depth_m >= 0, "min_depth_m must be >= 0, got ", min_depth_m);
  SPADE_CHECK(max_depth_m > min_depth_m, "max_depth_m (", max_depth_m, ") must exceed min_depth_m (", min_depth_m,
              ")");
  SPADE_CHECK(clamp_min_inv > 0, "clamp_min_inv must be > 0, got ", clamp_min_inv);
  SPADE_CHECK(clamp_max_inv > clamp_min_inv, "clamp_max_inv (", clamp_max_inv, ") must exceed clamp_min_inv (",
              clamp_min_inv, ")");
  SPADE_CHECK(det_epsilon >= 0, "det_epsilon must be >= 0, got ", det_epsilon);
  SPADE_CHECK(min_points >= 0, "min_points must be >= 0, got ", min_points);
  SPADE_CHECK(min_det_relative >= 0 && min_det_relative < 1, "min_det_relative must be in [0, 1), got ",
              min_det_relative);
  robust.Check();
}

void LaserAlignmentOptions::Check() const {
  SPADE_CHECK(baseline_m > 0, "laser baseline_m must be > 0, got ", baseline_m);
  SPADE_CHECK(max_depth_m > 0, "laser max_depth_m must be > 0, got ", max_depth_m);
}

const char* AlignmentModeName(AlignmentMode mode) {
  switch (mode) {
    case AlignmentMode::kAffine: return "affine";
    case AlignmentMode::kScaleOnly: return "scale-only";
    case AlignmentMode::kDegenerate: return "degenerate";
    case AlignmentMode::kLaser: return "laser";
    case AlignmentMode::kNone: return "none";
  }
  return "unknown";
}

}  // namespace spade
