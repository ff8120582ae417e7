#include "spade/io/ply.h"

#include <cstring>
#include <sstream>

#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {
constexpr size_t kRecordBytes = 3 * sizeof(float) + 3;
constexpr std::uint8_t kGrey = 200;
}  // namespace

long long WritePointCloudPly(const std::string& path, const DepthMap& depth, const Intrinsics& intrinsics,
                             const ImageU8* colour) {
  SPADE_CHECK(!depth.size.Empty(), path, ": cannot write a point cloud from an empty depth map");
  Intrinsics k = intrinsics;
  if (!k.size.Empty() && k.size != depth.size) k = k.ScaledTo(depth.size);
  k.Check();
  if (colour != nullptr) {
    SPADE_CHECK(colour->size == depth.size && colour->channels == 3, path, ": colour image ",
                colour->size.ToString(), "x", colour->channels, " does not match the ", depth.size.ToString(),
                " depth map (need RGB of the same size)");
  }
  std::string body;
  body.reserve(static_cast<size_t>(depth.NumValid()) * kRecordBytes);
  long long n = 0;
  for (int r = 0; r < depth.size.height; ++r) {
    for (int c = 0; c < depth.size.width; ++c) {
      if (!depth.IsValid(r, c)) continue;
      const double z = depth.at(r, c);
      const float xyz[3] = {static_cast<float>((c - k.cx) * z / k.fx), static_cast<float>((r - k.cy) * z / k.fy),
                            static_cast<float>(z)};
      char record[kRecordBytes];
      std::memcpy(record, xyz, sizeof(xyz));  // little-endian host
      for (int ch = 0; ch < 3; ++ch)
        record[12 + ch] = static_cast<char>(colour != nullptr ? colour->at(r, c, ch) : kGrey);
      body.append(record, kRecordBytes);
      ++n;
    }
  }
  SPADE_CHECK(n > 0, path, ": the depth map has no valid pixel, nothing to write");
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\ncomment spade point cloud, metres, OpenCV camera frame\n"
         << "element vertex " << n << "\nproperty float x\nproperty float y\nproperty float z\n"
         << "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  WriteBytesAtomically(path, header.str() + body);
  return n;
}

std::vector<PlyPoint> ReadPly(const std::string& path) {
  const std::string bytes = ReadFileToString(path);
  SPADE_CHECK(!bytes.empty(), path, ": empty file, not a PLY file");
  SPADE_CHECK(StartsWith(bytes, "ply\n") || StartsWith(bytes, "ply\r\n"), path, ": not a PLY file");
  const std::string end_marker = "end_header\n";
  const size_t end = bytes.find(end_marker);
  SPADE_CHECK(end != std::string::npos, path, ": truncated PLY header (no end_header)");
  std::istringstream header(bytes.substr(0, end));
  std::string line, properties;
  long long count = -1;
  bool binary_le = false;
  while (std::getline(header, line)) {
    const auto f = SplitWhitespace(line);
    if (f.empty()) continue;
    if (f[0] == "format") binary_le = f.size() >= 2 && f[1] == "binary_little_endian";
    if (f[0] == "element") {
      SPADE_CHECK(f.size() == 3 && f[1] == "vertex" && count < 0, path, ": only a single 'vertex' element is supported");
      count = ParseInt(f[2], path + ": vertex count");
    }
    if (f[0] == "property") properties += (properties.empty() ? "" : " ") + (f.size() == 3 ? f[1] + ":" + f[2] : line);
  }
  SPADE_CHECK(binary_le, path, ": only binary_little_endian PLY is supported");
  SPADE_CHECK(properties == "float:x float:y float:z uchar:red uchar:green uchar:blue", path,
              ": unsupported vertex layout '", properties, "' (need float x y z, uchar red green blue)");
  SPADE_CHECK(count >= 0, path, ": no vertex element");
  const size_t start = end + end_marker.size();
  const size_t expected = static_cast<size_t>(count) * kRecordBytes;
  SPADE_CHECK(bytes.size() - start >= expected, path, ": truncated data: expected ", expected, " bytes for ", count,
              " vertices, got ", bytes.size() - start);
  std::vector<PlyPoint> points(static_cast<size_t>(count));
  const char* p = bytes.data() + start;
  for (auto& q : points) {
    std::memcpy(&q.x, p, 4);
    std::memcpy(&q.y, p + 4, 4);
    std::memcpy(&q.z, p + 8, 4);
    q.red = static_cast<std::uint8_t>(p[12]);
    q.green = static_cast<std::uint8_t>(p[13]);
    q.blue = static_cast<std::uint8_t>(p[14]);
    p += kRecordBytes;
  }
  return points;
}

}  // namespace spade
