#include "spade/io/npy.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "spade/io/image_header.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"

namespace spade {
namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr size_t kMagicSize = 6;
// A real header is a few hundred bytes; the bound keeps a corrupt length field from allocating gigabytes.
constexpr uint32_t kMaxHeaderBytes = 1u << 20;

struct DtypeInfo {
  char kind = 0;     // 'f', 'u', 'i', 'b'
  size_t size = 0;   // bytes
};

// Parses a little-endian or byte-order-free descr; `what` prefixes error messages.
DtypeInfo ParseDtype(const std::string& descr, const std::string& what) {
  SPADE_CHECK(descr.size() >= 3, what, "unsupported dtype '", descr, "'");
  const char order = descr[0];
  const char kind = descr[1];
  const std::string digits = descr.substr(2);
  size_t size = 0;
  for (char c : digits) {
    SPADE_CHECK(c >= '0' && c <= '9', what, "unsupported dtype '", descr, "'");
    size = size * 10 + static_cast<size_t>(c - '0');
    SPADE_CHECK(size <= 16, what, "unsupported dtype '", descr, "'");
  }
  bool supported = false;
  switch (kind) {
    case 'f': supported = size == 2 || size == 4 || size == 8; break;
    case 'u':
    case 'i': supported = size == 1 || size == 2 || size == 4 || size == 8; break;
    case 'b': supported = size == 1; break;
    default: break;
  }
  SPADE_CHECK(supported, what, "unsupported dtype '", descr,
              "' (supported: float16/32/64, int8..int64, uint8..uint64, bool)");
  if (order == '>' && size > 1) SPADE_THROW(what, "big-endian dtype '", descr, "' is not supported");
  // '=' is native order, little-endian on every platform this library targets.
  SPADE_CHECK(order == '<' || order == '|' || order == '=' || order == '>', what, "unsupported dtype '", descr,
              "'");
  return {kind, size};
}

// Minimal parser for the header dict NumPy writes: string keys, string/bool/tuple values.
class HeaderParser {
 public:
  HeaderParser(const std::string& text, const std::string& what) : s_(text), what_(what) {}

  void Parse(NpyArray* out) {
    bool have_descr = false, have_order = false, have_shape = false;
    SkipSpace();
    Expect('{');
    while (true) {
      SkipSpace();
      if (Peek() == '}') { ++i_; break; }
      const std::string key = ParseString();
      SkipSpace();
      Expect(':');
      SkipSpace();
      if (key == "descr") {
        out->dtype = ParseString();
        have_descr = true;
      } else if (key == "fortran_order") {
        out->fortran_order = ParseBool();
        have_order = true;
      } else if (key == "shape") {
        out->shape = ParseShape();
        have_shape = true;
      } else {
        Fail("unknown header key '" + key + "'");
      }
      SkipSpace();
      if (Peek() == ',') { ++i_; continue; }
      SkipSpace();
      Expect('}');
      break;
    }
    SPADE_CHECK(have_descr && have_order && have_shape, what_,
                "malformed npy header (needs 'descr', 'fortran_order' and 'shape'): ", s_);
  }

 private:
  [[noreturn]] void Fail(const std::string& why) const {
    SPADE_THROW(what_, "malformed npy header (", why, " at character ", i_, "): ", s_);
  }
  char Peek() const { return i_ < s_.size() ? s_[i_] : '\0'; }
  void SkipSpace() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\n' || s_[i_] == '\r')) ++i_;
  }
  void Expect(char c) {
    if (Peek() != c) Fail(std::string("expected '") + c + "'");
    ++i_;
  }
  std::string ParseString() {
    const char quote = Peek();
    if (quote != '\'' && quote != '"') Fail("expected a quoted string");
    ++i_;
    const size_t start = i_;
    while (i_ < s_.size() && s_[i_] != quote) ++i_;
    if (i_ >= s_.size()) Fail("unterminated string");
    return s_.substr(start, i_++ - start);
  }
  bool ParseBool() {
    if (s_.compare(i_, 4, "True") == 0) { i_ += 4; return true; }
    if (s_.compare(i_, 5, "False") == 0) { i_ += 5; return false; }
    Fail("expected True or False");
  }
  std::vector<int64_t> ParseShape() {
    Expect('(');
    std::vector<int64_t> shape;
    while (true) {
      SkipSpace();
      if (Peek() == ')') { ++i_; break; }
      if (Peek() < '0' || Peek() > '9') Fail("expected a dimension");
      int64_t v = 0;
      while (Peek() >= '0' && Peek() <= '9') {
        if (v > (std::numeric_limits<int64_t>::max() - 9) / 10) Fail("dimension too large");
        v = v * 10 + (s_[i_++] - '0');
      }
      if (Peek() == 'L') ++i_;  // Python 2 long suffix
      shape.push_back(v);
      SkipSpace();
      if (Peek() == ',') { ++i_; continue; }
      SkipSpace();
      Expect(')');
      break;
    }
    return shape;
  }

