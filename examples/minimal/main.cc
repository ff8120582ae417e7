// A minimal program using the installed SPADE library: metric depth from one RGB image and sparse metric points.
//
//   spade_minimal BACKBONE|--weight-free [WEIGHTS|-] [IMAGE SPARSE.csv [HEIGHTxWIDTH]]
//
// BACKBONE: depth_anything_v2_vits.pth (Depth Anything V2 Small); WEIGHTS: the SPADE checkpoint, or "-" for none
// (stage 2 is then the weight-free filtered scale map). --weight-free: no networks and no weight files (the edge-
// aware completion of the points). HEIGHTxWIDTH: the frame the CSV's row/column refer to (FLSea: 240x320);
// default: the image's size. Without IMAGE the program makes a 120x160 test image and 25 points on a tilted
// plane, so it runs with no data at all.
#include <cstdio>
#include <exception>
#include <string>

#include "spade/config.h"  // what the installed package was built with
#include "spade/io/sparse_io.h"
#ifdef SPADE_HAVE_OPENCV  // the package was built with OpenCV (image codecs)
#include "spade/io/image_io.h"
#endif
#include "spade/pipeline/depth_estimator.h"
#include "spade/util/string_util.h"  // ParseHeightWidth

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s BACKBONE|--weight-free [WEIGHTS|-] [IMAGE SPARSE.csv [HEIGHTxWIDTH]]\n", argv[0]);
    return 1;
  }
  try {
    spade::DepthEstimatorOptions options;
    if (std::string(argv[1]) == "--weight-free") {
      options.weight_free = true;
    } else {
      options.backbone_path = argv[1];
      if (argc > 2 && std::string(argv[2]) != "-") options.weights_path = argv[2];
    }
    spade::DepthEstimator estimator(options);  // loads and checks the weights

    spade::ImageU8 image;
    spade::SparsePoints points;
    if (argc > 4) {
#ifdef SPADE_HAVE_OPENCV
      image = spade::ReadRgbImage(argv[3]);
#else
      throw spade::Error("this SPADE package was built without OpenCV: it cannot read images");
#endif
      // row,column,depth (metres) in the frame of argv[5] (e.g. FLSea's 240x320 CSVs), else in the image's
      spade::ImageSize frame = image.size;
      if (argc > 5) {
        const auto [height, width] = spade::ParseHeightWidth(argv[5], "HEIGHTxWIDTH");
        frame = {height, width};
      }
      points = spade::ReadSparsePoints(argv[4], frame);
    } else {
      image = spade::ImageU8(spade::ImageSize{120, 160}, 3);
      for (int r = 0; r < 120; ++r)
        for (int c = 0; c < 160; ++c)
          for (int ch = 0; ch < 3; ++ch) image.at(r, c, ch) = static_cast<std::uint8_t>((r + c * (ch + 1)) % 256);
      points.frame = image.size;
      for (int i = 0; i < 5; ++i)
        for (int j = 0; j < 5; ++j) {
          const float v = 12.0f + 24.0f * i, u = 16.0f + 32.0f * j;
          points.points.push_back({u, v, 2.0f + 0.01f * v});  // metres: a plane tilted along the rows
        }
    }

    const spade::DepthEstimate estimate = estimator.Estimate(image, points);
    for (const std::string& w : estimate.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    double sum = 0;
    long long n = 0;
    for (size_t i = 0; i < estimate.depth.depth_m.size(); ++i)
      if (estimate.depth.valid[i]) {
        sum += estimate.depth.depth_m[i];
        ++n;
      }
    std::printf("%s\nstage 2: %s; %lld valid pixels of %s, mean depth %.3f m; alignment used %lld points; %.1f ms\n",
                estimator.WeightsSummary().c_str(), spade::Stage2Description(estimate.stage2), n,
                estimate.depth.size.ToString().c_str(), n ? sum / n : 0.0, estimate.alignment.points_used,
                estimate.timings.total_ms);
    return n > 0 ? 0 : 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}
