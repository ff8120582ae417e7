// Binary netpbm images (PGM P5, PPM P6), decoded and encoded without any codec library: the colour format every
// build reads, OpenCV's image codecs or not (SPADE_WITH_OPENCV_IMGCODECS=OFF, e.g. a GPU machine that carries
// only OpenCV's core, imgproc, features2d and calib3d libraries).
#pragma once

#include <string>
#include <string_view>

#include "spade/core/image.h"
#include "spade/io/image_header.h"

namespace spade {

// Decodes a binary PGM (P5) or PPM (P6) held in `bytes` to 8-bit RGB (grey replicated to R = G = B). Samples
// are 1 byte when maxval < 256, else 2 bytes big-endian; each becomes round(v·255 / maxval), clamped to 255
// (the identity for maxval 255). The header is checked first (ParsePnmLayout: size limit options.max_pixels,
// pixel bytes present), so nothing is allocated for a header the file cannot back. Throws spade::Error naming
// `path` for ASCII or bitmap PNM (P1-P4), a sample above maxval, or a bad header.
ImageU8 DecodePnmToRgb(std::string_view bytes, const std::string& path, const ImageReadOptions& options = {});

// Encodes an 8-bit image as binary PPM (P6, 3 channels) or PGM (P5, 1 channel), maxval 255. `path` names the
// file in messages, and its extension must agree: .ppm takes 3 channels, .pgm 1, anything else (.pnm) either.
// Throws for another channel count, a mismatch or an inconsistent image.
std::string EncodePnm(const ImageU8& image, const std::string& path);

// True for the extensions WriteRgbImage writes as PNM: .ppm, .pgm, .pnm (case-insensitive).
bool IsPnmExtension(const std::string& path);

}  // namespace spade
