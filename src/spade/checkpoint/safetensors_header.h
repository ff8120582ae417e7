// The torch-free half of the safetensors reader: the 8-byte length, the JSON header and every check on it, so a
// hostile header is refused before any tensor is built (and can be fuzzed without LibTorch).
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace spade {

struct SafetensorsOptions {
  uint64_t max_header_bytes = 100ull << 20;  // header length bound (bytes); larger headers are refused
};

struct SafetensorsInfo {
  uint64_t header_length = 0;                   // N, bytes
  std::map<std::string, std::string> metadata;  // "__metadata__", empty when absent
};

// One tensor of the header.
struct SafetensorsEntry {
  std::string key;
  std::string dtype;           // "F32", "F16", "BF16", "F64", "I64", "I32", "I16", "I8", "U8" or "BOOL"
  std::vector<int64_t> shape;  // empty = 0-d
  uint64_t begin = 0, end = 0; // byte range, relative to the first byte after the header
};

struct SafetensorsHeader {
  SafetensorsInfo info;
  std::vector<SafetensorsEntry> entries;  // sorted by data offset; they tile the data region exactly
  uint64_t data_offset = 0;               // 8 + N: where the data region starts in the file
};

// Bytes per element of a safetensors dtype code ("F32" → 4), or 0 when the code is not supported.
size_t SafetensorsElementSize(const std::string& dtype);

// Parses and validates the header of a whole safetensors file held in `bytes` (checks in safetensors.h,
// ReadSafetensors; BOOL tensors must hold bytes 0/1). Throws spade::Error naming `path` and the tensor.
SafetensorsHeader ParseSafetensorsHeader(std::string_view bytes, const std::string& path,
                                         const SafetensorsOptions& options = {});

}  // namespace spade
