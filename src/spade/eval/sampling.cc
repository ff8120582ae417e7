#include "spade/eval/sampling.h"


#include "spade/geometry/patterns.h"
#include "spade/util/check.h"

namespace spade {

void CheckPatternName(const std::string& name) {
  SPADE_CHECK(name == "grid" || name == "sonar" || name == "dvl" || name == "laser", "unknown sparse pattern '", name,
              "'; choose grid, sonar, dvl or laser");
}

SparsePoints SampleSparsePoints(const SparsePoints& file_points, const DepthMap& gt, const SparseSampling& sampling,
                                const std::string& frame_id, const Intrinsics* intrinsics, std::string* skip_reason) {
  if (skip_reason) skip_reason->clear();
  if (sampling.pattern.empty()) {
    if (sampling.points <= 0) return file_points;
    return SubsamplePoints(file_points, sampling.points, frame_id);
  }
  CheckPatternName(sampling.pattern);
  const SparsityPatternOptions options;
  SparsePattern pattern = SparsePattern::kUniformGrid;
  if (sampling.pattern == "sonar") pattern = SparsePattern::kSonar;
  if (sampling.pattern == "dvl") pattern = SparsePattern::kDvl;
  if (sampling.pattern == "laser") {
    if (intrinsics == nullptr) {
      if (skip_reason) *skip_reason = "laser pattern needs camera intrinsics (--intrinsics)";
      return SparsePoints{gt.size, {}};
    }
    pattern = SparsePattern::kLaser;
  }
  PatternResult r = GeneratePattern(pattern, gt, frame_id, options, intrinsics);
  if (!r.kept) {
    if (skip_reason) *skip_reason = "pattern " + sampling.pattern + ": " + r.reason;
    return SparsePoints{gt.size, {}};
  }
  return r.points;
}

}  // namespace spade
