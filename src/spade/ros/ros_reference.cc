// spade_ros_reference: the library's own output for what the ROS tests publish, computed without ROS (the
// expected values of test/ros_node_test.py). Writes raw little-endian float32 files, NaN = invalid.
//
//   stereo:  --left L.png --right R.png --focal F --baseline B --cx CX --cy CY --doffs D
//            ComputeStereoSparse (default options, as the node) + DepthEstimator(weight_free) Estimate
//   sparse:  --image I.png --sparse S.png (16-bit, millimetres)
//            ReadSparsePoints (mm) + DepthEstimator(weight_free) Estimate
//   --out PREFIX: PREFIX.depth.f32, PREFIX.sigma.f32, PREFIX.left.rgb (the RGB bytes read; stereo: also
//   PREFIX.right.rgb), and "H W points" on stdout.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "spade/io/image_io.h"
#include "spade/io/sparse_io.h"
#include "spade/pipeline/depth_estimator.h"
#include "spade/stereo/stereo_sparse.h"

namespace {

void WriteRaw(const std::string& path, const void* data, size_t bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(static_cast<const char*>(data), static_cast<std::streamsize>(bytes));
  SPADE_CHECK(f.good(), "cannot write ", path);
}

void WriteMap(const std::string& path, const spade::DepthMap& map) {
  std::vector<float> v(map.depth_m.size(), std::numeric_limits<float>::quiet_NaN());
  for (size_t i = 0; i < v.size(); ++i) {
    if (map.valid[i]) v[i] = map.depth_m[i];
  }
  WriteRaw(path, v.data(), v.size() * sizeof(float));
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::map<std::string, std::string> a;
    for (int i = 1; i + 1 < argc; i += 2) {
      SPADE_CHECK(std::strncmp(argv[i], "--", 2) == 0, "expected --option value, got ", argv[i]);
      a[argv[i] + 2] = argv[i + 1];
    }
    SPADE_CHECK(a.count("out"), "--out PREFIX is required");
    const std::string out = a["out"];
    spade::DepthEstimatorOptions eo;
    eo.weight_free = true;
    spade::DepthEstimator estimator(eo);
    spade::ImageU8 image;
    spade::SparsePoints sparse;
    if (a.count("left")) {
      image = spade::ReadRgbImage(a["left"]);
      const spade::ImageU8 right = spade::ReadRgbImage(a["right"]);
      const spade::StereoCalibration c = spade::StereoCalibration::FromRectified(
          image.size, std::stod(a["focal"]), std::stod(a["baseline"]), std::stod(a["cx"]), std::stod(a["cy"]),
          std::stod(a["doffs"]));
      const spade::StereoRectifier rig(c);
      spade::StereoSparseResult s = spade::ComputeStereoSparse(image, right, rig);
      SPADE_CHECK(!s.too_few_matches, s.message);
      sparse = std::move(s.points);
      WriteRaw(out + ".right.rgb", right.data.data(), right.data.size());
    } else {
      image = spade::ReadRgbImage(a["image"]);
      spade::SparseReadOptions ro;
      ro.image.encoding = spade::DepthEncoding::kMillimetresU16;
      sparse = spade::ReadSparsePoints(a["sparse"], image.size, ro);
    }
    WriteRaw(out + ".left.rgb", image.data.data(), image.data.size());
    const spade::DepthEstimate e = estimator.Estimate(image, sparse);
    WriteMap(out + ".depth.f32", e.depth);
    WriteMap(out + ".sigma.f32", e.sigma);
    std::printf("%d %d %zu\n", e.depth.size.height, e.depth.size.width, sparse.size());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "spade_ros_reference: %s\n", e.what());
    return 1;
  }
}
