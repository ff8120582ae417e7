// safetensors files (Hugging Face): an 8-byte little-endian header length N, N bytes of JSON header
// {"name": {"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}, ..., "__metadata__": {str: str}},
// then the raw little-endian tensor bytes; offsets are relative to the first byte after the header.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "spade/checkpoint/safetensors_header.h"  // SafetensorsOptions, SafetensorsInfo
#include "spade/checkpoint/state_dict.h"

namespace spade {

// Reads every tensor, in data-offset order. Validates before building any tensor: N <= max_header_bytes and
// <= file size - 8, the header is a JSON object starting with '{', each entry has a known dtype (F32 F16 BF16
// F64 I64 I32 I16 I8 U8 BOOL), a non-negative shape and offsets inside the data region whose length equals
// numel * element size, and the tensors tile the data region exactly (no overlap, no gap, as the reference
// implementation requires). Throws spade::Error naming the file and the tensor.
StateDict ReadSafetensors(const std::string& path, SafetensorsInfo* info = nullptr,
                          const SafetensorsOptions& options = {});

// Writes dict (each tensor copied contiguously, in dict order; shared storages are written once per key, as
// safetensors has no aliasing) with optional metadata; the header is padded with spaces to a multiple of 8.
// Atomic: a failure leaves no partial file.
void SaveSafetensors(const std::string& path, const StateDict& dict,
                     const std::map<std::string, std::string>& metadata = {});

}  // namespace spade
