#include "spade/checkpoint/torch_checkpoint.h"

#include <ATen/ATen.h>

#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <tuple>

#include "spade/checkpoint/dtype.h"
#include "spade/checkpoint/pickle.h"
#include "spade/checkpoint/zip_archive.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "storages are little-endian; a big-endian host needs swaps");

using Type = PickleValue::Type;

// The data.pkl entry: exactly one "<stem>/data.pkl".
const ZipEntry& FindDataPkl(const ZipArchive& zip) {
  const ZipEntry* found = nullptr;
  for (const ZipEntry& e : zip.entries()) {
    const std::string& n = e.name;
    if (!EndsWith(n, "/data.pkl")) continue;
    if (n.find('/') != n.size() - 9) continue;  // only the archive's top folder
    SPADE_CHECK(found == nullptr, zip.name(), ": two data.pkl entries ('", found->name, "', '", n, "')");
    found = &e;
  }
  if (found == nullptr) {
    std::string names;
    for (size_t i = 0; i < zip.entries().size() && i < 5; ++i) names += (i ? ", " : "") + zip.entries()[i].name;
    SPADE_THROW(zip.name(), ": zip archive has no <stem>/data.pkl entry, so it is not a torch.save checkpoint (",
                "entries: ", names.empty() ? "none" : names, ")");
  }
  return *found;
}

bool HasTensorValue(const PickleValue& dict) {
  for (const auto& kv : dict.entries)
    if (kv.second->type == Type::kTensor) return true;
  return false;
}

// Picks the state dict out of the top-level object.
const PickleValue& SelectStateDict(const PickleValue& root, const std::string& file, TorchCheckpointInfo& info) {
  SPADE_CHECK(root.type == Type::kDict, file, ": the checkpoint holds a ", root.TypeName(),
              ", not a state dict (dict of tensors)");
  if (root.entries.empty() || HasTensorValue(root)) {
    info.structure = root.ordered ? "OrderedDict" : "dict";
    info.has_metadata = root.state != nullptr;
    return root;
  }
  for (const auto& kv : root.entries)
    info.top_level_keys.push_back(kv.first->type == Type::kString ? kv.first->text : kv.first->TypeName());
  for (const char* wrapper : {"model", "state_dict"}) {
    PickleValuePtr inner = root.Get(wrapper);
    if (inner == nullptr) continue;
    SPADE_CHECK(inner->type == Type::kDict, file, ": '", wrapper, "' holds a ", inner->TypeName(),
                ", not a state dict");
    info.structure = StrCat("dict['", wrapper, "']");
    info.has_metadata = inner->state != nullptr;
    return *inner;
  }
  std::string keys;
  for (const auto& k : info.top_level_keys) keys += (keys.empty() ? "" : ", ") + k;
  SPADE_THROW(file, ": the top-level dict holds no tensors and no 'model' or 'state_dict' entry (keys: ", keys,
              ")");
}

// Checks that the view (offset, sizes, strides) stays inside a storage of `numel` elements.
void CheckView(const PickleTensor& t, const std::string& file, const std::string& key) {
  const int64_t numel_storage = t.storage->numel;
  SPADE_CHECK(t.storage_offset >= 0, file, ": tensor '", key, "' has negative storage offset ", t.storage_offset);
  __int128 last = t.storage_offset;
  __int128 count = 1;
  for (size_t d = 0; d < t.sizes.size(); ++d) {
    SPADE_CHECK(t.sizes[d] >= 0, file, ": tensor '", key, "' has negative size ", t.sizes[d], " in dimension ", d);
    SPADE_CHECK(t.strides[d] >= 0, file, ": tensor '", key, "' has negative stride ", t.strides[d]);
    count *= t.sizes[d];
    SPADE_CHECK(count <= (__int128{1} << 62), file, ": tensor '", key, "' is impossibly large");
    if (t.sizes[d] > 0) last += static_cast<__int128>(t.sizes[d] - 1) * t.strides[d];
  }
  if (count == 0) {
    SPADE_CHECK(t.storage_offset <= numel_storage, file, ": tensor '", key, "' starts past its storage");
    return;
  }
  SPADE_CHECK(last < numel_storage, file, ": tensor '", key, "' (offset ", t.storage_offset,
              ") reaches element ", static_cast<int64_t>(std::min<__int128>(last, INT64_MAX)),
              " of a storage of ", numel_storage, " elements");
}

}  // namespace

