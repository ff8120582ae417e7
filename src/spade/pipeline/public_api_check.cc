// Build-time check (pipeline/CMakeLists.txt): the public API compiles with the project's include folder only.
#include "spade/pipeline/depth_estimator.h"
#include "spade/pipeline/frame_pipeline.h"
#include "spade/pipeline/relative_depth.h"
#include "spade/pipeline/streaming.h"

// Debian installs LibTorch's headers under /usr/include, where an include would be found without any path:
// these macros are defined by every c10 / ATen header.
#if defined(C10_MACROS_MACROS_H_) || defined(C10_API) || defined(TORCH_CHECK)
#error "a public pipeline header includes LibTorch"
#endif

namespace spade {
// Uses the types so that the headers are complete.
[[maybe_unused]] DepthEstimate PublicApiCheckEstimate(DepthEstimator& estimator, const ImageU8& rgb,
                                                      const SparsePoints& sparse) {
  return estimator.Estimate(rgb, sparse);
}
}  // namespace spade
