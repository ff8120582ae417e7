#include "spade/checkpoint/state_dict.h"

#include <ATen/ATen.h>

#include <set>
#include <tuple>

#include "spade/util/check.h"

namespace spade {

const at::Tensor* StateDict::Find(const std::string& key) const {
  for (const auto& [k, t] : items)
    if (k == key) return &t;
  return nullptr;
}

at::Tensor* StateDict::Find(const std::string& key) {
  for (auto& [k, t] : items)
    if (k == key) return &t;
  return nullptr;
}

const at::Tensor& StateDict::At(const std::string& key) const {
  const at::Tensor* t = Find(key);
  SPADE_CHECK(t != nullptr, "state dict has no key '", key, "'");
  return *t;
}

void StateDict::Add(const std::string& key, const at::Tensor& tensor) {
  SPADE_CHECK(!Contains(key), "state dict already has key '", key, "'");
  items.emplace_back(key, tensor);
}

std::vector<std::string> StateDict::Keys() const {
  std::vector<std::string> keys;
  keys.reserve(items.size());
  for (const auto& item : items) keys.push_back(item.first);
  return keys;
}

bool SameView(const at::Tensor& a, const at::Tensor& b) {
  if (!a.defined() || !b.defined()) return false;
  return a.is_alias_of(b) && a.storage_offset() == b.storage_offset() && a.sizes() == b.sizes() &&
         a.strides() == b.strides() && a.scalar_type() == b.scalar_type();
}

int64_t CountFloatValues(const StateDict& dict) {
  // Identity of a view: (storage data pointer, offset, sizes, strides).
  std::set<std::tuple<const void*, int64_t, std::vector<int64_t>, std::vector<int64_t>>> seen;
  int64_t count = 0;
  for (const auto& [key, t] : dict.items) {
    if (!t.defined() || !at::isFloatingType(t.scalar_type())) continue;
    const void* storage = t.storage().data();
    auto id = std::make_tuple(storage, t.storage_offset(), t.sizes().vec(), t.strides().vec());
    if (storage != nullptr && !seen.insert(id).second) continue;
    count += t.numel();
  }
  return count;
}

}  // namespace spade
