// False-colour pictures of depth and relative inverse depth (for humans; not a data format).
#pragma once

#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"

namespace spade {

enum class Colormap { kTurbo, kInferno };

// "turbo" or "inferno"; throws listing the choices otherwise.
Colormap ParseColormap(const std::string& name);

// The colour of t in [0, 1] (clamped), 8-bit RGB. Turbo: Google's degree-5 polynomial approximation of the
// turbo map (close in the middle, up to ~0.1 off at the very ends); inferno: a degree-6 polynomial fit of
// matplotlib's inferno (within a few 1/255).
void ColormapRgb(Colormap map, float t, std::uint8_t rgb[3]);

struct ColorizeOptions {
  Colormap colormap = Colormap::kTurbo;  // turbo (blue far → red near) or inferno (black far → yellow near)
  float min_value = 0.0f;       // fixed range lower end (metres for depth); used when max_value > min_value
  float max_value = 0.0f;       // fixed range upper end; 0 = automatic range from the percentiles below
  float low_percentile = 2.0f;  // automatic range: percentiles of the valid values, in % (util/statistics.h)
  float high_percentile = 98.0f;
  bool colour_bar = false;      // append a colour bar with tick labels on the right
  int colour_bar_width = 70;    // pixels added on the right when colour_bar is set

  // Throws naming the bad field.
  void Check() const;
};

// The value range a picture used: [low, high] (metres for depth).
struct ColorRange {
  float low = 0;
  float high = 0;
};

// Metric depth: t = (high − d)/(high − low) clamped to [0, 1], so near = warm; invalid pixels black. Colour
// bar ticks are labelled in metres ("2.5 m"). Throws when no pixel is valid.
ImageU8 ColorizeDepth(const DepthMap& depth, const ColorizeOptions& options = {}, ColorRange* used = nullptr);

// Relative (unitless) or metric inverse depth: t = (v − low)/(high − low), larger = nearer = warm; non-finite
// values black. Ticks are unitless (or "1/m" when map.metric). Throws when no value is finite.
ImageU8 ColorizeInverseDepth(const InverseDepthMap& map, const ColorizeOptions& options = {},
                             ColorRange* used = nullptr);

// Writes a colour picture as PNG atomically (WriteRgbImage).
void WriteColorPng(const std::string& path, const ImageU8& image);

}  // namespace spade
