#include "spade/train/communicator.h"

#include <ATen/ATen.h>

#include "spade/util/check.h"

namespace spade {

namespace {

// Consecutive runs of tensors of one dtype, each at most bucket_bytes (a larger tensor forms its own bucket).
std::vector<std::vector<size_t>> Buckets(const std::vector<at::Tensor>& tensors, std::int64_t bucket_bytes) {
  std::vector<std::vector<size_t>> buckets;
  std::int64_t bytes = 0;
  for (size_t i = 0; i < tensors.size(); ++i) {
    const std::int64_t b = tensors[i].numel() * static_cast<std::int64_t>(tensors[i].element_size());
    const bool same_dtype = !buckets.empty() && tensors[buckets.back().front()].scalar_type() == tensors[i].scalar_type();
    if (buckets.empty() || !same_dtype || bytes + b > bucket_bytes) {
      buckets.emplace_back();
      bytes = 0;
    }
    buckets.back().push_back(i);
    bytes += b;
  }
  return buckets;
}

at::Tensor Flatten(const std::vector<at::Tensor>& tensors, const std::vector<size_t>& bucket) {
  std::vector<at::Tensor> flat;
  for (size_t i : bucket) flat.push_back(tensors[i].reshape({-1}));
  return at::cat(flat).contiguous();
}

void Unflatten(const at::Tensor& flat, std::vector<at::Tensor>& tensors, const std::vector<size_t>& bucket) {
  std::int64_t offset = 0;
  for (size_t i : bucket) {
    const std::int64_t n = tensors[i].numel();
    tensors[i].copy_(flat.narrow(0, offset, n).view(tensors[i].sizes()));
    offset += n;
  }
}

void ReduceMeanInPlace(Communicator& comm, std::vector<at::Tensor>& tensors, std::int64_t bucket_bytes) {
  for (const auto& bucket : Buckets(tensors, bucket_bytes)) {
    std::vector<at::Tensor> flat{Flatten(tensors, bucket)};
    comm.AllReduceSum(flat);
    flat[0].div_(comm.world_size());
    Unflatten(flat[0], tensors, bucket);
  }
}

}  // namespace

void AllReduceGradients(Communicator& comm, std::vector<at::Tensor>& parameters, std::int64_t bucket_bytes) {
  if (comm.world_size() <= 1) return;
  at::NoGradGuard no_grad;
  // Which parameters have a gradient on some rank (one small all-reduce): those without one anywhere stay
  // without, as in one process (AdamW then skips them, weight decay included).
  std::vector<at::Tensor> defined{at::zeros({static_cast<int64_t>(parameters.size())}, at::kInt)};
  for (size_t i = 0; i < parameters.size(); ++i)
    if (parameters[i].grad().defined()) defined[0][static_cast<int64_t>(i)] = 1;
  comm.AllReduceSum(defined);
  std::vector<at::Tensor> grads;
  for (size_t i = 0; i < parameters.size(); ++i) {
    at::Tensor& p = parameters[i];
    if (defined[0][static_cast<int64_t>(i)].item<int>() == 0) continue;
    if (!p.grad().defined()) p.mutable_grad() = at::zeros_like(p);
    SPADE_CHECK(p.grad().is_floating_point(), "AllReduceGradients: a gradient of dtype ", p.grad().scalar_type());
    grads.push_back(p.mutable_grad());
  }
  ReduceMeanInPlace(comm, grads, bucket_bytes);
}

void AllReduceMean(Communicator& comm, std::vector<at::Tensor>& tensors, std::int64_t bucket_bytes) {
  if (comm.world_size() <= 1) return;
  at::NoGradGuard no_grad;
  std::vector<at::Tensor> floats;
  for (at::Tensor& t : tensors)
    if (t.is_floating_point()) floats.push_back(t);
  ReduceMeanInPlace(comm, floats, bucket_bytes);
}

void BroadcastTensors(Communicator& comm, std::vector<at::Tensor>& tensors, int root, std::int64_t bucket_bytes) {
  if (comm.world_size() <= 1) return;
  at::NoGradGuard no_grad;
  for (const auto& bucket : Buckets(tensors, bucket_bytes)) {
    std::vector<at::Tensor> flat{Flatten(tensors, bucket)};
    comm.Broadcast(flat, root);
    Unflatten(flat[0], tensors, bucket);
  }
}

}  // namespace spade
