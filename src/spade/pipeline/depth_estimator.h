// The C++ API a vehicle's software calls: one RGB image + sparse metric points in, metric depth out.
// LibTorch-free: this header compiles with the project's include folder alone (tensors live behind the pimpl).
//
// A frame's journey (DepthEstimator::EstimateBatch, top to bottom in depth_estimator.cc; the one inference path
// for `spade infer`, `spade eval`, `spade stream` and `spade bench`):
//   preprocess image → rasterise sparse points at the network size → Depth Anything V2 (relative depth z)
//   → global alignment (z~; least squares, or the laser-scaler formula) → stage 2:
//       kRefinement:       scale map ε + joint bilateral filter (ε~) → refinement network (e^), z^ = clamp(z~·e^)
//       kFilteredScaleMap: z^ = clamp(z~·ε~)  (weight-free)
//       kAlignmentOnly:    z^ = z~
//   → depth = 1/z^ (metres, clamp [1/12, 10] 1/m) → bilinear (align_corners true) to the output size.
//   Without networks (weight_free): rasterise → edge-aware completion with the image as guide → the same upsampling.
//   Every path also returns σ (depth_confidence.h), upsampled the same way.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/core/intrinsics.h"
#include "spade/core/sparse_points.h"
#include "spade/geometry/alignment_options.h"
#include "spade/nn/inference_options.h"
#include "spade/nn/preprocess_options.h"

namespace spade {

struct DepthEstimatorOptions {
  std::string weights_path;    // SPADE checkpoint (full or refinement only); "" = stage 1 + weight-free stage 2
  std::string backbone_path;   // DA V2 Small checkpoint when weights_path lacks it (or has none)
  // Synthetic weights instead of files (benchmarks, tests); both networks run. At most one of these and the
  // paths above may be given.
  std::string hashinit_table;  // key table (shared/fixtures/spade_keys.tsv): the deterministic hashinit weights
  bool random_weights = false;  // LibTorch's default initialisation (seeded by the caller): speed only
  // No networks and no weights: the sparse points completed with the image as guide at the network size
  // (geometry/edge_aware_completion.h, stage 2 "edge-aware"; docs/weight-free.md), only those with a depth in the
  // alignment's valid range (GlobalAlignmentOptions: 0.1 < d < 12 m), as the network path. Excludes the weights.
  bool weight_free = false;
  std::string device = "cpu";  // "cpu" or "cuda[:N]" (when LibTorch has CUDA)
  Precision precision = Precision::kFloat32;  // networks' precision; alignment and filtering stay float32
  // Stage 2; unset: kRefinement when refinement weights are loaded, else kFilteredScaleMap (kEdgeAwareCompletion
  // with weight_free). kRefinement without refinement weights is an error.
  std::optional<Stage2Method> stage2;
  PreprocessOptions preprocess;  // SPADE: fixed 336x448 input
  // Global alignment (SPEC §3; geometry/alignment.h): the valid sparse depths min_depth_m < d < max_depth_m
  // (0.1, 12 m), the output clamp [1/12, 10] 1/m, the affine fit's fallbacks (min_points) and the optional robust
  // fit. Every path uses only the points inside the valid range (the weight-free one and σ's support too).
  GlobalAlignmentOptions alignment;
  // CUDA only: replay both networks from CUDA graphs captured at the first frame of each batch size (one
  // launch instead of ~1000 per network; nn/cuda_graph.h). Same results as the eager path, which stays the
  // default and the reference. Needs a CUDA device and a build with CUDA graph support (a CUDA LibTorch).
  bool cuda_graphs = false;

