#include "spade/core/intrinsics.h"

#include <cmath>

namespace spade {

void Intrinsics::Check() const {
  SPADE_CHECK(std::isfinite(fx) && fx > 0, "intrinsics: fx must be a positive number of pixels, got ", fx);
  SPADE_CHECK(std::isfinite(fy) && fy > 0, "intrinsics: fy must be a positive number of pixels, got ", fy);
  SPADE_CHECK(std::isfinite(cx), "intrinsics: cx is not finite");
  SPADE_CHECK(std::isfinite(cy), "intrinsics: cy is not finite");
  for (double d : distortion) SPADE_CHECK(std::isfinite(d), "intrinsics: distortion coefficient is not finite");
}

Intrinsics Intrinsics::ScaledTo(ImageSize target) const {
  SPADE_CHECK(!size.Empty(), "intrinsics: cannot rescale, the image size they refer to is unknown");
  SPADE_CHECK(!target.Empty(), "intrinsics: target size ", target.ToString(), " is empty");
  const double sx = static_cast<double>(target.width) / size.width;
  const double sy = static_cast<double>(target.height) / size.height;
  Intrinsics out = *this;
  out.fx = fx * sx;
  out.fy = fy * sy;
  out.cx = (cx + 0.5) * sx - 0.5;
  out.cy = (cy + 0.5) * sy - 0.5;
  out.size = target;
  return out;
}

}  // namespace spade
