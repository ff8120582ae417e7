// Fuzzes the PFM depth reader (header, endianness, truncation, bottom-to-top rows).
#include <cstddef>
#include <cstdint>

#include "fuzz_util.h"
#include "spade/io/depth_io.h"
#include "spade/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = spade::fuzz::WriteInput(data, size, ".pfm");
  try {
    spade::DepthReadReport report;
    spade::ReadDepth(path, {}, &report);
  } catch (const spade::Error&) {
  }
  return 0;
}
