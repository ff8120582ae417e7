// Every option of a training run, tensor-free: the structs, their checks and the YAML/JSON config parser
// (ParseTrainOptions), so that the parser can be fuzzed without LibTorch (fuzz/fuzz_train_config.cc).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "spade/core/image.h"
#include "spade/nn/refinement_options.h"

namespace spade {

// Limits of a training config, one source of truth for the checks, their messages, the parser and the loader.
// Data-loader threads: at most prefetch_batches of them build a batch at a time, so more than a few per core only
// cost thread stacks (100000 made thread creation fail after 45 s and 4 GB).
inline constexpr int kMaxNumWorkers = 256;
// Bytes of a config file (a real one is 1-3 KiB).
inline constexpr size_t kMaxConfigBytes = size_t{1} << 20;
// Finished batches waiting for the training step: each holds batch_size frames (a few MB per frame at
// 336x448), and more than a few only hold memory, up to a whole epoch's worth.
inline constexpr int kMaxPrefetchBatches = 64;
// A config nests 3 levels; deeper bracket nesting (or YAML aliases nesting deeper) would only exhaust the
// parsers' recursion.
inline constexpr int kMaxConfigNesting = 32;
// Values (scalars, lists and mappings) a config may hold once its YAML aliases are expanded: a real config has
// about 100, an 800-byte alias "billion laughs" 4e7 (4 GB).
inline constexpr std::int64_t kMaxConfigValues = 100000;

// Sparse-point augmentation of SPEC §6, applied in this order each time a sample is loaded:
// drop points deeper than max_depth_m, keep max_points random ones when there are more, then keep a random
// keep_fraction of those (floor, at least one point when any).
struct SparseAugmentOptions {
  double max_depth_m = 50.0;   // points deeper than this are dropped (metres)
  int max_points = 200;        // at most this many points are kept (random subset); 0 = no limit
  double keep_fraction = 0.9;  // each load keeps this random fraction, in (0, 1]
  void Check() const;
};

struct LossOptions {
  double inverse_scale = 100.0;  // multiplies ẑ and z* (1/m) before the losses (development code: 100)
  double rmse_weight = 1.0;      // weight of RMSE in the total
  double silog_weight = 1.0;     // weight of SiLog in the total
  double grad_weight = 0.5;      // weight of the multi-scale gradient loss in the total
  double silog_beta = 10.0;      // β, SiLog multiplier
  double silog_lambda = 0.85;    // λ, in [0, 1]: 0.85 paper, 0.15 development code
  int grad_scales = 3;           // K, number of scales of the gradient loss (>= 1)
  double sqrt_floor = 1e-8;      // lower clamp of every sqrt argument (keeps the gradient finite at 0)
  double log_floor = 1e-6;       // ẑ and z* are clamped at this (scaled units) before the log
  // Throws spade::Error naming the bad field.
  void Check() const;
};

// Where training samples come from.
struct DataOptions {
  std::string type = "synthetic";  // "synthetic", "tartanair", "list" (FLSea-style frame list), "none"
  std::string root;                // tartanair: folder of scenes; list: root of relative paths ("" = list folder)
  std::string list;                // list: the frame-list file
  int count = 64;                  // synthetic: number of scenes
  std::uint64_t seed = 1;          // synthetic: base scene seed
  ImageSize size{240, 320};        // synthetic: rendered size
  ImageSize points_frame{0, 0};    // frame of text sparse files (0x0 = 480x640 tartanair, 240x320 list)
  SparseAugmentOptions sparse;     // per-load point augmentation (drop > 50 m, 200 max, keep 90 %)
  int min_points = 150;            // tartanair: frames with fewer points are skipped
  void Check(const std::string& field) const;
};

struct OneCycleOptions {
  double max_lr = 2e-4;            // peak learning rate
  double pct_start = 0.3;          // fraction of the steps spent increasing
  double div_factor = 25.0;        // initial lr = max_lr / div_factor
  double final_div_factor = 1e4;   // final lr = initial lr / final_div_factor
};

struct TrainOptions {
  std::string out_dir = "runs/spade";  // output folder (created)
  std::uint64_t seed = 0;              // data order, augmentation and LibTorch's generator
  // Backbone weights: a DA V2 Small .pth (or a full SPADE checkpoint), "hashinit" (synthetic weights from
  // backbone_keys) or "random-init" (LibTorch's default initialisation, for smoke tests only). Required: no
  // silent default, since the last two make the relative depth meaningless.
  std::string backbone;
  // Key table for backbone "hashinit"; "" = $SPADE_SHARED_DIR/fixtures/dav2_vits_keys.tsv, else
  // ../shared/fixtures/dav2_vits_keys.tsv from the working folder.
  std::string backbone_keys;
  std::string init_weights;            // optional refinement start (`scale_map_learner.*` keys); "" = SPEC §5 init
  ImageSize network_size{336, 448};    // network input (multiples of 14)
  int epochs = 10;                     // epochs (paper: 10)
  std::int64_t max_steps = 0;          // > 0: stop after this many steps (the schedule still uses epochs)
  int batch_size = 16;                 // samples per forward pass and rank (paper: 16 in all)
  // Gradient accumulation: each optimiser step averages the gradients of this many forward/backward passes.
  // Global batch of a step = batch_size x micro_batches x world size.
  int micro_batches = 1;
  int num_workers = 2;                 // loader threads, 1..kMaxNumWorkers
  int prefetch_batches = 4;            // loader queue bound, 1..kMaxPrefetchBatches
  int num_threads = 0;                 // LibTorch intra-op threads (0 = its default)
  bool cache_backbone = false;         // keep each sample's backbone outputs in memory (frozen backbone)
  std::string lr_schedule = "paper";   // "paper", "one-cycle" or "constant"
  double lr = 2e-4;                    // paper/constant: first learning rate
  double lr_late = 5e-5;               // paper: learning rate from lr_drop_epoch on
  int lr_drop_epoch = 6;               // paper: epoch of the drop
  OneCycleOptions one_cycle;           // one-cycle schedule
  double weight_decay = 0.01;          // AdamW decoupled weight decay
  double adam_beta1 = 0.9;             // AdamW β1
  double adam_beta2 = 0.999;           // AdamW β2
  double adam_eps = 1e-8;              // AdamW ε
  double grad_clip_norm = 0.1;         // global gradient-norm clip (0: off; negative is an error)
  std::int64_t log_every = 1;          // metrics.jsonl line every N steps
  std::int64_t val_every = 500;        // validation every N steps (0 = only at the end)
  int val_max_frames = 32;             // validation frames (from the start of val_data)
  std::int64_t checkpoint_every = 500;  // checkpoint every N steps (0 = only at the end)
  double gt_min_m = 0.1;               // valid ground truth for the loss: gt_min_m < d < gt_max_m (m)
  double gt_max_m = 20.0;
  double metrics_range_m = 10.0;       // validation metrics range cap (m)
  LossOptions loss;                    // loss weights and settings
  RefinementOptions refinement;        // refinement architecture (input size follows network_size)
  DataOptions train_data;              // training set
  DataOptions val_data;                // validation set ("none" = no validation); default: 8 other synthetic scenes
  bool resume = false;                 // continue from out_dir/checkpoint_last.pt
  TrainOptions();
  // Throws spade::Error naming the bad field.
  void Check() const;
};

// Reads a JSON (.json) or YAML (other extensions) config: every key optional, unknown and duplicate keys are
// errors, values are type-checked; errors name the file and the field ("train.yaml: batch_size: expected an
// integer"). YAML aliases may expand to at most kMaxConfigValues values.
// `overrides` (e.g. command-line flags) is applied after reading and before the options are checked, so a flag
// can supply a value the file leaves out.
TrainOptions LoadTrainOptions(const std::string& path,
                              const std::function<void(TrainOptions*)>& overrides = {});
TrainOptions ParseTrainOptions(const std::string& text, bool yaml, const std::string& source = "config",
                               const std::function<void(TrainOptions*)>& overrides = {});
// The options as JSON text (options.json).
std::string TrainOptionsToJson(const TrainOptions& options);
// What must agree across a data-parallel group: the options JSON without the machine-local out_dir,
// num_workers, prefetch_batches and num_threads.
std::string GroupConfigJson(const TrainOptions& options);

// The learning rate at `step` (0-based) of a schedule of total_steps (epochs x batches_per_epoch: max_steps stops
// a run early without changing its schedule, so a short run is the start of the full one) with batches_per_epoch.
double LearningRateAt(const TrainOptions& options, std::int64_t step, std::int64_t batches_per_epoch,
                      std::int64_t total_steps);

}  // namespace spade
