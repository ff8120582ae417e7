// False-colour pictures of depth and relative inverse depth (for humans; not a data format).
#pragma once

#include <cstdint>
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

// The colour marking values beyond one end of the colour range (clipped pixels), unlike any colour of `map` and
// unlike black (invalid): beyond the warm end (t > 1; nearer than the range) white for turbo, cyan for inferno
// (whose warm end is pale yellow); beyond the cold end (t < 0; farther) magenta for both.
void ColormapClipRgb(Colormap map, bool beyond_warm_end, std::uint8_t rgb[3]);

// How one end of a colour bar reads (ColourBarOptions).
enum class ColourBarEnd {
  kClosed,     // nothing lies beyond: the end is labelled with its value
  kClipped,    // values beyond are painted in ColormapClipRgb's colour: a cap of that colour, "< v" or "> v"
  kSaturated,  // values beyond are painted in the end's own colour: a cap of that colour, "< v" or "> v"
};

struct ColourBarOptions {
  Colormap colormap = Colormap::kTurbo;
  float warm_value = 1;  // the value at t = 1, drawn at the top
  float cold_value = 0;  // the value at t = 0, at the bottom (either may be the larger)
  ColourBarEnd warm_end = ColourBarEnd::kClosed;
  ColourBarEnd cold_end = ColourBarEnd::kClosed;
  std::string caption{};  // written upwards along the bar's right side, e.g. "depth (m)"; empty = none
  int min_width = 0;    // pixels; the bar is as wide as its labels need, and at least this
};

// `picture` (RGB) with a colour bar appended on the right, on black: the scale from the cold end (bottom) to the
// warm end (top) with tick labels in white at round values (1, 2 or 5 × 10^k) and at both ends, end caps as
// ColourBarOptions says, and the caption. Text size follows the picture's height (readable when the picture
// is scaled into a 300-pixel-high figure panel); the caption shrinks to fit the height.
ImageU8 AppendColourBar(const ImageU8& picture, const ColourBarOptions& options);

struct ColorizeOptions {
  Colormap colormap = Colormap::kTurbo;  // turbo (blue far → red near) or inferno (black far → yellow near)
  float min_value = 0.0f;       // fixed range lower end (metres for depth); used when max_value > min_value
  float max_value = 0.0f;       // fixed range upper end; 0 = automatic range from the percentiles below
  float low_percentile = 2.0f;  // automatic range: percentiles of the valid values, in % (util/statistics.h)
  float high_percentile = 98.0f;  // (an automatic range spans at least 1e-4 of its centre: a constant map is one
                                  // colour, not its float noise)
  bool colour_bar = false;      // append a colour bar with tick labels on the right (AppendColourBar)
  int colour_bar_width = 0;     // at least this many pixels added on the right; the bar widens to fit its labels
  // Valid values outside [low, high] take ColormapClipRgb's colours rather than the end colours, and the colour
  // bar gets caps of those colours at the ends where this happens; false: they take the end colours.
  bool mark_out_of_range = true;
  // Along the colour bar; empty: "depth (m)", "inverse depth (1/m): larger = nearer" or "relative inverse
  // depth: larger = nearer".
  std::string colour_bar_caption{};

  // Throws naming the bad field.
  void Check() const;
};

// The value range a picture used: [low, high] (metres for depth).
struct ColorRange {
  float low = 0;
  float high = 0;
  long long below_low = 0;   // valid pixels (points) below low: clipped, or in the end colour
  long long above_high = 0;  // valid pixels (points) above high
};

// Metric depth: t = (high − d)/(high − low), so near = warm; invalid pixels black; depths below low (t > 1) and
// above high (t < 0) in the clip colours (or clamped to the ends, see mark_out_of_range). The colour bar is in
// metres (caption "depth (m)"). Throws when no pixel is valid.
ImageU8 ColorizeDepth(const DepthMap& depth, const ColorizeOptions& options = {}, ColorRange* used = nullptr);

// Relative (unitless) or metric inverse depth: t = (v − low)/(high − low), larger = nearer = warm; non-finite
// values black; values beyond the range as for depth. The colour bar is unitless (1/m when map.metric), its
// caption says that larger is nearer. Throws when no value is finite.
ImageU8 ColorizeInverseDepth(const InverseDepthMap& map, const ColorizeOptions& options = {},
                             ColorRange* used = nullptr);

// Writes a colour picture as PNG atomically (WriteRgbImage); builds without OpenCV's image codecs write .ppm.
void WriteColorPng(const std::string& path, const ImageU8& image);
// Throws unless `path` has the extension WriteColorPng writes (checked before any work by the commands).
void CheckColorPicturePath(const std::string& path);

}  // namespace spade
