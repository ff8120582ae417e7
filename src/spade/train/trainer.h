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
#include "spade/train/train_options.h"

namespace spade {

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
  std::function<void(const std::string& message)> on_message;  // what was loaded / resumed
  // What makes the run a smoke test only (a random-init or hashinit backbone), said once; unset: on_message.
  std::function<void(const std::string& message)> on_warning;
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
  std::int64_t total_steps() const;  // the step Run trains to: max_steps, or epochs x batches_per_epoch
  const TrainOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Draws the loss curves of metrics.jsonl (train loss and its running mean, validation loss) as a PNG.
void WriteLossPlot(const std::string& metrics_jsonl, const std::string& png_path);

}  // namespace spade
