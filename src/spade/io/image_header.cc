#include "spade/io/image_header.h"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <limits>
#include <set>
#include <sstream>
#include <vector>

#include "spade/io/zip_archive.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

std::string MaxPixelsHint() {
  return "raise it if the image is genuine: --max-image-pixels N on the command line, ImageReadOptions / "
         "DepthReadOptions::max_pixels in C++, max_pixels= in Python";
}
namespace {

// Largest decoded/compressed ratios the codecs can reach; a file smaller than raw / ratio cannot hold the
// image its header declares. Deflate's is 1032:1 (258-byte matches coded in 2 bits); LZW's codes (12 bits)
// stand for at most 4096 bytes; PackBits repeats a byte at most 128 times per 2 bytes.
constexpr double kDeflateMaxRatio = 1032.0;
constexpr double kLzwMaxRatio = 4096.0 * 8.0 / 12.0;
constexpr double kPackBitsMaxRatio = 64.0;
// Slack for headers and rounding in the ratio checks, bytes.
constexpr int64_t kRatioSlackBytes = 4096;
constexpr int kMaxChannels = 16;
constexpr int kMaxBitsPerSample = 64;
constexpr int kMaxTiffPages = 4096;

// "400 MP", "1.2 MP", below 0.1 MP "3072 pixels" (double: a hostile header's product may not fit int64).
std::string Megapixels(double pixels) {
  if (pixels < 100'000) return std::to_string(static_cast<int64_t>(pixels)) + " pixels";
  std::ostringstream out;
  out.precision(pixels >= 10'000'000 ? 0 : 1);
  out << std::fixed << pixels / 1e6 << " MP";
  return out.str();
}

// Bounds-checked little/big-endian reads of `bytes`; a read past the end throws "truncated <format> header".
class ByteReader {
 public:
  ByteReader(std::string_view bytes, const std::string& path, const char* format, bool big_endian)
      : bytes_(bytes), path_(path), format_(format), big_endian_(big_endian) {}

  bool Has(uint64_t offset, uint64_t count) const {
    return offset <= bytes_.size() && count <= bytes_.size() - offset;
  }
  void Need(uint64_t offset, uint64_t count) const {
    SPADE_CHECK(Has(offset, count), path_, ": not a readable image (truncated ", format_, " header: needs ",
                offset + count, " bytes, the file has ", bytes_.size(), ")");
  }
  uint64_t Uint(uint64_t offset, int size) const {
    Need(offset, static_cast<uint64_t>(size));
    uint64_t v = 0;
    for (int i = 0; i < size; ++i) {
      const uint64_t b = static_cast<unsigned char>(bytes_[offset + i]);
      v |= big_endian_ ? b << (8 * (size - 1 - i)) : b << (8 * i);
    }
    return v;
  }
  uint64_t U8(uint64_t o) const { return Uint(o, 1); }
  uint64_t U16(uint64_t o) const { return Uint(o, 2); }
  uint64_t U32(uint64_t o) const { return Uint(o, 4); }
  uint64_t U64(uint64_t o) const { return Uint(o, 8); }
  int64_t I32(uint64_t o) const { return static_cast<int32_t>(static_cast<uint32_t>(U32(o))); }
  uint64_t size() const { return bytes_.size(); }
  std::string_view bytes() const { return bytes_; }

 private:
  std::string_view bytes_;
  const std::string& path_;
  const char* format_;
  bool big_endian_;
};

bool HasPrefix(std::string_view bytes, std::string_view prefix) {
  return bytes.size() >= prefix.size() && bytes.substr(0, prefix.size()) == prefix;
}

// Bytes of the decoded pixels of one plane of `width` x `height` samples of `bits` (rows padded to bytes).
int64_t RawBytes(int64_t width, int64_t height, int channels, int bits) {
  const int64_t row_bits = width * std::max(channels, 1) * std::max(bits, 1);
  return height * ((row_bits + 7) / 8);
}

// Refuses sizes that are not positive or above the limit, before anything else is computed from them.
void CheckDimensions(int64_t width, int64_t height, const std::string& path, const char* format,
                     const ImageReadOptions& options, const std::string& what = "") {
  SPADE_CHECK(width > 0 && height > 0, path, ": ", format, " header declares an invalid size ", width, "x", height,
              what, " (width and height must be positive)");
  // Images are int-sized (ImageSize); a side above that would wrap when the decoder narrows it.
  SPADE_CHECK(width <= std::numeric_limits<int>::max() && height <= std::numeric_limits<int>::max(), path, ": ",
              format, " header declares ", width, "x", height, what, ": a side above ",
              std::numeric_limits<int>::max(), " pixels is not supported");
  // Divided, not multiplied: with max_pixels up to 2^40 the product of two sides could overflow int64.
  SPADE_CHECK(width <= options.max_pixels / height, path, ": ", format, " header declares ", width, "x", height, what,
              " (", Megapixels(static_cast<double>(width) * static_cast<double>(height)), "), above the ",
              Megapixels(static_cast<double>(options.max_pixels)), " limit (", options.max_pixels, " pixels; ",
              MaxPixelsHint(), ")");
}

void CheckSamples(const ImageHeader& h, const std::string& path) {
  SPADE_CHECK(h.channels >= 1 && h.channels <= kMaxChannels, path, ": ", h.format, " header declares ", h.channels,
              " channels (at most ", kMaxChannels, " are accepted)");
  SPADE_CHECK(h.bits_per_sample >= 1 && h.bits_per_sample <= kMaxBitsPerSample, path, ": ", h.format,
              " header declares ", h.bits_per_sample, " bits per sample (1..", kMaxBitsPerSample, " are accepted)");
}

// A compressed stream of `data_bytes` cannot expand beyond data_bytes · max_ratio.
void CheckCompressedFits(int64_t raw_bytes, uint64_t data_bytes, double max_ratio, const std::string& path,
                         const ImageHeader& h, const char* what) {
  const double capacity = static_cast<double>(data_bytes) * max_ratio + static_cast<double>(kRatioSlackBytes);
  SPADE_CHECK(static_cast<double>(raw_bytes) <= capacity, path, ": ", h.format, " header declares ", h.width, "x",
              h.height, " (", raw_bytes, " bytes of pixels) but the file holds only ", data_bytes, " bytes of ", what,
              ", which cannot decode to more than ", static_cast<int64_t>(capacity),
              " bytes: a corrupt or malicious header");
}

void CheckUncompressedFits(int64_t raw_bytes, uint64_t data_bytes, const std::string& path, const ImageHeader& h) {
  SPADE_CHECK(static_cast<uint64_t>(raw_bytes) <= data_bytes, path, ": ", h.format, " header declares ", h.width,
              "x", h.height, " (", raw_bytes, " bytes of pixels) but the file holds only ", data_bytes,
              " bytes of pixel data (truncated file or lying header)");
}

ImageHeader ParsePng(std::string_view bytes, const std::string& path, const ImageReadOptions& options) {
  const ByteReader r(bytes, path, "PNG", /*big_endian=*/true);
  SPADE_CHECK(r.Has(8, 8) && bytes.substr(12, 4) == "IHDR", path,
              ": not a readable image (PNG without an IHDR header chunk)");
  SPADE_CHECK(r.U32(8) == 13, path, ": not a readable image (PNG IHDR chunk of ", r.U32(8), " bytes, need 13)");
  ImageHeader h;
  h.format = "PNG";
  h.width = static_cast<int64_t>(r.U32(16));
  h.height = static_cast<int64_t>(r.U32(20));
  h.bits_per_sample = static_cast<int>(r.U8(24));
  const int colour_type = static_cast<int>(r.U8(25));
  switch (colour_type) {
    case 0: h.channels = 1; break;  // grey
    case 2: h.channels = 3; break;  // RGB
    case 3: h.channels = 1; break;  // palette index (decoded to RGB)
    case 4: h.channels = 2; break;  // grey + alpha
    case 6: h.channels = 4; break;  // RGBA
    default: SPADE_THROW(path, ": not a readable image (PNG colour type ", colour_type, " is invalid)");
  }
  const int bits = h.bits_per_sample;
  SPADE_CHECK(bits == 1 || bits == 2 || bits == 4 || bits == 8 || bits == 16, path,
              ": not a readable image (PNG bit depth ", bits, " is invalid)");
  CheckDimensions(h.width, h.height, path, "PNG", options);
  // The pixels are the concatenated IDAT chunks; a chunk is length(4) type(4) data crc(4).
  uint64_t idat_bytes = 0, offset = 8;
  while (r.Has(offset, 12)) {
    const uint64_t length = r.U32(offset);
    const std::string_view type = bytes.substr(offset + 4, 4);
    if (type == "IDAT") idat_bytes += std::min<uint64_t>(length, r.size() - std::min(r.size(), offset + 8));
    if (type == "IEND" || length > r.size()) break;
    offset += 12 + length;
  }
  SPADE_CHECK(idat_bytes > 0, path, ": not a readable image (PNG without image data: no IDAT chunk)");
  // Each row carries one filter byte.
  CheckCompressedFits(RawBytes(h.width, h.height, h.channels, bits) + h.height, idat_bytes, kDeflateMaxRatio, path,
                      h, "compressed image data (IDAT)");
  return h;
}

bool IsJpegFrameMarker(unsigned m) {
  return m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
}

ImageHeader ParseJpeg(std::string_view bytes, const std::string& path, const ImageReadOptions& options) {
  const ByteReader r(bytes, path, "JPEG", /*big_endian=*/true);
  uint64_t offset = 2;
  while (true) {
    SPADE_CHECK(r.Has(offset, 2), path, ": not a readable image (JPEG ends before its frame header)");
    SPADE_CHECK(r.U8(offset) == 0xFF, path, ": not a readable image (JPEG marker expected at byte ", offset, ")");
    unsigned marker = static_cast<unsigned>(r.U8(offset + 1));
    while (marker == 0xFF) {  // fill bytes
      ++offset;
      marker = static_cast<unsigned>(r.U8(offset + 1));
    }
    offset += 2;
    if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;  // no length field
    SPADE_CHECK(marker != 0xDA && marker != 0xD9, path,
                ": not a readable image (JPEG without a frame header before its scan)");
    const uint64_t length = r.U16(offset);
    SPADE_CHECK(length >= 2, path, ": not a readable image (JPEG segment length ", length, " is invalid)");
    if (IsJpegFrameMarker(marker)) {
      ImageHeader h;
      h.format = "JPEG";
      h.bits_per_sample = static_cast<int>(r.U8(offset + 2));
      h.height = static_cast<int64_t>(r.U16(offset + 3));
      h.width = static_cast<int64_t>(r.U16(offset + 5));
      h.channels = static_cast<int>(r.U8(offset + 7));
      SPADE_CHECK(h.height != 0, path, ": JPEG with height 0 (defined later by a DNL marker) is not supported");
      CheckDimensions(h.width, h.height, path, "JPEG", options);
      CheckSamples(h, path);
      // Huffman-coded JPEG spends at least one bit on each 8x8 block of the first component (its DC
      // coefficient), so the file must hold ceil(w/8)·ceil(h/8) bits. Arithmetic coding (SOF9..SOF15) can go
      // below that and is only checked against the pixel limit.
      const bool huffman = marker <= 0xC7;
      if (huffman) {
        const int64_t blocks = ((h.width + 7) / 8) * ((h.height + 7) / 8);
        const uint64_t needed = static_cast<uint64_t>((blocks + 7) / 8);
        SPADE_CHECK(r.size() >= needed, path, ": JPEG header declares ", h.width, "x", h.height,
                    " but the file's ", r.size(), " bytes cannot hold that many 8x8 blocks (", needed,
                    " bytes needed at least): a corrupt or malicious header");
      }
      return h;
    }
    offset += length;
  }
}

// TIFF and BigTIFF (every page, strips or tiles).
class TiffParser {
 public:
  TiffParser(std::string_view bytes, const std::string& path, const ImageReadOptions& options)
      : path_(path), options_(options), r_(bytes, path, "TIFF", bytes[0] == 'M') {}

  ImageHeader Parse() {
    const uint64_t version = r_.U16(2);
    big_ = version == 43;
    SPADE_CHECK(version == 42 || version == 43, path_, ": not a readable image (TIFF version ", version, ")");
    uint64_t ifd = big_ ? r_.U64(8) : r_.U32(4);
    if (big_) SPADE_CHECK(r_.U16(4) == 8, path_, ": not a readable image (BigTIFF offset size ", r_.U16(4), ")");
    ImageHeader h;
    h.format = "TIFF";
    h.pages = 0;
    std::set<uint64_t> seen;
    while (ifd != 0) {
      SPADE_CHECK(seen.insert(ifd).second, path_, ": not a readable image (TIFF directories form a loop)");
      SPADE_CHECK(h.pages < kMaxTiffPages, path_, ": TIFF has more than ", kMaxTiffPages, " pages");
      ifd = ParsePage(ifd, h.pages, &h);
      ++h.pages;
    }
    SPADE_CHECK(h.pages > 0, path_, ": not a readable image (TIFF without an image directory)");
    return h;
  }

 private:
  struct Entry {
    uint64_t type = 0, count = 0, value_offset = 0;  // value_offset: where the values are
  };

  static int TypeSize(uint64_t type) {
    switch (type) {
      case 1: case 2: case 6: case 7: return 1;
      case 3: case 8: return 2;
      case 4: case 9: case 11: case 13: return 4;
      case 5: case 10: case 12: case 16: case 17: case 18: return 8;
      default: return 0;
    }
  }

  uint64_t Value(const Entry& e, uint64_t i) const {
    const int size = TypeSize(e.type);
    SPADE_CHECK(size == 1 || size == 2 || size == 4 || (size == 8 && (e.type >= 16)), path_,
                ": not a readable image (TIFF field of type ", e.type, " where an integer is needed)");
    return r_.Uint(e.value_offset + i * static_cast<uint64_t>(size), size);
  }

  // Parses one directory into *h (keeping the largest page), returns the next directory's offset.
  uint64_t ParsePage(uint64_t ifd, int page, ImageHeader* h) {
    const uint64_t count = big_ ? r_.U64(ifd) : r_.U16(ifd);
    const uint64_t entry_size = big_ ? 20 : 12, first = ifd + (big_ ? 8 : 2);
    SPADE_CHECK(count <= r_.size() / entry_size, path_, ": not a readable image (TIFF directory of ", count,
                " entries in a ", r_.size(), "-byte file)");
    r_.Need(first, count * entry_size + (big_ ? 8 : 4));
    std::vector<std::pair<uint64_t, Entry>> entries;
    for (uint64_t i = 0; i < count; ++i) {
      const uint64_t o = first + i * entry_size;
      Entry e;
      e.type = r_.U16(o + 2);
      e.count = big_ ? r_.U64(o + 4) : r_.U32(o + 4);
      const uint64_t field = o + (big_ ? 12 : 8);
      const int size = TypeSize(e.type);
      const uint64_t inline_bytes = big_ ? 8 : 4;
      if (size == 0) continue;  // unknown type: skipped, as readers must
      SPADE_CHECK(e.count <= r_.size() / static_cast<uint64_t>(size), path_, ": not a readable image (TIFF tag ",
                  r_.U16(o), " declares ", e.count, " values in a ", r_.size(), "-byte file)");
      e.value_offset = e.count * size <= inline_bytes ? field : (big_ ? r_.U64(field) : r_.U32(field));
      r_.Need(e.value_offset, e.count * size);
      entries.emplace_back(r_.U16(o), e);
    }
    auto find = [&](uint64_t tag) -> const Entry* {
      for (const auto& [t, e] : entries) {
        if (t == tag && e.count > 0) return &e;
      }
      return nullptr;
    };
    auto scalar = [&](uint64_t tag, uint64_t fallback) { const Entry* e = find(tag); return e ? Value(*e, 0) : fallback; };
    const std::string page_name = page > 0 ? " on page " + std::to_string(page + 1) : "";
    SPADE_CHECK(find(256) && find(257), path_, ": not a readable image (TIFF page ", page + 1,
                " without ImageWidth/ImageLength)");
    const int64_t width = static_cast<int64_t>(scalar(256, 0)), height = static_cast<int64_t>(scalar(257, 0));
    CheckDimensions(width, height, path_, "TIFF", options_, page_name);
    ImageHeader page_header;
    page_header.format = "TIFF";
    page_header.width = width;
    page_header.height = height;
    page_header.channels = static_cast<int>(std::min<uint64_t>(scalar(277, 1), 1u << 16));
    page_header.bits_per_sample = static_cast<int>(std::min<uint64_t>(scalar(258, 1), 1u << 16));
    CheckSamples(page_header, path_);
    const uint64_t compression = scalar(259, 1);
    const bool tiled = find(322) != nullptr || find(323) != nullptr;
    if (tiled) {
      const int64_t tile_w = static_cast<int64_t>(scalar(322, 0)), tile_h = static_cast<int64_t>(scalar(323, 0));
      CheckDimensions(tile_w, tile_h, path_, "TIFF", options_, " tiles" + page_name);
    }
    // The data: strip (or tile) offsets and byte counts must lie inside the file.
    const Entry* offsets = find(tiled ? 324 : 273);
    const Entry* counts = find(tiled ? 325 : 279);
    SPADE_CHECK(offsets != nullptr, path_, ": not a readable image (TIFF page ", page + 1, " without ",
                tiled ? "TileOffsets" : "StripOffsets", ")");
    uint64_t data_bytes = 0;
    if (counts != nullptr) {
      SPADE_CHECK(counts->count == offsets->count, path_, ": not a readable image (TIFF page ", page + 1, " has ",
                  offsets->count, " data offsets but ", counts->count, " byte counts)");
      for (uint64_t i = 0; i < offsets->count; ++i) {
        const uint64_t start = Value(*offsets, i), length = Value(*counts, i);
        SPADE_CHECK(r_.Has(start, length), path_, ": TIFF page ", page + 1, " declares ", length,
                    " bytes of image data at byte ", start, ", past the end of the ", r_.size(),
                    "-byte file (truncated file or lying header)");
        data_bytes += length;
      }
    } else {
      data_bytes = r_.size();
    }
    const int64_t raw = RawBytes(width, height, page_header.channels, page_header.bits_per_sample);
    if (compression == 1) CheckUncompressedFits(raw, data_bytes, path_, page_header);
    else if (compression == 5) CheckCompressedFits(raw, data_bytes, kLzwMaxRatio, path_, page_header, "LZW data");
    else if (compression == 8 || compression == 32946)
      CheckCompressedFits(raw, data_bytes, kDeflateMaxRatio, path_, page_header, "deflate data");
    else if (compression == 32773)
      CheckCompressedFits(raw, data_bytes, kPackBitsMaxRatio, path_, page_header, "PackBits data");
    if (width * height > h->width * h->height) {
      h->width = width;
      h->height = height;
    }
    if (page == 0) {
      h->channels = page_header.channels;
      h->bits_per_sample = page_header.bits_per_sample;
    }
    const uint64_t next_field = first + count * entry_size;
    return big_ ? r_.U64(next_field) : r_.U32(next_field);
  }

  const std::string& path_;
  const ImageReadOptions& options_;
  ByteReader r_;
  bool big_ = false;
};

ImageHeader ParseBmp(std::string_view bytes, const std::string& path, const ImageReadOptions& options) {
  const ByteReader r(bytes, path, "BMP", /*big_endian=*/false);
  const uint64_t data_offset = r.U32(10), dib_size = r.U32(14);
  ImageHeader h;
  h.format = "BMP";
  uint64_t compression = 0;
  if (dib_size == 12) {  // OS/2 BITMAPCOREHEADER
    h.width = static_cast<int64_t>(r.U16(18));
    h.height = static_cast<int64_t>(r.U16(20));
    h.bits_per_sample = static_cast<int>(r.U16(24));
  } else {
    SPADE_CHECK(dib_size >= 40, path, ": not a readable image (BMP header of ", dib_size, " bytes)");
    h.width = r.I32(18);
    h.height = r.I32(22);
    if (h.height < 0 && h.height != INT32_MIN) h.height = -h.height;  // negative: rows stored top-down
    h.bits_per_sample = static_cast<int>(r.U16(28));
    compression = r.U32(30);
  }
  CheckDimensions(h.width, h.height, path, "BMP", options);
  const int bpp = h.bits_per_sample;
  SPADE_CHECK(bpp == 1 || bpp == 4 || bpp == 8 || bpp == 16 || bpp == 24 || bpp == 32, path,
              ": not a readable image (BMP with ", bpp, " bits per pixel)");
  h.channels = bpp >= 24 ? bpp / 8 : 3;
  if (compression == 0 || compression == 3) {  // BI_RGB, BI_BITFIELDS: rows padded to 4 bytes
    const int64_t row = ((h.width * bpp + 31) / 32) * 4;
    CheckUncompressedFits(row * h.height, r.size() - std::min<uint64_t>(data_offset, r.size()), path, h);
  }
  return h;
}

ImageHeader ParsePnm(std::string_view bytes, const std::string& path, const ImageReadOptions& options) {
  return ParsePnmLayout(bytes, path, options).header;
}

ImageHeader ParseWebp(std::string_view bytes, const std::string& path, const ImageReadOptions& options) {
  const ByteReader r(bytes, path, "WebP", /*big_endian=*/false);
  const std::string_view chunk = r.Has(12, 4) ? bytes.substr(12, 4) : std::string_view();
  ImageHeader h;
  h.format = "WebP";
  h.bits_per_sample = 8;
  h.channels = 3;
  if (chunk == "VP8 ") {
    SPADE_CHECK(r.Has(23, 7) && r.U8(23) == 0x9d && r.U8(24) == 0x01 && r.U8(25) == 0x2a, path,
                ": not a readable image (WebP VP8 frame without its start code)");
    h.width = static_cast<int64_t>(r.U16(26) & 0x3fff);
    h.height = static_cast<int64_t>(r.U16(28) & 0x3fff);
  } else if (chunk == "VP8L") {
    SPADE_CHECK(r.U8(20) == 0x2f, path, ": not a readable image (WebP lossless without its signature)");
    const uint64_t bits = r.U32(21);
    h.width = static_cast<int64_t>(bits & 0x3fff) + 1;
    h.height = static_cast<int64_t>((bits >> 14) & 0x3fff) + 1;
    h.channels = 4;
  } else if (chunk == "VP8X") {
    h.width = static_cast<int64_t>(r.Uint(24, 3)) + 1;
    h.height = static_cast<int64_t>(r.Uint(27, 3)) + 1;
    h.channels = 4;
  } else {
    SPADE_THROW(path, ": not a readable image (WebP without a VP8, VP8L or VP8X chunk)");
  }
  CheckDimensions(h.width, h.height, path, "WebP", options);
  return h;
}

ImageHeader ParseExr(std::string_view bytes, const std::string& path, const ImageReadOptions& options) {
  const ByteReader r(bytes, path, "EXR", /*big_endian=*/false);
  const uint64_t flags = r.U32(4);
  SPADE_CHECK((flags & 0xff) == 2, path, ": not a readable image (EXR version ", flags & 0xff, ")");
  SPADE_CHECK((flags & 0x1800) == 0, path, ": multi-part and deep EXR files are not supported");
  ImageHeader h;
  h.format = "EXR";
  bool have_window = false;
  uint64_t o = 8;
  auto read_string = [&](uint64_t* at) {
    const size_t start = static_cast<size_t>(*at);
    const size_t end = start < bytes.size() ? bytes.find('\0', start) : std::string_view::npos;
    SPADE_CHECK(end != std::string_view::npos && end - start < 256, path,
                ": not a readable image (truncated EXR header)");
    *at = end + 1;
    return bytes.substr(start, end - start);
  };
  while (true) {
    const std::string_view name = read_string(&o);
    if (name.empty()) break;  // end of header
    const std::string_view type = read_string(&o);
    const uint64_t size = r.U32(o);
    o += 4;
    r.Need(o, size);
    if (name == "dataWindow" && type == "box2i" && size == 16) {
      const int64_t x0 = r.I32(o), y0 = r.I32(o + 4), x1 = r.I32(o + 8), y1 = r.I32(o + 12);
      h.width = x1 - x0 + 1;
      h.height = y1 - y0 + 1;
      have_window = true;
    } else if (name == "channels" && type == "chlist") {
      uint64_t c = o;
      h.channels = 0;
      while (c < o + size && bytes[c] != '\0') {
        read_string(&c);
        const uint64_t pixel_type = r.U32(c);
        h.bits_per_sample = std::max(h.bits_per_sample, pixel_type == 1 ? 16 : 32);
        c += 16;  // pixel type, pLinear + reserved, x and y sampling
        ++h.channels;
        SPADE_CHECK(h.channels <= kMaxChannels, path, ": EXR header declares more than ", kMaxChannels, " channels");
      }
    }
    o += size;
  }
  SPADE_CHECK(have_window, path, ": not a readable image (EXR header without a dataWindow)");
  CheckDimensions(h.width, h.height, path, "EXR", options);
  SPADE_CHECK(h.channels >= 1, path, ": not a readable image (EXR header without channels)");
  return h;
}

ImageHeader ParsePfm(std::string_view bytes, const std::string& path, const ImageReadOptions& options) {
  size_t i = 2;
  int64_t fields[2] = {0, 0};
  for (auto& field : fields) {
    while (i < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[i]))) ++i;
    const bool negative = i < bytes.size() && bytes[i] == '-';
    if (negative) ++i;
    SPADE_CHECK(i < bytes.size() && std::isdigit(static_cast<unsigned char>(bytes[i])), path,
                ": malformed PFM header");
    while (i < bytes.size() && std::isdigit(static_cast<unsigned char>(bytes[i]))) {
      field = field * 10 + (bytes[i++] - '0');
      SPADE_CHECK(field <= (int64_t{1} << 40), path, ": PFM header declares an absurd size");
    }
    if (negative) field = -field;
  }
  ImageHeader h;
  h.format = "PFM";
  h.width = fields[0];
  h.height = fields[1];
  h.channels = bytes[1] == 'F' ? 3 : 1;
  h.bits_per_sample = 32;
  CheckDimensions(h.width, h.height, path, "PFM", options);
  // The scale line follows; the data is width·height·channels floats after it.
  const size_t scale_end = bytes.find_first_of("\n\r", i + 1);
  const uint64_t data = scale_end == std::string_view::npos ? 0 : bytes.size() - scale_end - 1;
  CheckUncompressedFits(RawBytes(h.width, h.height, h.channels, 32), data, path, h);
  return h;
}

}  // namespace

