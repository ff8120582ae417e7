// Training data: a Dataset interface with TartanAir, FLSea-style frame lists and the synthetic generator behind
// it, and a multi-threaded prefetching batch loader (SPEC.md §6).
//
// Randomness: every sample drawn for (seed, epoch, position in the epoch) gets its own std::mt19937_64 seeded
// from those three numbers, and integers are drawn from it by rejection (no std distributions), so a batch is
// the same whatever the number of worker threads, the thread timing, the platform or where a run was resumed.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/core/sparse_points.h"
#include "spade/nn/preprocess.h"
#include "spade/train/synthetic.h"
#include "spade/train/train_options.h"

namespace spade {

using TrainRng = std::mt19937_64;

// Uniform integer in [0, n) from rng by rejection (portable, unlike std::uniform_int_distribution).
std::uint64_t RandomBelow(TrainRng& rng, std::uint64_t n);

struct TrainSample {
  std::string id;       // unique within the data set (used as the backbone-cache key)
  ImageU8 image;        // RGB, any size
  DepthMap depth;       // ground truth, metres, any size (kept at full size for the loss)
  SparsePoints sparse;  // after the data set's augmentation, in their own frame
};

class Dataset {
 public:
  virtual ~Dataset() = default;
  virtual size_t Size() const = 0;
  // Sample `index` (< Size()); `rng` drives the augmentation. Must be safe to call from several threads at once.
  virtual TrainSample Get(size_t index, TrainRng& rng) const = 0;
  virtual std::string Describe() const = 0;  // "TartanAir /data/tartanair: 1234 frames"
};

SparsePoints AugmentSparse(const SparsePoints& points, const SparseAugmentOptions& options, TrainRng& rng);

// TartanAir: <root>/<scene>/<Easy|Hard>/Pxxx/image_left/<id>_left.png (640x480 RGB),
// .../depth_left/<id>_left_depth.npy (float32 metres), .../image_left/<id>_left_features_filtered.txt
// (whitespace text, header `row column depth`, pixels of the 480x640 frame).
struct TartanAirOptions {
  SparseAugmentOptions sparse;      // per-load augmentation
  ImageSize points_frame{480, 640};  // frame of the feature files' row/column
  int min_points = 150;             // frames with fewer points (after max_depth_m) are skipped when scanning
  bool check_point_counts = true;   // read every feature file while scanning to apply min_points
  void Check() const;
};
class TartanAirDataset : public Dataset {
 public:
  // Scans root (sorted, so the frame order is reproducible). Throws naming root when it is missing or no frame
  // with image, depth and features is found.
  TartanAirDataset(const std::string& root, const TartanAirOptions& options = {});
  size_t Size() const override { return frames_.size(); }
  TrainSample Get(size_t index, TrainRng& rng) const override;
  std::string Describe() const override;
  struct Frame {
    std::string id;  // "<scene>/<Easy|Hard>/Pxxx/<id>"
    std::string image, depth, features;
  };
  const std::vector<Frame>& frames() const { return frames_; }
  long long skipped_few_points() const { return skipped_few_points_; }  // frames dropped by min_points
  long long skipped_incomplete() const { return skipped_incomplete_; }  // image without depth or features

 private:
  std::string root_;
  TartanAirOptions options_;
  std::vector<Frame> frames_;
  long long skipped_few_points_ = 0;
  long long skipped_incomplete_ = 0;
};

// A frame list ("rgb gt sparse" lines, io/frame_list.h), e.g. FLSea; every frame needs all three files.
// The constructor checks every line's files exist, and reads the first kFramesCheckedAtStart frames in full:
// mistakes that concern every frame are errors there, in seconds, instead of a training run on misplaced points
// or an empty loss: points that fit no checked frame's points_frame, no checked frame with ground truth inside
// (gt_min_m, gt_max_m) (millimetres), and ground truth transposed against its image (that frame is unusable).
struct FrameListOptions {
  std::string root;                  // resolves relative paths ("" = the list's folder)
  ImageSize points_frame{240, 320};  // frame of text sparse files (FLSea: 240x320)
  SparseAugmentOptions sparse;
  double gt_min_m = 0.1;             // ground truth the loss can use: gt_min_m < d < gt_max_m (metres)
  double gt_max_m = 20.0;
  static constexpr size_t kFramesCheckedAtStart = 4;
  void Check() const;
};
class FrameListDataset : public Dataset {
 public:
  FrameListDataset(const std::string& list_path, const FrameListOptions& options = {});
  size_t Size() const override;
  TrainSample Get(size_t index, TrainRng& rng) const override;
  std::string Describe() const override;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

// `count` synthetic scenes; scene i has seed SeedFor("synthetic", base.seed + i) and is the same at every
// load; only the sparse augmentation varies with rng.
class SyntheticDataset : public Dataset {
 public:
  SyntheticDataset(const SyntheticSceneOptions& base, size_t count, const SparseAugmentOptions& sparse = {});
  size_t Size() const override { return count_; }
  TrainSample Get(size_t index, TrainRng& rng) const override;
  std::string Describe() const override;

