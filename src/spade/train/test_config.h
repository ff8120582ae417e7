// Test support for the train module's tests (header-only; not part of the library): the smallest complete
// training configuration.
#pragma once

#include <functional>
#include <string>

#include "spade/train/trainer.h"

namespace spade::testing {

// 42x56 network input, random-init backbone with cached outputs, a reduced refinement net (dims 16,16,32,32),
// synthetic scenes rendered at 42x56, constant lr 1e-3, no validation and no intermediate checkpoints. One
// LibTorch thread and one loader thread: on a loaded machine OpenMP's spinning threads made the tests 20x
// slower. `adjust` changes fields (batch size, scene count, ...) before the options are checked; out_dir is set.
inline TrainOptions TinyTrainOptions(const std::string& out_dir,
                                     const std::function<void(TrainOptions*)>& adjust = {}) {
  return ParseTrainOptions(R"(
backbone: random-init
network_size: [42, 56]
num_workers: 1
num_threads: 1
cache_backbone: true
lr_schedule: constant
lr: 1.0e-3
val_every: 0
checkpoint_every: 0
refinement:
  dims: [16, 16, 32, 32]
  heads: [1, 1, 2, 2]
  groups: [1, 1, 1, 1]
  embed_channels: 4
  dino_fused_channels: 8
  decoder_features: 8
  head_channels: 8
train_data: {type: synthetic, size: [42, 56]}
val_data: {type: none}
)",
                           true, "tiny.yaml", [&](TrainOptions* o) {
                             o->out_dir = out_dir;
                             if (adjust) adjust(o);
                           });
}

}  // namespace spade::testing
