#include "spade/checkpoint/torch_checkpoint.h"

#include <ATen/ATen.h>

#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <tuple>

#include "spade/checkpoint/dtype.h"
#include "spade/checkpoint/pickle.h"
#include "spade/checkpoint/torch_records.h"
#include "spade/io/zip_archive.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "storages are little-endian; a big-endian host needs swaps");

}  // namespace

StateDict ReadTorchCheckpoint(const std::string& path, TorchCheckpointInfo* info_out) {
  const ZipArchive zip = ZipArchive::Open(path);
  // Everything is validated (torch_records.cc) before any tensor is built.
  TorchCheckpointRecords records = ReadTorchCheckpointRecords(zip);
  std::map<std::string, at::Tensor> storages;  // storage key → 1-D tensor of its elements
  for (const TorchStorageRecord& r : records.storages) {
    const PickleStorage& s = *r.storage;
    at::Tensor t = at::empty({s.numel}, at::TensorOptions().dtype(ScalarTypeFromName(s.dtype)));
    if (t.nbytes() > 0) std::memcpy(t.data_ptr(), r.data.data(), static_cast<size_t>(t.nbytes()));  // empty: null
    storages[s.key] = t;
  }
  StateDict out;
  out.items.reserve(records.tensors.size());
  for (const TorchTensorRecord& item : records.tensors) {
    const at::Tensor& storage = storages.at(item.tensor->storage->key);
    out.items.emplace_back(item.key,
                           storage.as_strided(item.tensor->sizes, item.tensor->strides, item.tensor->storage_offset));
  }
  if (info_out) *info_out = std::move(records.info);
  return out;
}

void SaveTorchCheckpoint(const std::string& path, const StateDict& dict) {
  // One archive storage per (memory, dtype): keys sharing memory stay shared for torch.load.
  struct Storage {
    std::string key;
    at::Tensor owner;  // a tensor holding the storage alive
    c10::ScalarType type;
    int64_t numel;
  };
  std::vector<Storage> storages;
  std::map<std::pair<const void*, int>, size_t> index;
  std::vector<std::pair<size_t, at::Tensor>> views;  // storage index, CPU tensor
  for (const auto& [key, t0] : dict.items) {
    SPADE_CHECK(t0.defined(), "SaveTorchCheckpoint ", path, ": tensor '", key, "' is undefined");
    const at::Tensor t = t0.device().is_cpu() ? t0 : t0.cpu();
    const c10::ScalarType type = t.scalar_type();
    ScalarTypeName(type);  // throws on an unsupported dtype
    const void* data = t.storage().data();
    const size_t elem = c10::elementSize(type);
    SPADE_CHECK(t.storage().nbytes() % elem == 0, "SaveTorchCheckpoint ", path, ": tensor '", key,
                "' has a storage of ", t.storage().nbytes(), " bytes, not a whole number of elements");
    const auto id = std::make_pair(data, static_cast<int>(type));
    auto it = data ? index.find(id) : index.end();
    size_t s;
    if (it == index.end()) {
      s = storages.size();
      storages.push_back({std::to_string(s), t, type, static_cast<int64_t>(t.storage().nbytes() / elem)});
      if (data) index[id] = s;
    } else {
      s = it->second;
    }
    views.emplace_back(s, t);
  }

  PickleWriter p;
  p.Global("collections", "OrderedDict");
  p.EmptyTuple();
  p.Reduce();
  for (size_t i = 0; i < dict.items.size(); ++i) {
    if (i % 1000 == 0) p.Mark();  // SETITEMS in batches of 1000, as Python's pickler does
    const at::Tensor& t = views[i].second;
    const Storage& s = storages[views[i].first];
    p.String(dict.items[i].first);
    p.Global("torch._utils", "_rebuild_tensor_v2");
    p.Mark();
    p.Mark();
    p.String("storage");
    static const std::map<c10::ScalarType, std::string> kStorageNames = {
        {c10::kFloat, "FloatStorage"}, {c10::kHalf, "HalfStorage"},   {c10::kBFloat16, "BFloat16Storage"},
        {c10::kDouble, "DoubleStorage"}, {c10::kLong, "LongStorage"}, {c10::kInt, "IntStorage"},
        {c10::kShort, "ShortStorage"}, {c10::kChar, "CharStorage"},   {c10::kByte, "ByteStorage"},
        {c10::kBool, "BoolStorage"}};
    p.Global("torch", kStorageNames.at(s.type));
    p.String(s.key);
    p.String("cpu");
    p.Int(s.numel);
    p.Tuple();
    p.BinPersId();
    p.Int(t.storage_offset());
    p.Mark();
    for (int64_t d : t.sizes()) p.Int(d);
    p.Tuple();
    p.Mark();
    for (int64_t d : t.strides()) p.Int(d);
    p.Tuple();
    p.Bool(false);
    p.Global("collections", "OrderedDict");
    p.EmptyTuple();
    p.Reduce();
    p.Tuple();
    p.Reduce();
    if (i % 1000 == 999 || i + 1 == dict.items.size()) p.SetItems();
  }
  const std::string pickle = p.Finish();

  WriteFileAtomically(path, [&](const std::string& temp_path) {
    std::ofstream out(temp_path, std::ios::binary | std::ios::trunc);
    SPADE_CHECK(out.good(), temp_path, ": cannot open for writing");
    ZipWriter zip(out);
    zip.Add("archive/data.pkl", pickle);
    for (const Storage& s : storages) {
      const auto* bytes = static_cast<const char*>(s.owner.storage().data());
      zip.Add("archive/data/" + s.key,
              std::string_view(bytes ? bytes : "", static_cast<size_t>(s.owner.storage().nbytes())));
    }
    zip.Add("archive/version", "3\n");
    zip.Finish();
    out.close();
    SPADE_CHECK(!out.fail(), temp_path, ": write failed");
  });
}

}  // namespace spade
