// Fuzzes the frame-list and PLY readers; the first byte picks which.
#include <cstddef>
#include <cstdint>

#include "fuzz_util.h"
#include "spade/io/frame_list.h"
#include "spade/io/ply.h"
#include "spade/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const bool ply = data[0] & 1;
  const std::string path = spade::fuzz::WriteInput(data + 1, size - 1, ply ? ".ply" : ".txt");
  try {
    if (ply)
      spade::ReadPly(path);
    else
      spade::ReadFrameList(path, "/root");
  } catch (const spade::Error&) {
  }
  return 0;
}
