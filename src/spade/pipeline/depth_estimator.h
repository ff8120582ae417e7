// The C++ API a vehicle's software calls: one RGB image + sparse metric points in, metric depth out.
//
// A frame's journey (DepthEstimator::Estimate, top to bottom in depth_estimator.cc):
//   preprocess image → rasterise sparse points at the network size → Depth Anything V2 (relative depth z)
//   → global alignment (z~) → scale map ε + joint bilateral filter (ε~) → refinement network (e^)
//   → z^ = clamp(z~·e^, 1/12, 10) → depth = 1/z^ (metres) → bilinear (align_corners true) to the image size.
// Without refinement weights stage 2 is the weight-free "GA + filtered scale map" (z^ = clamp(z~·ε~)), and the
// estimate says so.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/core/sparse_points.h"
#include "spade/geometry/alignment_options.h"
#include "spade/nn/device.h"
#include "spade/nn/preprocess.h"

namespace spade {

struct SpadeModelOptions;
struct SpadeWeightsReport;


struct DepthEstimatorOptions {
  std::string weights_path;    // SPADE checkpoint (full or refinement only); "" = stage 1 + weight-free stage 2
  std::string backbone_path;   // DA V2 Small checkpoint when weights_path lacks it (or has none)
  // Synthetic weights instead of files (benchmarks, tests); both networks run. At most one of these and the
  // paths above may be given.
  std::string hashinit_table;  // key table (shared/fixtures/spade_keys.tsv): the deterministic hashinit weights
  bool random_weights = false;  // LibTorch's default initialisation (seeded by the caller): speed only
  std::string device = "cpu";  // "cpu" or "cuda[:N]" (when LibTorch has CUDA)
  Precision precision = Precision::kFloat32;  // networks' precision; alignment and filtering stay float32
  int num_threads = 0;         // CPU threads for LibTorch; 0 = LibTorch's default
  PreprocessOptions preprocess;  // SPADE: fixed 336x448 input
  // Keep freed memory in the process so every frame reuses the previous frame's pages (util/memory.h:
  // RetainFreedMemory, process-wide; ~3x faster on CPU). Turn off if the host process must return memory.
  bool retain_freed_memory = true;
  void Check() const;
};

// Wall-clock milliseconds per step of one Estimate call (device synchronised at each boundary); for a batch, the
// whole batch's times.
struct StageTimings {
  double preprocess_ms = 0;   // image → normalised tensor, sparse rasterisation, upload
  double backbone_ms = 0;     // Depth Anything V2
  double alignment_ms = 0;    // global alignment + scale map + joint bilateral filter
  double refinement_ms = 0;   // refinement network (0 without it)
  double postprocess_ms = 0;  // clamp, reciprocal, upsampling to the image size, download
  double total_ms = 0;
};

struct DepthEstimate {
  DepthMap depth;                   // metric depth at the input image's resolution, metres
  InverseDepthMap network_inverse;  // z^ at the network size, 1/m
  InverseDepthMap relative;         // z at the network size (relative inverse depth, no unit)
  AlignmentResult alignment;        // mode (affine, scale-only, degenerate), scale, shift, points used
  long long sparse_pixels = 0;      // non-empty pixels of the rasterised sparse map
  long long sparse_dropped = 0;     // points outside the frame or invalid during rasterisation
  std::string stage2;               // "refinement network" or "GA + filtered scale map (no refinement weights)"
  StageTimings timings;
};

class DepthEstimator {
 public:
  // Loads the weights (strictly; errors name missing or misshaped keys) and moves the model to the device.
  explicit DepthEstimator(const DepthEstimatorOptions& options);
  ~DepthEstimator();
  DepthEstimator(const DepthEstimator&) = delete;
  DepthEstimator& operator=(const DepthEstimator&) = delete;

  // rgb: 8-bit RGB at any size; sparse: points in their own frame (rescaled to the network size here).
  DepthEstimate Estimate(const ImageU8& rgb, const SparsePoints& sparse);
  // The same for a batch run through the networks together (images may differ in size; each output is at its
  // image's resolution). Every estimate carries the batch's timings. Throws when the counts differ or are 0.
  std::vector<DepthEstimate> EstimateBatch(const std::vector<ImageU8>& rgb, const std::vector<SparsePoints>& sparse);

  bool HasRefinement() const;
  std::string WeightsSummary() const;  // which file gave which part
  const DepthEstimatorOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace spade
