// Fuzzes the .npy reader, its float conversion and the depth / float-map readers built on it.
#include <cstddef>
#include <cstdint>

#include "fuzz_util.h"
#include "spade/io/depth_io.h"
#include "spade/io/npy.h"
#include "spade/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = spade::fuzz::WriteInput(data, size, ".npy");
  try {
    const spade::NpyArray a = spade::ReadNpy(path);
    if (a.NumElements() <= (1 << 20)) a.ToFloat32();
  } catch (const spade::Error&) {
    return 0;
  }
  try {
    spade::ReadFloatMapNpy(path);
  } catch (const spade::Error&) {
  }
  try {
    spade::DepthReadOptions o;
    o.encoding = size % 2 ? spade::DepthEncoding::kAuto : spade::DepthEncoding::kMillimetresU16;
    spade::ReadDepth(path, o);
  } catch (const spade::Error&) {
  }
  return 0;
}
