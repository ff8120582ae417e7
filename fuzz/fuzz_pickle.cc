// Fuzzes the restricted unpickler, then the state-dict record validation on the same pickle as the data.pkl of
// an archive with four 64-byte storages (data/0 .. data/3), so offsets, sizes and strides meet real entries.
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include "spade/checkpoint/pickle.h"
#include "spade/checkpoint/torch_records.h"
#include "spade/io/zip_archive.h"
#include "spade/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string pickle(reinterpret_cast<const char*>(data), size);
  try {
    spade::Unpickle(pickle, "fuzz.pkl");
  } catch (const spade::Error&) {
    return 0;  // the record path would fail the same way
  }
  try {
    std::ostringstream out;
    spade::ZipWriter writer(out);
    writer.Add("archive/data.pkl", pickle);
    for (int i = 0; i < 4; ++i) writer.Add("archive/data/" + std::to_string(i), std::string(64, '\x01'));
    writer.Finish();
    const spade::ZipArchive zip = spade::ZipArchive::FromBytes(out.str(), "fuzz.pth");
    spade::ReadTorchCheckpointRecords(zip);
  } catch (const spade::Error&) {
  }
  return 0;
}