 private:
  SyntheticSceneOptions base_;
  size_t count_;
  SparseAugmentOptions sparse_;
};

// One network-ready batch.
struct TrainBatch {
  at::Tensor image;       // [B, 3, H, W] float32, ImageNet-normalised at the network size (PreprocessImage)
  at::Tensor sparse_m;    // [B, 1, H, W] float32 sparse metric depth (0 = empty), rasterised at the network size
  at::Tensor gt_inverse;  // [B, 1, Hg, Wg] float32 ground-truth inverse depth (1/m) at full size, 0 where invalid
  at::Tensor gt_valid;    // [B, 1, Hg, Wg] bool: gt_min_m < d < gt_max_m
  std::vector<DepthMap> gt;       // the ground truth (metres) for metrics
  std::vector<std::string> ids;   // sample ids
  std::int64_t epoch = 0;
  std::int64_t batch_index = 0;   // optimiser step of the batch in its epoch
  int chunk = 0;                  // which chunk of that step's global batch (LoaderOptions)
};

// Sharding (data-parallel training and gradient accumulation): one optimiser step consumes a global batch of
// batch_size·chunks_per_step consecutive positions of the epoch order, cut into chunks_per_step chunks of
// batch_size; this loader yields the chunks first_chunk .. first_chunk + chunks_taken − 1 of every step, in that
// order. Chunk c of step b holds positions (b·chunks_per_step + c)·batch_size + i, i < batch_size, and every
// sample's augmentation seed is SampleSeed(seed, epoch, position), so the union of all ranks' chunks is the same
// global batch whatever the number of ranks or micro-batches. An epoch has
// floor(Size() / (batch_size·chunks_per_step)) steps. Defaults: one chunk, the whole batch.
struct LoaderOptions {
  int batch_size = 16;        // samples per loaded batch (one chunk)
  int chunks_per_step = 1;    // chunks in a step's global batch (world size x micro-batches)
  int first_chunk = 0;        // the first chunk this loader takes (rank x micro-batches)
  int chunks_taken = 1;       // chunks this loader takes per step (micro-batches)
  int num_workers = 2;        // loader threads (>= 1)
  int prefetch_batches = 4;   // at most this many finished batches wait in the queue (1..kMaxPrefetchBatches)
  bool shuffle = true;        // random order per epoch (false: index order)
  std::uint64_t seed = 0;     // order and augmentation seed
  PreprocessOptions preprocess;  // kFixed at the network size (SPADE: 336x448)
  double gt_min_m = 0.1;      // valid ground truth: gt_min_m < d < gt_max_m (metres)
  double gt_max_m = 20.0;
  void Check() const;
};

// The sample order of an epoch: a Fisher–Yates shuffle driven by (seed, epoch), or 0..n-1.
std::vector<size_t> EpochOrder(size_t n, std::uint64_t seed, std::int64_t epoch, bool shuffle);
// The seed of the sample at `position` of `epoch`.
std::uint64_t SampleSeed(std::uint64_t seed, std::int64_t epoch, std::int64_t position);
// floor(dataset_size / batch_size); throws when that is 0.
std::int64_t BatchesPerEpoch(size_t dataset_size, int batch_size);

// Builds one batch from samples (all ground truths must have one size; throws naming the ids otherwise).
TrainBatch MakeBatch(const std::vector<TrainSample>& samples, const LoaderOptions& options);

// Loads the chunks of steps first_batch .. BatchesPerEpoch(Size(), batch_size·chunks_per_step) − 1 of one epoch in
// order (chunks_taken per step), with num_workers threads working ahead (bounded by prefetch_batches). Next()
// rethrows a worker's exception. The destructor stops the workers.
class BatchLoader {
 public:
  BatchLoader(const Dataset& dataset, const LoaderOptions& options, std::int64_t epoch, std::int64_t first_batch = 0);
  ~BatchLoader();
  BatchLoader(const BatchLoader&) = delete;
  BatchLoader& operator=(const BatchLoader&) = delete;
  // The next batch; false at the end of the epoch.
  bool Next(TrainBatch* batch);
  std::int64_t NumBatches() const;  // batches Next() gives from the start of the epoch (steps x chunks_taken)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace spade
