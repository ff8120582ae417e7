// The torch-free half of the torch.save reader: finds `<stem>/data.pkl`, runs the restricted unpickler, picks the
// state dict out of the top-level object and validates every tensor record against the archive — key types,
// duplicate keys after stripping "module.", views (offset, sizes, strides) inside their storage, and each storage
// entry holding numel × element size bytes (CRC-checked, bool bytes 0/1) — before any tensor is built.
// torch_checkpoint.cc turns the records into at::Tensor; the fuzz targets call this directly.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "spade/checkpoint/pickle.h"
#include "spade/io/zip_archive.h"

namespace spade {

struct TorchCheckpointInfo {
  std::string archive_prefix;               // "<stem>/", the folder of data.pkl inside the zip
  std::string version;                      // contents of <stem>/version, trimmed ("3")
  std::string structure;                    // "OrderedDict", "dict", "dict['model']" or "dict['state_dict']"
  std::vector<std::string> top_level_keys;  // keys of the wrapping dict when wrapped, else empty
  std::string stripped_prefix;              // "module." when it was removed from keys, else ""
  bool has_metadata = false;                // the OrderedDict carried a _metadata attribute (BUILD)
  int64_t num_storages = 0;                 // distinct storages in the archive
};

// One state-dict entry: its key ("module." stripped) and its strided view.
struct TorchTensorRecord {
  std::string key;
  std::shared_ptr<const PickleTensor> tensor;
};

// One distinct storage and its bytes (a view into the archive, valid while the ZipArchive lives); the entry
// holds at least numel × StorageElementSize(dtype) bytes.
struct TorchStorageRecord {
  std::shared_ptr<const PickleStorage> storage;
  std::string_view data;
};

struct TorchCheckpointRecords {
  std::vector<TorchTensorRecord> tensors;    // in state-dict order
  std::vector<TorchStorageRecord> storages;  // by storage key
  TorchCheckpointInfo info;
};

// Bytes per element of a PickleStorage dtype name ("float32" → 4); throws spade::Error on an unknown name.
size_t StorageElementSize(const std::string& dtype);

// Parses and validates the records of a torch.save archive (see the file comment). Throws spade::Error naming
// zip.name() on any problem.
TorchCheckpointRecords ReadTorchCheckpointRecords(const ZipArchive& zip, const UnpickleLimits& limits = {});

}  // namespace spade
