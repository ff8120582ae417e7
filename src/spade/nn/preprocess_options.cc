#include "spade/nn/preprocess_options.h"

#include <algorithm>
#include <cmath>

#include "spade/util/check.h"

namespace spade {

void PreprocessOptions::Check() const {
  // Both sides at least this: beyond the fixed mode's largest square the ViT's attention needs tens of GB (5000
  // ran for hours at 4 GB and rising).
  SPADE_CHECK(official_input_size > 0 && official_input_size <= kMaxOfficialInputSize,
              "PreprocessOptions.official_input_size (--input-size) must be in 1..", kMaxOfficialInputSize, ", got ",
              official_input_size, "; Depth Anything's is 518");
  SPADE_CHECK(multiple_of > 0, "PreprocessOptions.multiple_of must be positive");
  SPADE_CHECK(official_max_side_factor >= 1, "PreprocessOptions.official_max_side_factor must be >= 1");
  CheckNetworkSize(fixed_size, "PreprocessOptions.fixed_size (--size / network_size)");
  for (double s : normalization.std) SPADE_CHECK(s > 0, "ImageNormalization.std must be positive");
}

void CheckNetworkSize(ImageSize size, const char* what) {
  SPADE_CHECK(!size.Empty(), what, " must be positive, got ", size.ToString());
  SPADE_CHECK(size.NumPixels() <= PreprocessOptions::kMaxFixedPixels, what, " ", size.ToString(), " has more than ",
              PreprocessOptions::kMaxFixedPixels, " pixels; SPADE's is ", PreprocessOptions{}.fixed_size.ToString());
}

namespace {

// Depth Anything's constrain_to_multiple_of with min_val: np.round (half to even), ceil when below the minimum.
int ConstrainToMultiple(double x, int multiple, int min_value) {
  int y = static_cast<int>(std::nearbyint(x / multiple)) * multiple;  // default rounding mode: half to even
  if (y < min_value) y = static_cast<int>(std::ceil(x / multiple)) * multiple;
  return y;
}

}  // namespace

ImageSize OfficialNetworkSize(ImageSize image, int input_size, int multiple_of) {
  SPADE_CHECK(!image.Empty(), "image is empty");
  const double scale = std::max(static_cast<double>(input_size) / image.height,
                                static_cast<double>(input_size) / image.width);
  return {ConstrainToMultiple(scale * image.height, multiple_of, input_size),
          ConstrainToMultiple(scale * image.width, multiple_of, input_size)};
}

ImageSize NetworkInputSize(ImageSize image, const PreprocessOptions& options) {
  if (options.mode != PreprocessMode::kOfficial) return options.fixed_size;
  SPADE_CHECK(!image.Empty(), "image is empty");
  // The longer side after the aspect-kept scaling, in double: in int it can overflow for extreme images.
  const double scale = std::max(static_cast<double>(options.official_input_size) / image.height,
                                static_cast<double>(options.official_input_size) / image.width);
  const double longer = scale * std::max(image.height, image.width);
  const long long longest = static_cast<long long>(options.official_max_side_factor) * options.official_input_size;
  SPADE_CHECK(longer <= longest, "a ", image.ToString(), " image would enter the network ", std::llround(longer),
              " pixels long (aspect kept, both sides >= ", options.official_input_size,
              "), beyond the longest side handled (", longest, " pixels): crop it, or use a fixed network size");
  const ImageSize size = OfficialNetworkSize(image, options.official_input_size, options.multiple_of);
  SPADE_CHECK(size.NumPixels() <= PreprocessOptions::kMaxFixedPixels, "a ", image.ToString(), " image would enter ",
              "the network at ", size.ToString(), " (aspect kept, both sides >= ", options.official_input_size, "), ",
              "more than the ", PreprocessOptions::kMaxFixedPixels, " pixels handled: lower --input-size");
  return size;
}

}  // namespace spade
