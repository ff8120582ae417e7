#include "spade/io/pnm.h"

#include <algorithm>
#include <cstdint>

#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

ImageU8 DecodePnmToRgb(std::string_view bytes, const std::string& path, const ImageReadOptions& options) {
  const PnmLayout layout = ParsePnmLayout(bytes, path, options);  // limits and data length before allocating
  SPADE_CHECK(layout.kind == '5' || layout.kind == '6', path, ": P", layout.kind,
              " (ASCII or bitmap) PNM is not supported here; binary PGM (P5) and PPM (P6) are");
  const ImageHeader& h = layout.header;
  const int channels = h.channels;
  const int bytes_per_sample = layout.max_value > 255 ? 2 : 1;
  // More bytes than the header's pixels: a header that under-declares the size (or a second image) would read
  // as a wrong picture; trailing whitespace is harmless.
  const uint64_t pixel_bytes = static_cast<uint64_t>(h.width) * h.height * h.channels * bytes_per_sample;
  const std::string_view rest = bytes.substr(std::min(bytes.size(), layout.data_offset + pixel_bytes));
  SPADE_CHECK(rest.find_first_not_of(" \t\r\n") == std::string_view::npos, path, ": holds ", rest.size(),
              " bytes after the ", h.width, "x", h.height, " pixels its header declares (a wrong header, or a "
              "second image): not read");
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data()) + layout.data_offset;
  const ImageSize size{static_cast<int>(h.height), static_cast<int>(h.width)};
  ImageU8 image(size, 3);
  const int64_t samples = size.NumPixels() * channels;
  const uint32_t maxval = static_cast<uint32_t>(layout.max_value);
  for (int64_t s = 0; s < samples; ++s) {
    const uint32_t v = bytes_per_sample == 1 ? data[s] : (uint32_t{data[2 * s]} << 8) | data[2 * s + 1];
    SPADE_CHECK(v <= maxval, path, ": PNM sample ", v, " at pixel ", s / channels, " exceeds the maximum value ",
                maxval);
    const auto out = static_cast<uint8_t>(maxval == 255 ? v : (v * 255 + maxval / 2) / maxval);
    if (channels == 3) {
      image.data[static_cast<size_t>(s)] = out;
    } else {
      std::fill_n(image.data.begin() + 3 * s, 3, out);
    }
  }
  return image;
}

std::string EncodePnm(const ImageU8& image, const std::string& path) {
  SPADE_CHECK(image.channels == 3 || image.channels == 1, path, ": cannot write a PNM image with ", image.channels,
              " channels (need 1 or 3)");
  const std::string ext = FileExtension(path);
  SPADE_CHECK(!(ext == ".pgm" && image.channels != 1) && !(ext == ".ppm" && image.channels != 3), path, ": a ", ext,
              " file holds ", ext == ".pgm" ? "1 channel (grey)" : "3 channels (RGB)", ", the image has ",
              image.channels, " (use .pnm for either)");
  SPADE_CHECK(!image.size.Empty() &&
                  image.data.size() == static_cast<size_t>(image.size.NumPixels()) * image.channels,
              path, ": cannot write an empty or inconsistent ", image.size.ToString(), " image");
  std::string bytes = std::string(image.channels == 3 ? "P6" : "P5") + "\n" + std::to_string(image.size.width) +
                      " " + std::to_string(image.size.height) + "\n255\n";
  bytes.append(reinterpret_cast<const char*>(image.data.data()), image.data.size());
  return bytes;
}

bool IsPnmExtension(const std::string& path) {
  const std::string ext = FileExtension(path);
  return ext == ".ppm" || ext == ".pgm" || ext == ".pnm";
}

}  // namespace spade
