// ReadRgbImage / WriteRgbImage for builds without OpenCV's image codecs (SPADE_WITH_OPENCV=OFF, or
// SPADE_WITH_OPENCV_IMGCODECS=OFF on a machine that carries only OpenCV's core libraries): binary PGM / PPM
// (pnm.h) only, so that every module still links and stereo pairs can still be read; other formats throw
// spade::Error naming the file and the way out. With the codecs, image_io.cc provides these instead.
#include "spade/config.h"
#ifndef SPADE_HAVE_OPENCV_IMGCODECS

#include <string>

#include "spade/io/image_io.h"
#include "spade/io/pnm.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {
constexpr const char* kNoCodecs = "this build has no OpenCV image codecs (SPADE_WITH_OPENCV_IMGCODECS=OFF or "
                                  "SPADE_WITH_OPENCV=OFF) and reads and writes only binary PGM / PPM";
}  // namespace

ImageU8 ReadRgbImage(const std::string& path, const ImageReadOptions& options) {
  const std::string bytes = ReadFileToString(path);
  // Refuses empty files and bad headers; names PNG, JPEG, ... for the message below.
  const ImageHeader header = ReadImageHeader(bytes, path, options);
  SPADE_CHECK(header.format == "PNM", path, ": is a ", header.format, " image: ", kNoCodecs,
              " (convert it first, e.g. `convert in.png out.ppm`)");
  return DecodePnmToRgb(bytes, path, options);
}

void CheckWritableImagePath(const std::string& path) {
  SPADE_CHECK(IsPnmExtension(path), path, ": ", kNoCodecs, " (.ppm, .pgm, .pnm)");
}

void WriteRgbImage(const std::string& path, const ImageU8& image, int /*jpeg_quality*/) {
  CheckWritableImagePath(path);
  WriteBytesAtomically(path, EncodePnm(image, path));
}

}  // namespace spade

#endif  // SPADE_HAVE_OPENCV_IMGCODECS