void ImageReadOptions::Check() const {
  SPADE_CHECK(max_pixels > 0 && max_pixels <= kMaxSupportedImagePixels,
              "max_pixels (--max-image-pixels, Python max_pixels=) must be in 1..", kMaxSupportedImagePixels,
              ", got ", max_pixels);
}

int64_t ImageHeader::DecodedBytes() const {
  return RawBytes(width, height, channels, bits_per_sample == 0 ? 8 : ((bits_per_sample + 7) / 8) * 8) *
         std::max(pages, 1);
}

std::string ImageHeader::Describe() const {
  return StrCat(width, "x", height, " ", format, ", ", channels, " channel", channels == 1 ? "" : "s", " of ",
                bits_per_sample, " bits", pages > 1 ? StrCat(", ", pages, " pages") : std::string());
}

std::string DetectImageFormat(std::string_view bytes) {
  if (HasPrefix(bytes, "\x89PNG\r\n\x1a\n")) return "PNG";
  if (HasPrefix(bytes, "\xff\xd8\xff")) return "JPEG";
  if (HasPrefix(bytes, std::string_view("II*\0", 4)) || HasPrefix(bytes, std::string_view("MM\0*", 4)) ||
      HasPrefix(bytes, std::string_view("II+\0", 4)) || HasPrefix(bytes, std::string_view("MM\0+", 4)))
    return "TIFF";
  if (HasPrefix(bytes, "BM") && bytes.size() >= 26) return "BMP";
  if (bytes.size() >= 3 && bytes[0] == 'P' && bytes[1] >= '1' && bytes[1] <= '6' &&
      std::isspace(static_cast<unsigned char>(bytes[2])))
    return "PNM";
  if (bytes.size() >= 12 && HasPrefix(bytes, "RIFF") && bytes.substr(8, 4) == "WEBP") return "WebP";
  if (HasPrefix(bytes, "\x76\x2f\x31\x01")) return "EXR";
  if (bytes.size() >= 3 && bytes[0] == 'P' && (bytes[1] == 'f' || bytes[1] == 'F') &&
      std::isspace(static_cast<unsigned char>(bytes[2])))
    return "PFM";
  return "";
}

