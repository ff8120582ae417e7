// The C++ side of the Python module's parity tests and overhead measurement (tests/test_parity.py): the same
// DepthEstimator calls as the module, with the C++ readers, writing depth and sigma as .npy (NaN where invalid,
// as the module returns them) and timing repeated calls.
//
//   spade_py_reference --image I --sparse S [--sparse-frame HxW] --out-dir D
//                      (--weight-free | --hashinit TABLE) [--network-size HxW] [--threads N] [--repeat N]
//
// Prints "median_total_ms X median_wall_ms Y repeats N" (DepthEstimate::timings.total_ms and the wall clock of
// Estimate, medians over --repeat calls after the first).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <limits>
#include <string>
#include <vector>

#include "spade/io/depth_io.h"
#include "spade/io/image_io.h"
#include "spade/io/sparse_io.h"
#include "spade/pipeline/depth_estimator.h"
#include "spade/util/check.h"

namespace {

spade::ImageSize ParseSize(const std::string& text) {
  const size_t x = text.find('x');
  SPADE_CHECK(x != std::string::npos, "expected HxW, got ", text);
  return {std::stoi(text.substr(0, x)), std::stoi(text.substr(x + 1))};
}

void WriteWithNan(const std::string& path, const spade::DepthMap& map) {
  std::vector<float> values = map.depth_m;
  for (size_t i = 0; i < values.size(); ++i)
    if (!map.valid[i]) values[i] = std::numeric_limits<float>::quiet_NaN();
  spade::WriteFloatMapNpy(path, map.size, values);
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? 0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string image_path, sparse_path, out_dir;
    spade::ImageSize frame;
    spade::DepthEstimatorOptions options;
    int repeat = 1;
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&]() -> std::string {
        SPADE_CHECK(i + 1 < argc, a, " needs a value");
        return argv[++i];
      };
      if (a == "--image") image_path = value();
      else if (a == "--sparse") sparse_path = value();
      else if (a == "--sparse-frame") frame = ParseSize(value());
      else if (a == "--out-dir") out_dir = value();
      else if (a == "--weight-free") options.weight_free = true;
      else if (a == "--hashinit") options.hashinit_table = value();
      else if (a == "--network-size") options.preprocess.fixed_size = ParseSize(value());
      else if (a == "--threads") options.num_threads = std::stoi(value());
      else if (a == "--repeat") repeat = std::max(1, std::stoi(value()));
      else SPADE_THROW("unknown argument ", a);
    }
    SPADE_CHECK(!image_path.empty() && !sparse_path.empty() && !out_dir.empty(), "need --image, --sparse, --out-dir");
    const spade::ImageU8 image = spade::ReadRgbImage(image_path);
    const spade::SparsePoints points =
        spade::ReadSparsePoints(sparse_path, frame.Empty() ? image.size : frame);
    spade::DepthEstimator estimator(options);
    spade::DepthEstimate estimate = estimator.Estimate(image, points);
    WriteWithNan(out_dir + "/depth.npy", estimate.depth);
    WriteWithNan(out_dir + "/sigma.npy", estimate.sigma);
    std::vector<double> total, wall;
    for (int k = 0; k < repeat - 1; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      estimate = estimator.Estimate(image, points);
      wall.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      total.push_back(estimate.timings.total_ms);
    }
    if (total.empty()) total.push_back(estimate.timings.total_ms);
    std::printf("median_total_ms %.4f median_wall_ms %.4f repeats %zu\n", Median(total), Median(wall), wall.size());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "spade_py_reference: error: %s\n", e.what());
    return 2;
  }
}
