// An ordered state dict: (key, tensor) pairs in file order, the common currency of every checkpoint reader and
// writer in this module. Keys that name the same parameter (aliases) hold tensors sharing one storage.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace spade {

struct StateDict {
  // (key, tensor) in file order; keys are unique.
  std::vector<std::pair<std::string, at::Tensor>> items;

  // The tensor stored under key, or nullptr when absent. Linear search: dicts hold a few hundred keys.
  const at::Tensor* Find(const std::string& key) const;
  at::Tensor* Find(const std::string& key);
  bool Contains(const std::string& key) const { return Find(key) != nullptr; }
  // The tensor under key; throws spade::Error naming the key when it is absent.
  const at::Tensor& At(const std::string& key) const;
  // Appends (key, tensor); throws spade::Error when key is already present.
  void Add(const std::string& key, const at::Tensor& tensor);
  std::vector<std::string> Keys() const;
  size_t size() const { return items.size(); }
  bool empty() const { return items.empty(); }
};

// Number of elements of the floating-point tensors of dict (the model's parameters and float buffers), counting
// each storage region once: an alias whose tensor covers the same bytes as an earlier key is not counted again.
int64_t CountFloatValues(const StateDict& dict);

// True when a and b view the same memory (same storage, offset, shape and strides).
bool SameView(const at::Tensor& a, const at::Tensor& b);

}  // namespace spade