ImageHeader ReadImageHeader(std::string_view bytes, const std::string& path, const ImageReadOptions& options) {
  options.Check();
  SPADE_CHECK(!bytes.empty(), path, ": empty file, not an image");
  const std::string format = DetectImageFormat(bytes);
  if (format == "PNG") return ParsePng(bytes, path, options);
  if (format == "JPEG") return ParseJpeg(bytes, path, options);
  if (format == "TIFF") return TiffParser(bytes, path, options).Parse();
  if (format == "BMP") return ParseBmp(bytes, path, options);
  if (format == "PNM") return ParsePnm(bytes, path, options);
  if (format == "WebP") return ParseWebp(bytes, path, options);
  if (format == "EXR") return ParseExr(bytes, path, options);
  if (format == "PFM") return ParsePfm(bytes, path, options);
  SPADE_THROW(path, ": not a readable image (unknown format; PNG, JPEG, TIFF, BMP, PNM, WebP, EXR and PFM are read)");
}

PnmLayout ParsePnmLayout(std::string_view bytes, const std::string& path, const ImageReadOptions& options) {
  options.Check();
  SPADE_CHECK(DetectImageFormat(bytes) == "PNM", path, ": not a PNM image (no P1..P6 signature)");
  const char kind = bytes[1];
  const bool has_maxval = kind != '1' && kind != '4';
  size_t i = 2;
  int64_t fields[3] = {0, 0, 1};
  for (int f = 0; f < (has_maxval ? 3 : 2); ++f) {
    while (i < bytes.size() && (std::isspace(static_cast<unsigned char>(bytes[i])) || bytes[i] == '#')) {
      if (bytes[i] == '#') {
        while (i < bytes.size() && bytes[i] != '\n') ++i;
      } else {
        ++i;
      }
    }
    SPADE_CHECK(i < bytes.size() && std::isdigit(static_cast<unsigned char>(bytes[i])), path,
                ": not a readable image (malformed PNM header)");
    int64_t v = 0;
    while (i < bytes.size() && std::isdigit(static_cast<unsigned char>(bytes[i]))) {
      v = v * 10 + (bytes[i++] - '0');
      SPADE_CHECK(v <= (int64_t{1} << 40), path, ": PNM header declares an absurd size or maximum value");
    }
    fields[f] = v;
  }
  const size_t data_offset = std::min(i + 1, bytes.size());  // after the single whitespace before the data
  ImageHeader h;
  h.format = "PNM";
  h.width = fields[0];
  h.height = fields[1];
  h.channels = kind == '3' || kind == '6' ? 3 : 1;
  CheckDimensions(h.width, h.height, path, "PNM", options);
  SPADE_CHECK(fields[2] >= 1 && fields[2] <= 65535, path, ": not a readable image (PNM maximum value ", fields[2],
              " outside 1..65535)");
  h.bits_per_sample = kind == '1' || kind == '4' ? 1 : (fields[2] > 255 ? 16 : 8);
  const uint64_t data = bytes.size() - data_offset;
  if (kind >= '4') {
    CheckUncompressedFits(RawBytes(h.width, h.height, h.channels, h.bits_per_sample), data, path, h);
  } else {  // ASCII: at least one character per sample
    CheckUncompressedFits(h.width * h.height * h.channels, data, path, h);
  }
  PnmLayout layout;
  layout.header = h;
  layout.kind = kind;
  layout.max_value = static_cast<int>(fields[2]);
  layout.data_offset = data_offset;
  return layout;
}