  const std::string& s_;
  std::string what_;
  size_t i_ = 0;
};

// Element count with overflow detection; `what` prefixes the error.
int64_t CountElements(const std::vector<int64_t>& shape, const std::string& what) {
  int64_t n = 1;
  for (int64_t d : shape) {
    SPADE_CHECK(d >= 0, what, "negative dimension ", d);
    if (d != 0 && n > std::numeric_limits<int64_t>::max() / d) SPADE_THROW(what, "shape is too large");
    n *= d;
  }
  return n;
}

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::ostringstream s;
  s << '(';
  for (size_t i = 0; i < shape.size(); ++i) {
    s << shape[i];
    if (shape.size() == 1 || i + 1 < shape.size()) s << ',';
    if (i + 1 < shape.size()) s << ' ';
  }
  s << ')';
  return s.str();
}

template <typename T>
T LoadLE(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));  // x86/ARM little-endian hosts: bytes are already in host order
  return v;
}

}  // namespace

float HalfToFloat(uint16_t h) {
  const uint32_t sign = (h >> 15) & 1u;
  const uint32_t exponent = (h >> 10) & 0x1fu;
  const uint32_t mantissa = h & 0x3ffu;
  float magnitude;
  if (exponent == 0) {
    magnitude = std::ldexp(static_cast<float>(mantissa), -24);  // subnormal (or zero): m * 2^-24
  } else if (exponent == 31) {
    magnitude = mantissa == 0 ? std::numeric_limits<float>::infinity() : std::numeric_limits<float>::quiet_NaN();
  } else {
    magnitude = std::ldexp(static_cast<float>(mantissa + 1024u), static_cast<int>(exponent) - 25);
  }
  return sign ? -magnitude : magnitude;
}

int64_t NpyArray::NumElements() const { return CountElements(shape, ""); }

size_t NpyArray::ItemSize() const { return ParseDtype(dtype, "").size; }

std::vector<float> NpyArray::ToFloat32() const {
  const DtypeInfo info = ParseDtype(dtype, "");
  const int64_t n = NumElements();
  SPADE_CHECK(data.size() == static_cast<size_t>(n) * info.size, "npy array data has ", data.size(),
              " bytes, shape ", ShapeString(shape), " of ", dtype, " needs ", static_cast<size_t>(n) * info.size);
  std::vector<float> out(static_cast<size_t>(n));
  const char* p = data.data();
  for (int64_t i = 0; i < n; ++i, p += info.size) {
    float v = 0;
    switch (info.kind) {
      case 'f':
        if (info.size == 2) v = HalfToFloat(LoadLE<uint16_t>(p));
        else if (info.size == 4) v = LoadLE<float>(p);
        else v = static_cast<float>(LoadLE<double>(p));
        break;
      case 'u':
        if (info.size == 1) v = static_cast<float>(LoadLE<uint8_t>(p));
        else if (info.size == 2) v = static_cast<float>(LoadLE<uint16_t>(p));
        else if (info.size == 4) v = static_cast<float>(LoadLE<uint32_t>(p));
        else v = static_cast<float>(LoadLE<uint64_t>(p));
        break;
      case 'i':
        if (info.size == 1) v = static_cast<float>(LoadLE<int8_t>(p));
        else if (info.size == 2) v = static_cast<float>(LoadLE<int16_t>(p));
        else if (info.size == 4) v = static_cast<float>(LoadLE<int32_t>(p));
        else v = static_cast<float>(LoadLE<int64_t>(p));
        break;
      case 'b': v = *p != 0 ? 1.0f : 0.0f; break;
      default: break;
    }
    out[static_cast<size_t>(i)] = v;
  }
  return out;
}

