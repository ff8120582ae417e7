// Colour views for builds without OpenCV (SPADE_WITH_OPENCV=OFF): they throw spade::Error saying that OpenCV is
// needed (the colour bar is drawn and the PNG written with OpenCV), so that every module still links. With
// OpenCV, colorize.cc provides these instead.
#include "spade/config.h"
#ifndef SPADE_HAVE_OPENCV

#include "spade/io/colorize.h"
#include "spade/util/check.h"

namespace spade {

ImageU8 AppendColourBar(const ImageU8&, const ColourBarOptions&) {
  SPADE_THROW("colour bars need OpenCV (this build has SPADE_WITH_OPENCV=OFF)");
}

ImageU8 ColorizeDepth(const DepthMap&, const ColorizeOptions&, ColorRange*) {
  SPADE_THROW("colour views need OpenCV (this build has SPADE_WITH_OPENCV=OFF)");
}

ImageU8 ColorizeInverseDepth(const InverseDepthMap&, const ColorizeOptions&, ColorRange*) {
  SPADE_THROW("colour views need OpenCV (this build has SPADE_WITH_OPENCV=OFF)");
}

void WriteColorPng(const std::string& path, const ImageU8&) {
  SPADE_THROW(path, ": writing PNG needs OpenCV (this build has SPADE_WITH_OPENCV=OFF)");
}

}  // namespace spade

#endif  // SPADE_HAVE_OPENCV
