// One entry point for every checkpoint format, and strict loading of a state dict into a LibTorch module.
#pragma once

#include <string>
#include <vector>

#include "spade/checkpoint/safetensors.h"
#include "spade/checkpoint/state_dict.h"
#include "spade/checkpoint/torch_checkpoint.h"

namespace torch::nn {
class Module;
}

namespace spade {

struct CheckpointInfo {
  std::string format;                 // "torch-zip" or "safetensors"
  TorchCheckpointInfo torch;          // when format == "torch-zip"
  SafetensorsInfo safetensors;        // when format == "safetensors"
  bool mapped_from_hugging_face = false;  // Hugging Face Depth Anything names were mapped to the official ones
};

// Reads a checkpoint, choosing the format from the file's first bytes: "PK\3\4" (zip) → torch.save checkpoint;
// an 8-byte little-endian length followed by '{' → safetensors. A legacy (pre-1.6, non-zip) torch.save file or
// anything else is refused with an error naming the file (a folder: "is a directory"). Hugging Face Depth Anything names are mapped onto the
// official ones (MapHuggingFaceDepthAnythingToOfficial) when detected and map_hugging_face is set.
StateDict LoadStateDict(const std::string& path, CheckpointInfo* info = nullptr, bool map_hugging_face = true);

struct LoadOptions {
  // Only checkpoint keys starting with this prefix are used, with the prefix removed (e.g. "scale_map_learner."
  // to load the refinement network from a full SPADE checkpoint); "" uses every key.
  std::string strip_prefix;
  // Prepended to every used key after stripping (e.g. "module.").
  std::string add_prefix;
  // Model keys that may be absent from the checkpoint: exact names, or prefixes written with a trailing '*'.
  std::vector<std::string> allow_missing;
  // When false, missing and unexpected keys are tolerated (shape mismatches never are).
  bool strict = true;
  // Names the checkpoint in error messages (usually its path): "checkpoint <source> does not match ...".
  std::string source;
};

struct LoadReport {
  int64_t loaded = 0;                   // tensors copied into the module
  std::vector<std::string> missing;     // model keys with no value (allowed or strict == false)
  std::vector<std::string> unexpected;  // checkpoint keys the model lacks (strict == false)
};

// Copies dict's values into module's parameters and buffers (recursively, by their dotted names) under
// torch::NoGradGuard, converting dtype to the parameter's. On any mismatch throws ONE spade::Error listing every
// missing key, every unexpected key and every shape mismatch, e.g. "checkpoint X does not match the model:
// 2 missing keys (a, b), 1 unexpected (c), 1 shape mismatch (d: model 64x3x3x3, file 64x3x5x5)"; nothing is
// copied then.
LoadReport LoadStrict(torch::nn::Module& module, const StateDict& dict, const LoadOptions& options = {});

// "64x3x3x3"; "scalar" for a 0-d shape.
std::string ShapeString(const std::vector<int64_t>& shape);

}  // namespace spade
