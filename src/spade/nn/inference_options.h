// Torch-free choices of how the networks run: numeric precision and which stage 2 completes the depth map.
// Public headers (pipeline/depth_estimator.h) use these without pulling in ATen.
#pragma once

#include <string>

namespace spade {

// The most LibTorch CPU threads a num_threads / --threads / ~threads / threads= may ask for. More is surely a
// mistake, and costly: OpenMP starts that many threads at the first parallel region (100000 made `spade bench`
// hang for minutes on 2 cores instead of failing).
inline constexpr int kMaxCpuThreads = 1024;

enum class Precision { kFloat32, kBFloat16, kFloat16 };
Precision ParsePrecision(const std::string& name);  // "fp32", "bf16", "fp16" (or "float32", ...)
const char* PrecisionName(Precision precision);     // "fp32", "bf16", "fp16"

// What follows global alignment (SPEC §0), with z~ the aligned inverse depth (1/m) and [1/12, 10] the clamp:
enum class Stage2Method {
  kAlignmentOnly,     // "ga":          z^ = z~
  kFilteredScaleMap,  // "ga-scalemap": z^ = clamp(z~·ε~)   (weight-free: JBF-filtered sparse scale map ε~)
  kRefinement,        // "spade":       z^ = clamp(z~·e^)   (refinement network's scale map e^)
  // "edge-aware": no network at all: the sparse points completed with the image as guide
  // (geometry/edge_aware_completion.h; DepthEstimatorOptions::weight_free).
  kEdgeAwareCompletion,
};
// Short name: "ga", "ga-scalemap", "spade", "edge-aware" (the eval method names).
const char* Stage2Name(Stage2Method method);
// One line for logs: "refinement network", "GA + filtered scale map (weight-free)", "global alignment only".
const char* Stage2Description(Stage2Method method);

}  // namespace spade