NpyArray ReadNpy(const std::string& path, int64_t max_elements) {
  const std::string what = path + ": ";
  std::ifstream in(path, std::ios::binary);
  SPADE_CHECK(in.good(), what, "cannot open (", std::strerror(errno), ")");
  in.seekg(0, std::ios::end);
  const std::streamoff file_size = in.tellg();
  in.seekg(0, std::ios::beg);
  SPADE_CHECK(file_size > 0, what, "empty file, not an npy file");

  char preamble[12];
  const size_t first = static_cast<size_t>(std::min<std::streamoff>(file_size, 10));
  in.read(preamble, static_cast<std::streamsize>(first));
  SPADE_CHECK(first >= kMagicSize && std::memcmp(preamble, kMagic, kMagicSize) == 0, what,
              "not an npy file (missing the \\x93NUMPY magic)");
  SPADE_CHECK(first >= 10, what, "truncated npy header (file has only ", file_size, " bytes)");
  const int major = static_cast<unsigned char>(preamble[6]);
  const int minor = static_cast<unsigned char>(preamble[7]);
  SPADE_CHECK(major >= 1 && major <= 3 && minor == 0, what, "unsupported npy format version ", major, ".", minor);
  uint32_t header_len = 0;
  size_t header_start = 10;
  if (major == 1) {
    header_len = static_cast<uint32_t>(static_cast<unsigned char>(preamble[8])) |
                 (static_cast<uint32_t>(static_cast<unsigned char>(preamble[9])) << 8);
  } else {
    in.read(preamble + 10, 2);
    SPADE_CHECK(in.gcount() == 2, what, "truncated npy header (file has only ", file_size, " bytes)");
    for (int b = 0; b < 4; ++b) header_len |= static_cast<uint32_t>(static_cast<unsigned char>(preamble[8 + b])) << (8 * b);
    header_start = 12;
  }
  SPADE_CHECK(header_len <= kMaxHeaderBytes, what, "npy header length ", header_len, " exceeds the ",
              kMaxHeaderBytes, "-byte limit (corrupt file?)");
  SPADE_CHECK(static_cast<std::streamoff>(header_start + header_len) <= file_size, what,
              "truncated npy header: expected ", header_len, " header bytes, got ",
              file_size - static_cast<std::streamoff>(header_start));
  std::string header(header_len, '\0');
  in.read(header.data(), header_len);
  SPADE_CHECK(static_cast<uint32_t>(in.gcount()) == header_len, what, "read error in the npy header");

  NpyArray array;
  HeaderParser(header, what).Parse(&array);
  const DtypeInfo info = ParseDtype(array.dtype, what);
  SPADE_CHECK(!array.fortran_order, what, "Fortran-order arrays are not supported (save with C order, e.g. ",
              "numpy.ascontiguousarray)");
  const int64_t n = CountElements(array.shape, what);
  SPADE_CHECK(n <= max_elements, what, "npy shape ", ShapeString(array.shape), " holds ", n,
              " elements, above the limit of ", max_elements, " (", MaxPixelsHint(), ")");
  SPADE_CHECK(static_cast<uint64_t>(n) <= std::numeric_limits<uint64_t>::max() / info.size, what,
              "shape is too large");
  const uint64_t expected = static_cast<uint64_t>(n) * info.size;
  const uint64_t available = static_cast<uint64_t>(file_size) - header_start - header_len;
  SPADE_CHECK(available >= expected, what, "truncated data: expected ", expected, " bytes for shape ",
              ShapeString(array.shape), " of ", array.dtype, ", got ", available);
  SPADE_CHECK(available == expected, what, "unexpected trailing data: expected ", expected,
              " bytes for shape ", ShapeString(array.shape), " of ", array.dtype, ", got ", available);
  array.data.resize(static_cast<size_t>(expected));
  in.read(array.data.data(), static_cast<std::streamsize>(expected));
  SPADE_CHECK(static_cast<uint64_t>(in.gcount()) == expected, what, "read error in the npy data");
  // Normalise the byte-order marker of one-byte types and native order so callers can compare strings.
  if (info.size == 1) array.dtype[0] = '|';
  else if (array.dtype[0] == '=') array.dtype[0] = '<';
  return array;
}

