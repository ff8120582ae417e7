// PyTorch checkpoints (torch.save's zip format, PyTorch >= 1.6) without Python or torch::jit: the zip reader and
// the restricted pickle VM of this module turn `<stem>/data.pkl` + `<stem>/data/<n>` into a StateDict.
//
// Accepted top-level structures: a state dict (OrderedDict or dict of tensors), or a dict wrapping one under
// 'model' (preferred, as the SPADE / ZoeDepth trainer writes) or 'state_dict'. A leading "module." (DataParallel)
// is stripped from every key that has it. Keys that referenced one storage come out sharing memory.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "spade/checkpoint/state_dict.h"
#include "spade/checkpoint/torch_records.h"  // TorchCheckpointInfo

namespace spade {

// Reads a torch.save zip checkpoint. Throws spade::Error naming the file on: not a zip, a compressed or corrupt
// entry, a missing data.pkl / storage entry, a refused pickle global, a value that is not a tensor, a storage
// whose entry is shorter than numel * element size, a view (offset, sizes, strides) reaching outside its
// storage, duplicate keys after stripping "module.". Storages are checked before any tensor is built.
StateDict ReadTorchCheckpoint(const std::string& path, TorchCheckpointInfo* info = nullptr);

// Writes dict as torch.save would (zip of stored entries, 64-byte aligned data, `archive/data.pkl` a protocol-2
// pickle of an OrderedDict of _rebuild_tensor_v2 calls, `archive/data/<n>`, `archive/version` = "3"), so
// Python's torch.load reads it. Tensors sharing a storage (same dtype) are written as one storage. The write is
// atomic: a failure leaves no partial file. Supported dtypes: float32/16/64, bfloat16, int64/32/16/8, uint8, bool.
void SaveTorchCheckpoint(const std::string& path, const StateDict& dict);

}  // namespace spade
