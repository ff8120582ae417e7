// Fuzzes the intrinsics readers (OpenCV / ROS YAML, JSON via YAML, K.txt); the first byte picks the extension.
#include <cstddef>
#include <cstdint>

#include "fuzz_util.h"
#include "spade/io/intrinsics_io.h"
#include "spade/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const char* exts[] = {".yaml", ".txt", ".json", ".yml"};
  const std::string path = spade::fuzz::WriteInput(data + 1, size - 1, exts[data[0] % 4]);
  try {
    spade::ReadIntrinsics(path);
  } catch (const spade::Error&) {
  }
  return 0;
}
