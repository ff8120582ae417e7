// `spade relative`: Depth Anything V2 Small relative inverse depth for one image.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "spade/exe/cli.h"
#include "spade/exe/run_functions.h"
#include "spade/io/colorize.h"
#include "spade/io/depth_io.h"
#include "spade/io/image_io.h"
#include "spade/pipeline/relative_depth.h"
#include "spade/util/string_util.h"

namespace spade {

int RunRelative(int argc, char** argv) {
  CLI::App app{
      "Relative inverse depth (disparity-like: larger is nearer; unknown scale and shift, no unit) from Depth\n"
      "Anything V2 Small, written as float32 .npy (H x W) at the image's resolution."};
  RelativeDepthOptions options;
  options.preprocess.mode = PreprocessMode::kOfficial;
  std::string image_path, out, net_out, color, size, precision = "fp32";
  int input_size = options.preprocess.official_input_size;
  app.add_option("--image", image_path, "RGB image (PNG, JPEG, TIFF)")->required();
  app.add_option("--backbone", options.backbone_path,
                 "Depth Anything V2 Small checkpoint (.pth or Hugging Face .safetensors)")
      ->required();
  app.add_option("--out", out, "output .npy, float32 H x W at the image's resolution")->required();
  app.add_option("--input-size", input_size,
                 "official preprocessing: both sides >= this, multiples of 14, aspect kept (pixels)")
      ->capture_default_str();
  app.add_option("--size", size, "fixed network input HEIGHTxWIDTH instead (SPADE: 336x448), aspect not kept");
  app.add_option("--net-out", net_out, "also write the map at the network resolution (.npy)");
  app.add_option("--color", color,
                 "also write a colour view (PNG: inferno, bright = nearer, on the 2..98 % range, values beyond "
                 "it cyan (nearer) / magenta (farther); colour bar of the unitless values)");
  app.add_option("--device", options.device, "cpu, cuda or cuda:N")->capture_default_str();
  app.add_option("--precision", precision, "fp32, bf16, fp16 (CUDA)")->capture_default_str();
  app.add_option("--threads", options.num_threads,
                 "CPU threads for LibTorch, at most 1024 (0 = OMP_NUM_THREADS or all cores)")
      ->check(CpuThreadCount())
      ->capture_default_str();
  ImageReadOptions image_read;
  AddMaxImagePixelsOption(app, &image_read.max_pixels);
  SPADE_PARSE_COMMAND_LINE(app, argc, argv);

  options.preprocess.official_input_size = input_size;
  if (!size.empty()) {
    const auto hw = ParseHeightWidth(size, "--size");
    options.preprocess.mode = PreprocessMode::kFixed;
    options.preprocess.fixed_size = {hw.first, hw.second};
  }
  options.precision = ParsePrecision(precision);
  SPADE_CHECK(FileExtension(out) == ".npy", out, ": --out must be a .npy file");
  SPADE_CHECK(color.empty() || FileExtension(color) == ".png", color, ": --color must be a .png file");
  const ImageU8 rgb = ReadRgbImage(image_path, image_read);
  RelativeDepthEstimator estimator(options);
  const RelativeDepthResult result = estimator.Estimate(rgb);
  WriteInverseDepthNpy(out, result.at_image);
  std::printf("wrote %s (%s, network input %s)\n", out.c_str(), rgb.size.ToString().c_str(),
              result.network_size.ToString().c_str());
  if (!net_out.empty()) {
    WriteInverseDepthNpy(net_out, result.at_network);
    std::printf("wrote %s\n", net_out.c_str());
  }
  if (!color.empty()) {
    ColorizeOptions view;  // what --help promises: inferno on the 2..98 % range, with its colour bar
    view.colormap = Colormap::kInferno;
    view.low_percentile = 2;
    view.high_percentile = 98;
    view.colour_bar = true;
    WriteColorPng(color, ColorizeInverseDepth(result.at_image, view));
    std::printf("wrote %s\n", color.c_str());
  }
  return 0;
}

}  // namespace spade
