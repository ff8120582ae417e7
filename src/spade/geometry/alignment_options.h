// Options and results of global alignment (SPEC §3), tensor-free so the command layer and the sparsity
// patterns can use them without LibTorch. The functions are in alignment.h.
#pragma once

#include <cstdint>
#include <string>

namespace spade {

// Robust (outlier-tolerant) variant of the affine fit, for stereo points with gross mismatches. Off by default
// (the released code has none). Method: RANSAC on (s, t) from minimal 2-point samples, then iteratively
// reweighted least squares with Tukey's biweight starting from the RANSAC fit.
struct RobustAlignmentOptions {
  bool enabled = false;               // false: plain least squares exactly as the reference
  int ransac_iterations = 256;        // number of random 2-point samples
  double ransac_inlier_relative = 0.1;  // inlier when |s·z + t − v| <= this · v (relative inverse-depth error)
  int irls_iterations = 20;           // Tukey IRLS refinement steps after RANSAC (0 = RANSAC + inlier LS only)
  double tukey_c = 4.685;             // Tukey biweight cut-off, in units of the robust residual scale
  double min_residual_scale = 1e-4;   // floor on the robust residual scale (1/m), avoids a zero MAD
  std::uint64_t seed = 0;             // RANSAC seed (the result is deterministic for a given seed)
  void Check() const;
};

struct GlobalAlignmentOptions {
  double min_depth_m = 0.1;          // sparse points are valid when min_depth_m < d < max_depth_m (metres)
  double max_depth_m = 12.0;
  double clamp_min_inv = 1.0 / 12.0;  // output clamp, inverse depth (1/m): z~ = clamp(s·z + t, min, max)
  double clamp_max_inv = 10.0;
  double det_epsilon = 1e-12;        // added to the 2x2 determinant and to a00 as in the reference
  // Minimum number of valid points for the affine fit. 0 = released code (no rule); the paper asks for 3.
  // With fewer (but at least one) valid points the fit falls back to scale only.
  int min_points = 0;
  // The points count as "on one depth plane" (relative depth constant to float32 precision) when
  // det <= min_det_relative · a00 · a11, i.e. var(z)/E[z²] <= min_det_relative; then scale only. Covers 1 point
  // and all points at one relative depth, where the released code divides ~0 by 1e-12. 0 = only det <= 0.
  double min_det_relative = 1e-6;
  RobustAlignmentOptions robust;     // outlier-tolerant fit, off by default
  // min_depth_m < depth_m < max_depth_m (false for NaN): the test every consumer of the sparse points applies.
  bool InValidRange(double depth_m) const { return depth_m > min_depth_m && depth_m < max_depth_m; }
  void Check() const;
};

// Laser-scaler alignment (two spots of parallel lasers, SPEC §3).
struct LaserAlignmentOptions {
  double baseline_m = 0.10;   // distance between the two parallel laser beams, metres
  double max_depth_m = 3.0;   // the laser spots are only trusted within this depth, metres
  void Check() const;
};

// Two laser spots (corner-origin pixel coordinates of the relative map: u = column, v = row).
struct LaserSpots {
  double u1 = 0, v1 = 0;
  double u2 = 0, v2 = 0;
};

enum class AlignmentMode {
  kAffine,      // full least squares s·z + t
  kScaleOnly,   // t = 0, s = Σz·v / Σz² (negative full-solve scale, too few points, or one depth plane)
  kDegenerate,  // nothing to fit (no valid point, or all valid points have z = 0): s = 1, t = 0, flagged
  kLaser,       // scale from the two laser spots, t = 0
  kNone,        // no alignment ran: the weight-free mode completes the metric points directly (s = 1, t = 0)
};

const char* AlignmentModeName(AlignmentMode mode);  // "affine", "scale-only", "degenerate", "laser", "none"

// One per batch element.
struct AlignmentResult {
  AlignmentMode mode = AlignmentMode::kDegenerate;
  double scale = 1.0;  // s, (1/m) per unit of relative depth
  double shift = 0.0;  // t, 1/m
  long long points_used = 0;            // valid sparse points (min_depth_m < d < max_depth_m) in the fit
  long long rejected_range = 0;         // non-zero sparse pixels outside that range or not finite
  long long rejected_zero_relative = 0;  // valid points with z <= 0: in the fit (as in the reference) but they
                                         // get no scale correction (scale_map.h)
  long long robust_outliers = 0;        // robust mode: valid points with zero final weight
  // Raw float32 sums of the reference (a00 = Σz², a01 = Σz, a11 = N, b0 = Σz·v, b1 = Σv) and det.
  double a00 = 0, a01 = 0, a11 = 0, b0 = 0, b1 = 0, det = 0;
  double scale_full = 0, shift_full = 0;  // the full 2x2 solve before any fallback (0 when not computed)
  std::string reason;  // what was done and why, e.g. "full solve gave scale -18.15 < 0: scale only"
};

}  // namespace spade