StateDict ReadTorchCheckpoint(const std::string& path, TorchCheckpointInfo* info_out) {
  TorchCheckpointInfo info;
  const ZipArchive zip = ZipArchive::Open(path);
  const ZipEntry& pkl = FindDataPkl(zip);
  info.archive_prefix = pkl.name.substr(0, pkl.name.size() - 8);
  if (const ZipEntry* v = zip.Find(info.archive_prefix + "version")) info.version = Trim(std::string(zip.Read(*v)));

  const PickleValuePtr root = Unpickle(zip.Read(pkl), path + " (" + pkl.name + ")");
  const PickleValue& dict = SelectStateDict(*root, path, info);

  // Keys and views first; everything is validated before any tensor is built.
  struct Item {
    std::string key;
    std::shared_ptr<const PickleTensor> tensor;
  };
  std::vector<Item> items;
  std::set<std::string> keys;
  for (const auto& [k, v] : dict.entries) {
    SPADE_CHECK(k->type == Type::kString, path, ": state dict key of type ", k->TypeName(), " (not a string)");
    std::string key = k->text;
    SPADE_CHECK(v->type == Type::kTensor, path, ": state dict value '", key, "' is a ", v->TypeName(),
                ", not a tensor");
    if (StartsWith(key, "module.")) {
      key = key.substr(7);
      info.stripped_prefix = "module.";
    }
    SPADE_CHECK(keys.insert(key).second, path, ": key '", key, "' appears twice after stripping 'module.'");
    CheckView(*v->tensor, path, key);
    items.push_back({key, v->tensor});
  }

  // Storage key → (description, 1-D tensor of its elements); entries are checked before any is copied.
  std::map<std::string, std::pair<const PickleStorage*, at::Tensor>> storages;
  for (const Item& item : items) {
    const PickleStorage& s = *item.tensor->storage;
    if (storages.count(s.key)) continue;
    const uint64_t bytes = static_cast<uint64_t>(s.numel) * c10::elementSize(ScalarTypeFromName(s.dtype));
    const std::string entry_name = info.archive_prefix + "data/" + s.key;
    const ZipEntry* entry = zip.Find(entry_name);
    SPADE_CHECK(entry != nullptr, path, ": storage '", s.key, "' of tensor '", item.key, "' has no entry '",
                entry_name, "'");
    SPADE_CHECK(entry->size >= bytes, path, ": storage entry '", entry_name, "' holds ", entry->size,
                " bytes, but ", s.numel, " ", s.dtype, " elements need ", bytes);
    storages[s.key] = {&s, at::Tensor()};
  }
  for (auto& [key, storage] : storages) {
    const PickleStorage& s = *storage.first;
    const std::string_view data = zip.Read(info.archive_prefix + "data/" + key);
    if (s.dtype == "bool") {
      const auto* b = reinterpret_cast<const unsigned char*>(data.data());
      for (int64_t i = 0; i < s.numel; ++i)
        SPADE_CHECK(b[i] <= 1, path, ": bool storage '", key, "' holds byte ", static_cast<int>(b[i]));
    }
    at::Tensor t = at::empty({s.numel}, at::TensorOptions().dtype(ScalarTypeFromName(s.dtype)));
    std::memcpy(t.data_ptr(), data.data(), static_cast<size_t>(t.nbytes()));
    storage.second = t;
  }
  info.num_storages = static_cast<int64_t>(storages.size());

  StateDict out;
  out.items.reserve(items.size());
  for (const Item& item : items) {
    const at::Tensor& storage = storages.at(item.tensor->storage->key).second;
    out.items.emplace_back(item.key,
                           storage.as_strided(item.tensor->sizes, item.tensor->strides, item.tensor->storage_offset));
  }
  if (info_out) *info_out = std::move(info);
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
