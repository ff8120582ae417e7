// Sparse-point sampling for the evaluation: the file's points, a seeded random subset, or a spatial pattern
// (SPEC §7, sparsity sweep).
#pragma once

#include <string>

#include "spade/core/depth_map.h"
#include "spade/core/intrinsics.h"
#include "spade/core/sparse_points.h"
#include "spade/eval/harness.h"

namespace spade {

// Throws unless `name` is grid, sonar, dvl or laser.
void CheckPatternName(const std::string& name);

// The points one run hands to the methods for one frame:
//   sampling.points == 0 and no pattern: `file_points` unchanged;
//   sampling.points = N: geometry's SubsamplePoints: a random subset of N of them in file order, seeded by
//     (frame id, N), so the same for every method and run; frames with at most N points keep all;
//   sampling.pattern: points drawn from `gt` (its frame) by geometry's GeneratePattern with the SPEC defaults
//     (laser: needs the camera intrinsics; without them the frame is skipped with that reason).
// When the sampling cannot be done for this frame (a pattern that finds no ground truth where it needs it),
// returns no points and sets *skip_reason.
// `intrinsics` (of the GT frame) is needed by the laser pattern only and may be null otherwise.
SparsePoints SampleSparsePoints(const SparsePoints& file_points, const DepthMap& gt, const SparseSampling& sampling,
                                const std::string& frame_id, const Intrinsics* intrinsics, std::string* skip_reason);

}  // namespace spade
