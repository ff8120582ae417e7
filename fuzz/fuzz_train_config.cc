// Fuzzes the training config parser (YAML and JSON, train/train_options.h); the first byte picks the syntax.
#include <cstddef>
#include <cstdint>
#include <string>

#include "spade/train/train_options.h"
#include "spade/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    spade::ParseTrainOptions(text, /*yaml=*/(data[0] & 1) == 0, "fuzz input");
  } catch (const spade::Error&) {
  }
  return 0;
}
