#include "spade/io/image_io.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <vector>

#include "spade/io/pnm.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

bool IsJpeg(const std::string& bytes) {
  return bytes.size() >= 3 && static_cast<unsigned char>(bytes[0]) == 0xff &&
         static_cast<unsigned char>(bytes[1]) == 0xd8 && static_cast<unsigned char>(bytes[2]) == 0xff;
}

// libjpeg decodes a cut-off JPEG with only a warning (grey bottom rows), so look for the end-of-image marker
// near the end (some writers append a few padding bytes after it).
bool JpegHasEndMarker(const std::string& bytes) {
  const size_t window = std::min<size_t>(bytes.size(), 1024);
  for (size_t i = bytes.size() - window; i + 1 < bytes.size(); ++i) {
    if (static_cast<unsigned char>(bytes[i]) == 0xff && static_cast<unsigned char>(bytes[i + 1]) == 0xd9) return true;
  }
  return false;
}

}  // namespace

ImageU8 ReadRgbImage(const std::string& path, const ImageReadOptions& options) {
  const std::string bytes = ReadFileToString(path);
  SPADE_CHECK(!bytes.empty(), path, ": empty file, not an image");
  const ImageHeader header = ReadImageHeader(bytes, path, options);
  SPADE_CHECK(header.format != "EXR" && header.format != "PFM", path, ": is a float ", header.format,
              " image, not a colour image (a depth map? give it as the sparse depth input: --sparse, points=)");
  // Binary PGM / PPM through the project's decoder in every build: it scales by the file's maxval (a 12-bit PGM
  // with maxval 4095 is full range), which OpenCV ignores for binary files.
  if (header.format == "PNM" && (bytes[1] == '5' || bytes[1] == '6')) return DecodePnmToRgb(bytes, path, options);
  const bool jpeg = IsJpeg(bytes);
  if (jpeg) SPADE_CHECK(JpegHasEndMarker(bytes), path, ": truncated JPEG (no end-of-image marker)");
  CheckPngChunks(bytes, path);
  const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  // JPEG through IMREAD_COLOR so EXIF orientation is applied; everything else unchanged so 16-bit and alpha
  // are handled here explicitly.
  cv::Mat m = cv::imdecode(buffer, jpeg ? cv::IMREAD_COLOR : cv::IMREAD_UNCHANGED);
  SPADE_CHECK(!m.empty(), path, ": not a readable image (", header.Describe(), ": corrupt or truncated)");
  const int depth = m.depth();
  SPADE_CHECK(depth == CV_8U || depth == CV_16U, path, ": is a ",
              depth == CV_32F || depth == CV_64F ? "float" : "non-8/16-bit", " image with ", m.channels(),
              " channel(s), not a colour image (a depth map? give it as the sparse depth input: --sparse, points=)");
  if (depth == CV_16U) m.convertTo(m, CV_8U, 255.0 / 65535.0);  // convertTo rounds and saturates
  // The conversion writes straight into the returned image: no third full-resolution copy.
  ImageU8 image({m.rows, m.cols}, 3);
  cv::Mat rgb(m.rows, m.cols, CV_8UC3, image.data.data());
  switch (m.channels()) {
    case 1: cv::cvtColor(m, rgb, cv::COLOR_GRAY2RGB); break;
    case 2: {  // grey + alpha
      cv::Mat grey;
      cv::extractChannel(m, grey, 0);
      cv::cvtColor(grey, rgb, cv::COLOR_GRAY2RGB);
      break;
    }
    case 3: cv::cvtColor(m, rgb, cv::COLOR_BGR2RGB); break;
    case 4: cv::cvtColor(m, rgb, cv::COLOR_BGRA2RGB); break;
    default: SPADE_THROW(path, ": unsupported image with ", m.channels(), " channels");
  }
  SPADE_CHECK(rgb.data == image.data.data(), path, ": internal error: colour conversion reallocated");
  return image;
}

void CheckWritableImagePath(const std::string& path) {
  if (IsPnmExtension(path)) return;
  const std::string ext = FileExtension(path);
  SPADE_CHECK(ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff", path,
              ": unknown image extension '", ext, "' for writing (use .png, .jpg, .jpeg, .tif, .tiff, .ppm or .pgm)");
}

void WriteRgbImage(const std::string& path, const ImageU8& image, int jpeg_quality) {
  if (IsPnmExtension(path)) {
    WriteBytesAtomically(path, EncodePnm(image, path));
    return;
  }
  CheckWritableImagePath(path);
  const std::string ext = FileExtension(path);
  SPADE_CHECK(image.channels == 3 || image.channels == 1, path, ": cannot write an image with ", image.channels,
              " channels (need 1 or 3)");
  SPADE_CHECK(!image.size.Empty() &&
                  image.data.size() == static_cast<size_t>(image.size.NumPixels()) * image.channels,
              path, ": cannot write an empty or inconsistent ", image.size.ToString(), " image");
  SPADE_CHECK(jpeg_quality >= 0 && jpeg_quality <= 100, path, ": jpeg_quality ", jpeg_quality,
              " is outside 0..100");
  const cv::Mat view(image.size.height, image.size.width, image.channels == 3 ? CV_8UC3 : CV_8UC1,
                     const_cast<uint8_t*>(image.data.data()));
  cv::Mat bgr;
  if (image.channels == 3) cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
  else bgr = view;
  std::vector<int> params;
  if (ext == ".jpg" || ext == ".jpeg") params = {cv::IMWRITE_JPEG_QUALITY, jpeg_quality};
  std::vector<uint8_t> encoded;
  SPADE_CHECK(cv::imencode(ext, bgr, encoded, params), path, ": OpenCV could not encode the image as ", ext);
  WriteBytesAtomically(path, std::string(encoded.begin(), encoded.end()));
}

}  // namespace spade
