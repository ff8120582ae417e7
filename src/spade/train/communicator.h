// The collective operations data-parallel training needs, behind a small interface so the trainer stays free of
// c10d (train/distributed.h makes the c10d/Gloo implementation), and the gradient all-reduce it runs in the
// after_backward hook.
//
// Gradient all-reduce (AllReduceGradients), as PyTorch DDP's bucketed reducer does it:
//   buckets: consecutive parameters in registration order, each bucket <= bucket_bytes (a larger tensor alone)
//   per bucket: flat = cat(g_1.view(-1), ...);  allreduce(flat, SUM);  flat /= world_size;  copy back
// so every rank ends with the mean gradient g = (1/W) Σ_r g_r of the per-rank mean losses, before clipping.
// A parameter without a gradient on this rank but with one on another contributes zeros (and then has the mean
// gradient), so every rank builds the same buckets; one without a gradient on any rank keeps none (as in one
// process). Which is which costs one small all-reduce of a flag per parameter.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

namespace spade {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int world_size() const = 0;
  // Element-wise sum over the ranks, in place; every tensor contiguous, same shapes and dtypes on every rank.
  virtual void AllReduceSum(std::vector<at::Tensor>& tensors) = 0;
  // Overwrites the tensors with root's, in place.
  virtual void Broadcast(std::vector<at::Tensor>& tensors, int root) = 0;
  // Blocks until every rank got here.
  virtual void Barrier() = 0;
  // "rank 1 of 2 (gloo, 127.0.0.1:29500)".
  virtual std::string Describe() const = 0;
};

// PyTorch DDP's default bucket size (25 MiB).
constexpr std::int64_t kDefaultBucketBytes = 25 * 1024 * 1024;

// Mean gradient over the ranks (see the top of this file). parameters: float tensors, the same list in the same
// order on every rank.
void AllReduceGradients(Communicator& comm, std::vector<at::Tensor>& parameters,
                        std::int64_t bucket_bytes = kDefaultBucketBytes);

// Mean of tensors over the ranks, in place (floating-point tensors; others are left alone), in buckets as above.
void AllReduceMean(Communicator& comm, std::vector<at::Tensor>& tensors,
                   std::int64_t bucket_bytes = kDefaultBucketBytes);

// Root's values in every rank's tensors (flattened into buckets per dtype as above).
void BroadcastTensors(Communicator& comm, std::vector<at::Tensor>& tensors, int root = 0,
                      std::int64_t bucket_bytes = kDefaultBucketBytes);

}  // namespace spade