  // Process-wide settings, off by default: a library does not change its host process unless asked.
  // (The `spade` program turns both on; docs/speed.md.)
  int num_threads = 0;  // > 0: torch::set_num_threads(num_threads) for the whole process; 0 = leave it alone
  // Keep freed memory in the process so every frame reuses the previous frame's pages (util/memory.h:
  // RetainFreedMemory: glibc mallopt, process-wide; ~3x faster on CPU).
  bool retain_freed_memory = false;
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

// Per-frame inputs besides the image and its points.
struct FrameOptions {
  ImageSize output_size;  // size of the returned depth map; 0x0 = the image's size
  static constexpr long long kMaxOutputPixels = 1LL << 30;  // 4 GiB per float map: beyond it, surely a mistake
  // Set: the sparse points are the two spots of a laser scaler (SPEC §3) and stage 1 aligns by the laser
  // formula with this camera (intrinsics of the input image, pixels) instead of least squares:
  //   s = ((u2 − cx)/(fx·z2) − (u1 − cx)/(fx·z1)) / B,   depth = 1/(s·z)   (B = laser.baseline_m)
  // Only the spots' positions enter the formula; their depth_m values are not used by it (they still feed the
  // scale map of stage 2 like any sparse point). Needs the networks (not weight_free).
  std::optional<Intrinsics> laser_camera;
  LaserAlignmentOptions laser;  // with laser_camera: the beams' baseline (0.10 m) and trusted range (3 m)
};

struct DepthEstimate {
  DepthMap depth;                   // metric depth at the output size (default: the image's), metres
  // Per-pixel standard deviation σ of `depth`, metres, same size (invalid where depth is): from the sparse support
  // and the prediction's residuals at the points (geometry/depth_confidence.h), computed at the network size.
  DepthMap sigma;
  InverseDepthMap network_inverse;  // z^ at the network size, 1/m
  InverseDepthMap relative;         // z at the network size (relative inverse depth, no unit)
  // Mode (affine, scale-only, laser; "none" in the weight-free mode), scale, shift, points used. An estimate is
  // never degenerate: a frame without a usable point throws instead (its depth would have no metric scale).
  AlignmentResult alignment;
  long long sparse_pixels = 0;      // non-empty pixels of the rasterised sparse map
  long long sparse_dropped = 0;     // points outside the frame or invalid during rasterisation
  Stage2Method stage2 = Stage2Method::kRefinement;  // what ran after alignment (Stage2Description for logs)
  StageTimings timings;
  // What looked wrong in the inputs without stopping the estimate, one sentence each: coordinates that do not
  // look like pixels of SparsePoints.frame (all in its top-left corner, most outside it), a frame stretched
  // against the image's aspect ratio, depths outside the valid range (millimetres?). Empty when all is well.
  std::vector<std::string> warnings;
};

// Threads: Estimate / EstimateBatch may be called from several threads on one estimator; the network calls run
// one at a time (each already uses LibTorch's intra-op threads), the weight-free path runs concurrently. Several
// estimators may run at once. Destroying an estimator while a call on it runs is undefined behaviour (as for
// any object). Errors are spade::Error (util/check.h) naming the batch element and the field; the estimator
// stays usable after one.
class DepthEstimator {
 public:
  // Loads the weights (strictly; errors name missing or misshaped keys) and moves the model to the device.
  explicit DepthEstimator(const DepthEstimatorOptions& options);
  ~DepthEstimator();
  DepthEstimator(const DepthEstimator&) = delete;
  DepthEstimator& operator=(const DepthEstimator&) = delete;
  // Movable (std::optional, containers); a moved-from estimator may only be destroyed or assigned to.
  DepthEstimator(DepthEstimator&&) noexcept;
  DepthEstimator& operator=(DepthEstimator&&) noexcept;

  // rgb: 8-bit RGB (weight-free: also grey, 1 channel), packed HWC at any size; sparse: points in their own frame
  // sparse.frame (rescaled to the network size here). Throws when the image's data does not match its size, when
  // sparse.frame is empty, the image's size transposed or of another aspect ratio (more than 2x), and when no
  // point is usable (inside the frame, finite, min_depth_m < depth < max_depth_m): a depth map without one would
  // have no metric scale. Milder doubts go to DepthEstimate::warnings.
  DepthEstimate Estimate(const ImageU8& rgb, const SparsePoints& sparse, const FrameOptions& frame = {});
  // The same for a batch run through the networks together (images may differ in size; each output is at its
  // frame's output size). With the networks every estimate carries the batch's timings (weight-free: each its
  // own, the frames are completed one by one). `frames` is empty (defaults) or one per
  // image; laser frames must all share one camera and laser options. Throws when the counts differ or are 0, and
  // for any element Estimate would throw for (before the networks run, where it can tell).
  std::vector<DepthEstimate> EstimateBatch(const std::vector<ImageU8>& rgb, const std::vector<SparsePoints>& sparse,
                                           const std::vector<FrameOptions>& frames = {});

  bool HasRefinement() const;   // refinement weights loaded
  Stage2Method stage2() const;  // the stage 2 every frame runs
  std::string WeightsSummary() const;  // which file gave which part
  // With cuda_graphs: one line per network and batch size, "backbone [1,3,336,448] Half on cuda:0: CUDA graph,
  // 20 replays" or "...: eager, capture failed: <reason>"; "" without cuda_graphs.
  std::string CudaGraphStatus() const;
  const DepthEstimatorOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace spade
