// ReadRgbImage / WriteRgbImage for builds without OpenCV (SPADE_WITH_OPENCV=OFF, e.g. a GPU machine with only
// PyTorch): binary PPM (P6, 8-bit) only, so that every module still links; other formats throw spade::Error
// naming the file and saying that OpenCV is needed. With OpenCV, image_io.cc provides these instead.
#include "spade/config.h"
#ifndef SPADE_HAVE_OPENCV

#include <cctype>
#include <fstream>
#include <string>

#include "spade/io/image_io.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

bool IsPpm(const std::string& path) { return FileExtension(path) == ".ppm"; }

// Next header integer of a PNM file, skipping whitespace and '#' comments.
int ReadPnmInt(std::istream& in, const std::string& path) {
  int c = in.get();
  while (c != EOF && (std::isspace(c) || c == '#')) {
    if (c == '#') {
      while (c != EOF && c != '\n') c = in.get();
    }
    c = in.get();
  }
  SPADE_CHECK(c != EOF && std::isdigit(c), path, ": malformed PPM header");
  long value = 0;
  while (c != EOF && std::isdigit(c)) {
    value = value * 10 + (c - '0');
    SPADE_CHECK(value < (1 << 20), path, ": PPM header value too large");
    c = in.get();
  }
  return static_cast<int>(value);  // the single whitespace after the number has been consumed
}

}  // namespace

ImageU8 ReadRgbImage(const std::string& path, const ImageReadOptions& options) {
  SPADE_CHECK(IsPpm(path), path, ": this build has no OpenCV (SPADE_WITH_OPENCV=OFF) and reads only binary PPM (.ppm)");
  ReadImageHeader(ReadFileToString(path), path, options);  // size limit and data length before allocating
  std::ifstream in(path, std::ios::binary);
  SPADE_CHECK(in.good(), path, ": cannot open");
  char magic[2] = {0, 0};
  in.read(magic, 2);
  SPADE_CHECK(in.good() && magic[0] == 'P' && magic[1] == '6', path, ": not a binary PPM (P6)");
  const int width = ReadPnmInt(in, path), height = ReadPnmInt(in, path), maxval = ReadPnmInt(in, path);
  SPADE_CHECK(width > 0 && height > 0, path, ": bad PPM size ", width, "x", height);
  SPADE_CHECK(maxval == 255, path, ": only 8-bit PPM (maxval 255) is supported, got ", maxval);
  ImageU8 image(ImageSize{height, width}, 3);
  in.read(reinterpret_cast<char*>(image.data.data()), static_cast<std::streamsize>(image.data.size()));
  SPADE_CHECK(in.gcount() == static_cast<std::streamsize>(image.data.size()), path, ": truncated PPM (",
              in.gcount(), " of ", image.data.size(), " pixel bytes)");
  return image;
}

void WriteRgbImage(const std::string& path, const ImageU8& image, int /*jpeg_quality*/) {
  SPADE_CHECK(IsPpm(path), path, ": this build has no OpenCV (SPADE_WITH_OPENCV=OFF) and writes only binary PPM");
  SPADE_CHECK(image.channels == 3, path, ": PPM needs 3 channels, got ", image.channels);
  std::string bytes = "P6\n" + std::to_string(image.size.width) + " " + std::to_string(image.size.height) + "\n255\n";
  bytes.append(reinterpret_cast<const char*>(image.data.data()), image.data.size());
  WriteBytesAtomically(path, bytes);
}

}  // namespace spade

#endif  // SPADE_HAVE_OPENCV