namespace {

// Magic, version, header length and the padded header dict of an npy file (format 1.0, or 2.0 when the header
// does not fit 65535 bytes; padded so the data starts at a multiple of 64 bytes, like NumPy).
std::string NpyPreamble(std::string descr, const std::vector<int64_t>& shape, size_t element_size) {
  if (element_size == 1) descr[0] = '|';
  else if (descr[0] == '=') descr[0] = '<';
  std::string dict = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + ShapeString(shape) + ", }";
  size_t prefix = kMagicSize + 2 + 2;
  size_t total = prefix + dict.size() + 1;
  int major = 1;
  if (((total + 63) / 64) * 64 - prefix > 65535) {
    major = 2;
    prefix = kMagicSize + 2 + 4;
    total = prefix + dict.size() + 1;
  }
  const size_t padded = ((total + 63) / 64) * 64;
  dict.append(padded - total, ' ');
  dict.push_back('\n');
  const uint32_t header_len = static_cast<uint32_t>(dict.size());
  std::string bytes(kMagic, kMagicSize);
  bytes.push_back(static_cast<char>(major));
  bytes.push_back(0);
  const int len_bytes = major == 1 ? 2 : 4;
  for (int b = 0; b < len_bytes; ++b) bytes.push_back(static_cast<char>((header_len >> (8 * b)) & 0xffu));
  return bytes + dict;
}

// Writes preamble + data straight to the temporary file: no concatenated copy of a frame-size array.
void WriteNpyBytes(const std::string& path, const std::string& preamble, const char* data, size_t size) {
  WriteFileAtomically(path, [&](const std::string& temp) {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    out.write(preamble.data(), static_cast<std::streamsize>(preamble.size()));
    if (size > 0) out.write(data, static_cast<std::streamsize>(size));
    out.close();
    SPADE_CHECK(out.good(), path, ": cannot write npy (", std::strerror(errno), ")");
  });
}

}  // namespace

void WriteNpy(const std::string& path, const NpyArray& array) {
  const std::string what = path + ": ";
  const DtypeInfo info = ParseDtype(array.dtype, what + "cannot write npy, ");
  SPADE_CHECK(!array.fortran_order, what, "cannot write npy, Fortran order is not supported");
  const int64_t n = CountElements(array.shape, what);
  SPADE_CHECK(array.data.size() == static_cast<size_t>(n) * info.size, what, "cannot write npy, data has ",
              array.data.size(), " bytes but shape ", ShapeString(array.shape), " of ", array.dtype, " needs ",
              static_cast<size_t>(n) * info.size);
  WriteNpyBytes(path, NpyPreamble(array.dtype, array.shape, info.size), array.data.data(), array.data.size());
}

void WriteNpyFloat32(const std::string& path, const std::vector<int64_t>& shape, const float* values) {
  const int64_t n = CountElements(shape, path + ": ");
  SPADE_CHECK(n == 0 || values != nullptr, path, ": cannot write npy, null values for ", n, " elements");
  WriteNpyBytes(path, NpyPreamble("<f4", shape, sizeof(float)), reinterpret_cast<const char*>(values),
                static_cast<size_t>(n) * sizeof(float));
}

NpyArray MakeNpyFloat32(std::vector<int64_t> shape, const float* values) {
  NpyArray array;
  array.dtype = "<f4";
  array.shape = std::move(shape);
  const int64_t n = CountElements(array.shape, "");
  SPADE_CHECK(n == 0 || values != nullptr, "MakeNpyFloat32: null values for ", n, " elements");
  array.data.resize(static_cast<size_t>(n) * sizeof(float));
  if (n > 0) std::memcpy(array.data.data(), values, array.data.size());
  return array;
}

NpyArray MakeNpyFloat32(std::vector<int64_t> shape, const std::vector<float>& values) {
  const int64_t n = CountElements(shape, "");
  SPADE_CHECK(static_cast<int64_t>(values.size()) == n, "MakeNpyFloat32: ", values.size(), " values for shape ",
              ShapeString(shape), " (", n, " elements)");
  return MakeNpyFloat32(std::move(shape), values.data());
}

}  // namespace spade
