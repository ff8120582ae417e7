// Fuzzes the zip reader and the torch.save record validation behind it (io/zip_archive, checkpoint/torch_records).
// Any exception other than spade::Error, or any sanitizer report, is a bug.
#include <cstddef>
#include <cstdint>
#include <string>

#include "spade/checkpoint/torch_records.h"
#include "spade/io/zip_archive.h"
#include "spade/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const spade::ZipArchive zip =
        spade::ZipArchive::FromBytes(std::string(reinterpret_cast<const char*>(data), size), "fuzz.pth");
    for (const spade::ZipEntry& e : zip.entries()) {
      try {
        zip.Read(e, /*verify_crc=*/e.name.size() % 2 == 0);
      } catch (const spade::Error&) {
      }
    }
    spade::ReadTorchCheckpointRecords(zip);
  } catch (const spade::Error&) {
  }
  return 0;
}
