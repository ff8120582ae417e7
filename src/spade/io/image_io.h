// Colour image files (PNG, JPEG, TIFF and whatever else OpenCV decodes), as 8-bit RGB.
#pragma once

#include <string>

#include "spade/core/image.h"
#include "spade/io/image_header.h"

namespace spade {

// Reads an image as 8-bit RGB (HWC, R first). Conversions: grey → RGB (replicated), BGRA/grey+alpha → RGB
// (alpha dropped), 16-bit → 8-bit by value·255/65535 rounded (binary PGM / PPM: value·255/maxval, by pnm.h in
// every build); JPEG EXIF orientation is applied. FLSea's LZW TIFFs with horizontal predictor are supported.
// The header is checked before decoding (ReadImageHeader: size limit options.max_pixels, declared data that the
// file cannot hold), so a decompression bomb costs no memory. Throws spade::Error naming the file when it is missing, a folder, empty, truncated (JPEG without end
// marker, PNG/TIFF the decoder rejects), not an image, too large, or a float image (use ReadDepth for depth maps).
ImageU8 ReadRgbImage(const std::string& path, const ImageReadOptions& options = {});

// Writes an 8-bit image with 3 channels (RGB) or 1 channel (grey) atomically; the format follows the
// extension: .png, .jpg/.jpeg (quality jpeg_quality, 0..100), .tif/.tiff (LZW), .ppm / .pgm / .pnm (binary
// netpbm, pnm.h). Throws naming the file on an unknown extension, a bad image or a failed write. Builds without
// OpenCV's image codecs write only the netpbm formats.
void WriteRgbImage(const std::string& path, const ImageU8& image, int jpeg_quality = 95);

// Throws spade::Error naming `path` unless WriteRgbImage can write its extension in this build (with OpenCV's
// image codecs: .png .jpg .jpeg .tif .tiff .ppm .pgm .pnm; without: .ppm .pgm .pnm). Lets commands refuse an
// output name before any work.
void CheckWritableImagePath(const std::string& path);

}  // namespace spade
