// Fuzzes the safetensors header parser (length, JSON header, dtype/shape/offset checks, tiling).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "spade/checkpoint/safetensors_header.h"
#include "spade/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    spade::ParseSafetensorsHeader(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.safetensors");
  } catch (const spade::Error&) {
  }
  return 0;
}
