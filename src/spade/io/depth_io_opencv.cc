// The OpenCV (PNG, TIFF) and OpenEXR codecs behind depth_io.cc.
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstring>
#include <exception>

#include "spade/config.h"
#include "spade/io/depth_io_internal.h"
#include "spade/io/image_header.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

#ifdef SPADE_HAVE_OPENEXR
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#endif

namespace spade::internal {
namespace {
// EXR headers are a few hundred bytes; one longer than this is refused as truncated.
constexpr size_t kMaxExrHeaderBytes = 1 << 20;
}  // namespace

RawDepth DecodeDepthImage(const std::string& path, const std::string& bytes) {
  CheckPngChunks(bytes, path);  // before libpng, which would print its own line
  const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat m = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  SPADE_CHECK(!m.empty(), path, ": not a readable image (unknown format, corrupt or truncated)");
  SPADE_CHECK(m.channels() == 1, path, ": depth image has ", m.channels(), " channels, need 1");
  const std::string kind = FileExtension(path) == ".png" ? "PNG" : "TIFF";
  RawDepth raw;
  raw.size = {m.rows, m.cols};
  switch (m.depth()) {
    case CV_16U: raw.integer = true; raw.format = "uint16 " + kind; break;
    case CV_32F: raw.format = "float32 " + kind; break;
    case CV_64F: raw.format = "float64 " + kind; break;
    case CV_8U:
      SPADE_THROW(path, ": 8-bit image is not a depth map (need 16-bit integer or float)");
    default:
      SPADE_THROW(path, ": unsupported depth image type ", cv::depthToString(m.depth()),
                  " (8-bit signed, 16-bit signed and 32-bit integer samples are not depth maps here); need uint16 or float");
  }
  cv::Mat f;
  m.convertTo(f, CV_32F);
  raw.values.resize(static_cast<size_t>(m.rows) * m.cols);
  for (int r = 0; r < f.rows; ++r) {
    std::memcpy(raw.values.data() + static_cast<size_t>(r) * f.cols, f.ptr<float>(r), sizeof(float) * f.cols);
  }
  return raw;
}

namespace {
void Encode(const std::string& path, const cv::Mat& m) {
  std::vector<uint8_t> encoded;
  SPADE_CHECK(cv::imencode(FileExtension(path), m, encoded), path, ": OpenCV could not encode the depth image");
  WriteBytesAtomically(path, std::string(encoded.begin(), encoded.end()));
}
}  // namespace

void WriteDepthImageFloat(const std::string& path, ImageSize size, const std::vector<float>& metres) {
  const cv::Mat m(size.height, size.width, CV_32FC1, const_cast<float*>(metres.data()));
  Encode(path, m);
}

void WriteDepthImageU16(const std::string& path, ImageSize size, const std::vector<uint16_t>& values) {
  const cv::Mat m(size.height, size.width, CV_16UC1, const_cast<uint16_t*>(values.data()));
  Encode(path, m);
}

#ifdef SPADE_HAVE_OPENEXR

RawDepth DecodeExrDepth(const std::string& path, const ImageReadOptions& limits) {
  // The header (attributes) comes first and is small; the pixels are not read here.
  const std::string prefix = ReadFilePrefix(path, kMaxExrHeaderBytes);
  SPADE_CHECK(!prefix.empty(), path, ": empty file, not an EXR file");
  ReadImageHeader(prefix, path, limits);
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i window = file.header().dataWindow();
    const int width = window.max.x - window.min.x + 1;
    const int height = window.max.y - window.min.y + 1;
    const Imf::ChannelList& channels = file.header().channels();
    std::string name;
    for (const char* preferred : {"Z", "Y", "R"}) {
      if (channels.findChannel(preferred) != nullptr) { name = preferred; break; }
    }
    std::string all;
    int count = 0;
    for (auto it = channels.begin(); it != channels.end(); ++it, ++count) all += std::string(count ? ", " : "") + it.name();
    if (name.empty() && count == 1) name = channels.begin().name();
    SPADE_CHECK(!name.empty(), path, ": EXR has no depth channel 'Z', 'Y' or 'R' (channels: ", all, ")");
    RawDepth raw;
    raw.size = {height, width};
    raw.values.assign(static_cast<size_t>(width) * height, 0.0f);
    raw.format = "EXR channel " + name;
    Imf::FrameBuffer frame;
    // The slice base is addressed with absolute data-window coordinates.
    char* base = reinterpret_cast<char*>(raw.values.data()) -
                 (static_cast<ptrdiff_t>(window.min.y) * width + window.min.x) * static_cast<ptrdiff_t>(sizeof(float));
    frame.insert(name.c_str(), Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * width));
    file.setFrameBuffer(frame);
    file.readPixels(window.min.y, window.max.y);
    return raw;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    SPADE_THROW(path, ": cannot read EXR (", e.what(), ")");
  }
}

void WriteExrDepth(const std::string& path, ImageSize size, const std::vector<float>& metres) {
  WriteFileAtomically(path, [&](const std::string& temp) {
    try {
      Imf::Header header(size.width, size.height);
      header.channels().insert("Z", Imf::Channel(Imf::FLOAT));
      Imf::OutputFile file(temp.c_str(), header);
      Imf::FrameBuffer frame;
      frame.insert("Z", Imf::Slice(Imf::FLOAT, const_cast<char*>(reinterpret_cast<const char*>(metres.data())),
                                   sizeof(float), sizeof(float) * size.width));
      file.setFrameBuffer(frame);
      file.writePixels(size.height);
    } catch (const std::exception& e) {
      SPADE_THROW(path, ": cannot write EXR (", e.what(), ")");
    }
  });
}

#else

RawDepth DecodeExrDepth(const std::string& path, const ImageReadOptions&) {
  SPADE_THROW(path, ": EXR depth needs a build with OpenEXR (SPADE_HAVE_OPENEXR); convert to .tiff, .npy or .pfm");
}
void WriteExrDepth(const std::string& path, ImageSize, const std::vector<float>&) {
  SPADE_THROW(path, ": EXR output needs a build with OpenEXR (SPADE_HAVE_OPENEXR)");
}

#endif

}  // namespace spade::internal