ImageHeader ReadImageFileHeader(const std::string& path, const ImageReadOptions& options) {
  return ReadImageHeader(ReadFileToString(path), path, options);
}

void CheckPngChunks(const std::string& bytes, const std::string& path) {
  if (bytes.size() < 8 || bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0) return;  // not a PNG
  const ByteReader r(bytes, path, "PNG", /*big_endian=*/true);
  size_t at = 8;
  for (;;) {
    SPADE_CHECK(at + 12 <= bytes.size(), path, ": not a readable image (truncated PNG: it ends at byte ", bytes.size(),
                " before its IEND chunk)");
    const uint64_t length = r.U32(at);
    const std::string type = bytes.substr(at + 4, 4);
    SPADE_CHECK(length <= bytes.size() - at - 12, path, ": not a readable image (truncated PNG: its ", type,
                " chunk at byte ", at, " declares ", length, " data bytes, the file holds ", bytes.size() - at - 8,
                " more)");
    const bool critical = (static_cast<unsigned char>(type[0]) & 0x20) == 0;
    if (critical) {
      const uint64_t stored = r.U32(at + 8 + length);
      SPADE_CHECK(Crc32(std::string_view(bytes).substr(at + 4, 4 + length)) == stored, path,
                  ": not a readable image (corrupt PNG: the CRC of its ", type, " chunk at byte ", at,
                  " does not match)");
    }
    if (type == "IEND") return;
    at += 12 + static_cast<size_t>(length);
  }
}

}  // namespace spade
