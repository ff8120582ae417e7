// Sparse-point subsets and spatial patterns for the sparsity sweep (SPEC §7). Tensor-free.
//
// Everything is deterministic: seeds come from the frame id (FNV-1a) mixed with a salt (the point count N for
// subsampling, a per-pattern constant otherwise) through splitmix64 (random.h), so every method and every run
// sees the same points. Patterns are generated from a ground-truth DepthMap (valid = GT d > 0) in its own frame
// (968x608 for FLSea); points sit at pixel centres (u = c + 0.5, v = r + 0.5) with the GT depth there.
#pragma once

#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/intrinsics.h"
#include "spade/core/sparse_points.h"
#include "spade/geometry/alignment_options.h"

namespace spade {

struct SparsitySweepOptions {
  std::vector<int> counts = {200, 100, 50, 10};  // points kept per frame; frames with fewer keep all
  void Check() const;
};

// A seeded random subset of `n` points (all of them when there are <= n), in their original order (so
// rasterisation overwrites as with the full set). Seed: SeedFor(frame_id, n).
SparsePoints SubsamplePoints(const SparsePoints& points, int n, const std::string& frame_id);

enum class SparsePattern { kUniformGrid, kSonar, kDvl, kLaser };

// Defaults are the SPEC's numbers for a 608x968 frame; positions scale with the frame through the fractions.
struct SparsityPatternOptions {
  int grid_rows = 8;              // uniform grid: rows x cols samples ...
  int grid_cols = 8;
  int grid_spacing_px = 32;       // ... this far apart, at a seeded random position fully inside the frame
  int sonar_column_spacing_px = 32;   // sonar: columns 0, s, 2s, ... < W
  double sonar_row_fraction = 0.5;    // mean row = fraction·H (304 for 608)
  double sonar_row_sigma_px = 5.0;    // per-sample row noise N(0, σ²), rounded to a pixel
  int dvl_square_px = 250;        // DVL: corners of a square of this side centred on the image (±125 px)
  LaserAlignmentOptions laser;    // laser spots: baseline and trusted range (shared with the laser alignment)
  double laser_max_residual_px = 1.0;  // a spot is found when |c − (cx + fx·X/D(c))| <= this on the row cy
  void Check() const;
};

struct PatternResult {
  bool kept = false;    // false: the frame is skipped for this pattern (reason says why)
  std::string reason;
  SparsePoints points;  // in the GT frame
};

// 8x8 grid, spacing 32 px, top-left corner uniform over the positions that keep the grid inside the frame;
// samples without GT are dropped; kept when at least one remains.
PatternResult UniformGridPattern(const DepthMap& gt, const std::string& frame_id, const SparsityPatternOptions& o);
// Columns 0, 32, ..., row round(0.5·H + N(0, 5²)) clamped to the frame; samples without GT dropped.
PatternResult SonarPattern(const DepthMap& gt, const std::string& frame_id, const SparsityPatternOptions& o);
// The 4 corners (H/2 ± 125, W/2 ± 125); kept only when all 4 have GT.
PatternResult DvlPattern(const DepthMap& gt, const SparsityPatternOptions& o);
// Two lasers parallel to the optical axis at lateral X = ±B/2 (B = 0.10 m) and Y = 0: on the principal row
// r = round(cy), the spot of beam X is the GT-valid column c closest to satisfying (c − cx)·D(c)/fx = X
// (OpenCV centre convention). Kept only when both spots are found and both lie within laser.max_depth_m.
// `intrinsics` must refer to the GT frame.
PatternResult LaserPattern(const DepthMap& gt, const Intrinsics& intrinsics, const SparsityPatternOptions& o);

// Dispatcher (`intrinsics` is needed for kLaser only and may be null otherwise).
PatternResult GeneratePattern(SparsePattern pattern, const DepthMap& gt, const std::string& frame_id,
                              const SparsityPatternOptions& o, const Intrinsics* intrinsics);

// The two points of a laser pattern as LaserSpots in another frame (e.g. the 336x448 relative map).
LaserSpots LaserSpotsIn(const SparsePoints& laser_points, ImageSize target);

}  // namespace spade
