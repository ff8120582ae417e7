// Fuzzes the image header parsers (PNG, JPEG, TIFF pages/tiles, BMP, PNM, WebP, EXR, PFM): whatever the bytes,
// ReadImageHeader returns a checked header or throws spade::Error, and never allocates from a declared size
// (run.sh sets -malloc_limit_mb, so such an allocation is reported as a crash).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "spade/io/image_header.h"
#include "spade/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  for (const int64_t limit : {spade::kDefaultMaxImagePixels, int64_t{4096}}) {
    spade::ImageReadOptions options;
    options.max_pixels = limit;
    try {
      const spade::ImageHeader h = spade::ReadImageHeader(bytes, "fuzz.img", options);
      // A returned header is within the limits it was checked against.
      if (h.width <= 0 || h.height <= 0 || h.width * h.height > limit) __builtin_trap();
    } catch (const spade::Error&) {
    }
  }
  return 0;
}
