// Training of SPADE's refinement network (SPEC.md §6): frozen Depth Anything V2 backbone, global alignment,
// scale map + joint bilateral filter, refinement net; loss on the full-size ground-truth inverse depth
// (prediction upsampled bilinearly, align_corners true); AdamW, gradient-norm clipping, step or one-cycle
// learning rate; validation with the eval metrics; atomic checkpoints that resume to the same result.
//
// One optimiser step (Trainer::TrainStep):
//   z, rn maps = DA V2(image)                (no grad; cached per sample id when cache_backbone)
//   z~ = GA(z, sparse);  ε~ = JBF(ε(z~, sparse), z~);  e^ = Net(z~, ε~, rn maps)
//   z^ = clamp(z~·e^, 1/12, 10);  L = SpadeLoss(up(z^), 1/d*, 0.1 < d* < 20)
//   zero grads → L.backward() → after_backward hook (data-parallel all-reduce) → clip ‖g‖ to 0.1 → AdamW step
//
// Learning rate at step s (epoch e = s / batches_per_epoch):
//   "paper":     lr for e < lr_drop_epoch, else lr_late (2e-4 for 6 epochs, then 5e-5)
//   "one-cycle": PyTorch OneCycleLR (cosine): from max_lr/div_factor up to max_lr over pct_start of the steps,
//                then down to max_lr/(div_factor·final_div_factor)
//   "constant":  lr
//
// Files in out_dir: checkpoint_last.pt (training state, see below), weights_last.pt / weights_final.pt (the
// refinement network alone under the authors' `scale_map_learner.*` keys, for `spade infer --weights` with the
// backbone given separately), metrics.jsonl (one JSON object per logged step and per validation),
// loss_curve.png, options.json (the resolved options).
// Checkpoint keys: `scale_map_learner.*` (parameters and buffers), `optimizer.<param key>.exp_avg`,
// `.exp_avg_sq`, `.step`, `trainer.step`, `trainer.epoch`, `trainer.batch_in_epoch`, `trainer.seed`,
// `trainer.batches_per_epoch`, `trainer.lr`, `trainer.world_size`, `trainer.torch_rng_state` (LibTorch's default CPU
// generator; rank 0's) and `trainer.torch_rng_state.<r>` for the other ranks of a data-parallel group.
//
// Data-parallel training (a Communicator, train/distributed.h): every rank holds a full replica; the initial
// weights are broadcast from rank 0; step b of an epoch takes positions [b·G, (b+1)·G) of the shared epoch order,
// G = batch_size·micro_batches·world size, rank r the chunks r·micro_batches .. (r+1)·micro_batches − 1 of
// batch_size each (LoaderOptions); the gradient is the mean over the ranks (all-reduce in after_backward, before
// clipping); BatchNorm uses each rank's batch statistics and the running statistics are averaged over the ranks
// after every step; only rank 0 writes files; a resume reads rank 0's checkpoint and broadcasts it.
// A W-rank run therefore equals a one-process run with micro_batches multiplied by W (same parameters up to
// float rounding; the BatchNorm running statistics differ: sequential versus averaged updates).
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "spade/nn/refinement.h"
#include "spade/train/dataset.h"
#include "spade/train/losses.h"

namespace spade {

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
  int num_workers = 2;                 // loader threads
  int prefetch_batches = 4;            // loader queue bound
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
  double grad_clip_norm = 0.1;         // global gradient-norm clip (<= 0: off)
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

// Reads a JSON (.json) or YAML (other extensions) config: every key optional, unknown keys are errors, values
// are type-checked; errors name the file and the field ("train.yaml: batch_size: expected an integer").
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

// The learning rate at `step` (0-based) of a run of total_steps with batches_per_epoch.
double LearningRateAt(const TrainOptions& options, std::int64_t step, std::int64_t batches_per_epoch,
                      std::int64_t total_steps);

struct StepStats {
  std::int64_t step = 0;  // steps done after this one
  std::int64_t epoch = 0;
  double loss = 0, rmse = 0, silog = 0, grad = 0;  // loss terms (scaled inverse depth units)
  double grad_norm = 0;   // before clipping
  double lr = 0;
  double seconds = 0;     // wall time of the step (loading excluded)
};

// Validation metrics (metres, over frames within metrics_range_m) of the network and the weight-free stage 2.
struct ValidationStats {
  std::int64_t step = 0;
  int frames = 0;
  double loss = 0;
  double mae = 0, rmse = 0, abs_rel = 0, silog = 0;          // refinement network
  double ga_mae = 0, ga_rmse = 0, ga_abs_rel = 0;            // global alignment only
  double jbf_mae = 0, jbf_rmse = 0, jbf_abs_rel = 0;         // GA + filtered scale map (no network)
};

struct TrainCallbacks {
  std::function<void(const StepStats&)> on_step;             // after every step (progress display)
  std::function<void(const ValidationStats&)> on_validation;
  std::function<void(const std::string& path)> on_checkpoint;
  // After backward, before clipping: e.g. all-reduce of every gradient for data-parallel training.
  std::function<void(std::vector<at::Tensor>& parameters)> after_backward;
  std::function<void(const std::string& message)> on_message;  // what was loaded / resumed, warnings
};

struct TrainResult {
  std::int64_t steps = 0;         // total steps done (including before a resume)
  std::int64_t resumed_from = 0;  // step of the checkpoint resumed from (0 = fresh)
  double final_loss = 0;
  ValidationStats last_validation;
  std::string weights_path;       // weights_final.pt
  std::string checkpoint_path;    // checkpoint_last.pt
  std::string plot_path;          // loss_curve.png
};

class Communicator;

class Trainer {
 public:
  // comm: the data-parallel group (null or world size 1: one process). Every rank constructs its Trainer with the
  // same options (checked at rendezvous, train/distributed.h).
  explicit Trainer(const TrainOptions& options, TrainCallbacks callbacks = {},
                   std::shared_ptr<Communicator> comm = nullptr);
  ~Trainer();
  Trainer(const Trainer&) = delete;
  Trainer& operator=(const Trainer&) = delete;

  // Trains to the end (epochs or max_steps), resuming first when options.resume. stop_after > 0 stops after
  // that many steps of this call without changing the schedule (as if the process had been killed there).
  TrainResult Run(std::int64_t stop_after = 0);
  // One optimiser step on a batch at the current step's learning rate.
  StepStats TrainStep(const TrainBatch& batch);
  // One optimiser step on micro-batches (gradient accumulation: the mean of their gradients). In a group every
  // rank calls it with its own chunks.
  StepStats TrainStep(const std::vector<TrainBatch>& micro_batches);
  ValidationStats Validate();
  // In a group both are collective (every rank calls them): SaveCheckpoint gathers the generator states and rank 0
  // writes; LoadCheckpoint has rank 0 read the file and broadcast weights, optimizer state, step and generators.
  void SaveCheckpoint(const std::string& path);
  void LoadCheckpoint(const std::string& path);
  // The refinement network's state under `scale_map_learner.*` keys, written with SaveTorchCheckpoint.
  void SaveWeights(const std::string& path);

  RefinementNetImpl& refinement();
  std::int64_t step() const;
  std::int64_t batches_per_epoch() const;
  const TrainOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Draws the loss curves of metrics.jsonl (train loss and its running mean, validation loss) as a PNG.
void WriteLossPlot(const std::string& metrics_jsonl, const std::string& png_path);

}  // namespace spade
