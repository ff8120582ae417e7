// Fuzzes the CSV / whitespace-text sparse point reader; the first byte picks the extension and the frame.
#include <cstddef>
#include <cstdint>

#include "fuzz_util.h"
#include "spade/io/sparse_io.h"
#include "spade/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const char* exts[] = {".csv", ".txt", ".tsv", ".dat"};
  const std::string path = spade::fuzz::WriteInput(data + 1, size - 1, exts[data[0] % 4]);
  try {
    spade::SparseRejections rejections;
    spade::SparseReadReport report;
    spade::ImageSize frame{240, 320};
    if (data[0] & 4) frame = {1, 1};
    spade::ReadSparsePoints(path, frame, {}, &rejections, &report);
  } catch (const spade::Error&) {
  }
  return 0;
}
