// Image headers read before any pixel is decoded, so that a file declaring a huge image (a decompression
// bomb, a corrupt or lying header) is refused before the decoder allocates for it.
//
// Formats: PNG (IHDR + IDAT lengths), JPEG (SOFn marker), TIFF (every IFD of a multi-page file; strips or
// tiles), BMP, binary PNM (P4/P5/P6), WebP (VP8/VP8L/VP8X), OpenEXR (dataWindow + channel list), PFM.
// Pure byte parsing: no codec library is involved, so the parsers are safe to fuzz (fuzz/).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace spade {

// Default for ImageReadOptions::max_pixels and every command's --max-image-pixels: 50 megapixels, above the
// largest camera frames in use on robots (4000x3000 = 12 MP, 8K = 33 MP), far below what exhausts a vehicle
// computer (a 50 MP RGB image is 150 MB decoded, 600 MB as float).
inline constexpr int64_t kDefaultMaxImagePixels = 50'000'000;
// The largest limit accepted (2^40 pixels), so that sizes derived from a checked header cannot overflow int64.
inline constexpr int64_t kMaxSupportedImagePixels = int64_t{1} << 40;

// How to raise the limit, for the refusals of a larger header: every interface's name for it ("raise it if the
// image is genuine: --max-image-pixels N on the command line, ImageReadOptions / DepthReadOptions::max_pixels in
// C++, max_pixels= in Python").
std::string MaxPixelsHint();

// Limits every image and depth-image reader applies to the declared header before decoding.
struct ImageReadOptions {
  int64_t max_pixels = kDefaultMaxImagePixels;  // width x height of the largest image (page, tile) accepted

  // Throws naming the bad field (max_pixels must be > 0).
  void Check() const;
};

struct ImageHeader {
  std::string format;     // "PNG", "JPEG", "TIFF", "BMP", "PNM", "WebP", "EXR", "PFM"
  int64_t width = 0;      // pixels, of the largest page for a multi-page TIFF
  int64_t height = 0;
  int channels = 0;       // samples per pixel (0 where the header does not say, e.g. WebP lossy: 3)
  int bits_per_sample = 0;
  int pages = 1;          // TIFF directories
  // Bytes of the decoded pixels: width·height·channels·ceil(bits/8), summed over pages.
  int64_t DecodedBytes() const;
  // "20000x20000 PNG, 3 channels of 8 bits".
  std::string Describe() const;
};

// The format of `bytes` from its signature: one of ImageHeader::format's values, or "" when unknown.
std::string DetectImageFormat(std::string_view bytes);

// Parses the header of an image file held in `bytes`, without decoding pixels, and checks it:
//   width, height > 0; width·height <= options.max_pixels (for every TIFF page and tile);
//   1 <= channels <= 16 and 1 <= bits_per_sample <= 64 where the header states them;
//   the data the header declares fits the file: for uncompressed layouts (BMP, PNM, PFM, TIFF without
//   compression) the pixel bytes must be present; for compressed ones the file must be able to hold the image
//   at the codec's maximum compression ratio (deflate 1032:1, so a 1 MB PNG cannot hold more than ~1 GB of
//   pixels), and strip/tile offsets must lie inside the file.
// Throws spade::Error naming `path`, the declared size and the limit ("declares 20000x20000 (400 MP), above
// the 50 MP limit (--max-image-pixels)"), or the field that lies. Unknown formats throw too: only formats with
// a header check reach a decoder.
ImageHeader ReadImageHeader(std::string_view bytes, const std::string& path, const ImageReadOptions& options = {});

// A PNM file's header as ReadImageHeader checks it, plus where its samples start: what a decoder needs.
struct PnmLayout {
  ImageHeader header;
  char kind = 0;          // '1'..'6': P1-P3 ASCII (bitmap, grey, colour), P4-P6 binary
  int max_value = 0;      // maxval, 1..65535 (1 for bitmaps); samples above 255 take 2 bytes, big-endian
  size_t data_offset = 0; // first byte of the samples (after the single whitespace that ends the header)
};
// Throws as ReadImageHeader does; also when `bytes` is not PNM.
PnmLayout ParsePnmLayout(std::string_view bytes, const std::string& path, const ImageReadOptions& options = {});

// The same for a file (read whole: PNG's data length is the sum of its chunks). For checking inputs before
// anything expensive (loading a model) happens; the readers check again when they decode.
ImageHeader ReadImageFileHeader(const std::string& path, const ImageReadOptions& options = {});

// For a PNG (else nothing): what libpng would stop on, found before it runs, whose default handler prints
// "libpng error: ..." on stderr beside the one-line error. Every chunk must fit the file, critical chunks (first
// letter upper case: IHDR, PLTE, IDAT, IEND) must match their CRC-32 (libpng only warns about ancillary ones),
// and IEND must come. Throws spade::Error naming the file, the chunk and its byte offset.
void CheckPngChunks(const std::string& bytes, const std::string& path);

}  // namespace spade
