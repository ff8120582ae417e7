#include "spade/checkpoint/safetensors_header.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <string>
#include <unordered_set>

#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

using Json = nlohmann::ordered_json;

namespace {

// A real header nests 3 levels; a hostile one nested hundreds of thousands deep overflowed the stack inside
// nlohmann::json (found by hand; its copies recurse).
constexpr int kMaxHeaderDepth = 16;

}  // namespace

size_t SafetensorsElementSize(const std::string& dtype) {
  static const std::map<std::string, size_t> kSizes = {{"F32", 4}, {"F16", 2}, {"BF16", 2}, {"F64", 8},
                                                       {"I64", 8}, {"I32", 4}, {"I16", 2},  {"I8", 1},
                                                       {"U8", 1},  {"BOOL", 1}};
  auto it = kSizes.find(dtype);
  return it == kSizes.end() ? 0 : it->second;
}

SafetensorsHeader ParseSafetensorsHeader(std::string_view bytes, const std::string& path,
                                         const SafetensorsOptions& options) {
  SPADE_CHECK(bytes.size() >= 8, path, ": not a safetensors file (", bytes.size(), " bytes, shorter than 8)");
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(bytes[i]);
  SPADE_CHECK(n <= options.max_header_bytes, path, ": safetensors header length ", n, " exceeds the limit of ",
              options.max_header_bytes, " bytes");
  SPADE_CHECK(n <= bytes.size() - 8, path, ": safetensors header length ", n, " is larger than the file (",
              bytes.size(), " bytes): truncated or not a safetensors file");
  SPADE_CHECK(n >= 2 && bytes[8] == '{', path, ": safetensors header does not start with '{'");
  const int depth = JsonNestingDepth(bytes.substr(8, n));
  SPADE_CHECK(depth <= kMaxHeaderDepth, path, ": safetensors header nests ", depth, " levels deep (more than ",
              kMaxHeaderDepth, "): not a safetensors header");
  Json header;
  try {
    // A tensor name given twice would silently keep one of the two entries: refused.
    std::unordered_set<std::string> names;
    const Json::parser_callback_t refuse_duplicates = [&](int level, Json::parse_event_t event, Json& parsed) {
      if (event == Json::parse_event_t::key && level == 1 && parsed.is_string()) {
        SPADE_CHECK(names.insert(parsed.get<std::string>()).second, path, ": safetensors header names '",
                    AbbreviateMiddle(parsed.get<std::string>(), 200), "' twice");
      }
      return true;
    };
    header = Json::parse(bytes.begin() + 8, bytes.begin() + 8 + static_cast<std::ptrdiff_t>(n), refuse_duplicates);
  } catch (const Error&) {
    throw;  // a duplicate name, already named
  } catch (const std::exception& e) {
    SPADE_THROW(path, ": safetensors header is not valid JSON (", e.what(), ")");
  }
  SPADE_CHECK(header.is_object(), path, ": safetensors header is not a JSON object");
  const uint64_t data_size = bytes.size() - 8 - n;
  const char* data = bytes.data() + 8 + n;

  SafetensorsHeader out;
  out.info.header_length = n;
  out.data_offset = 8 + n;
  for (const auto& [key, v] : header.items()) {
    if (key == "__metadata__") {
      SPADE_CHECK(v.is_object(), path, ": __metadata__ is not an object");
      for (const auto& [mk, mv] : v.items()) {
        SPADE_CHECK(mv.is_string(), path, ": __metadata__ value '", mk, "' is not a string");
        out.info.metadata[mk] = mv.get<std::string>();
      }
      continue;
    }
    SPADE_CHECK(v.is_object() && v.contains("dtype") && v.contains("shape") && v.contains("data_offsets"), path,
                ": tensor '", key, "' needs dtype, shape and data_offsets");
    SafetensorsEntry e;
    e.key = key;
    SPADE_CHECK(v["dtype"].is_string() && SafetensorsElementSize(v["dtype"].get<std::string>()) > 0, path,
                ": tensor '", key, "' has unsupported dtype ", v["dtype"].dump());
    e.dtype = v["dtype"].get<std::string>();
    SPADE_CHECK(v["shape"].is_array() && v["shape"].size() <= 64, path, ": tensor '", key, "' has a bad shape");
    // Element count bounded by 2^60 (checked before each product, so nothing wraps): times an element size of at
    // most 8 it still fits in 64 bits.
    constexpr uint64_t kMaxElements = uint64_t{1} << 60;
    uint64_t numel = 1;
    for (const auto& d : v["shape"]) {
      SPADE_CHECK(d.is_number_unsigned(), path, ": tensor '", key, "' has a non-integer or negative dimension ",
                  d.dump());
      // get<uint64_t> first: a dimension above INT64_MAX must not wrap into a negative int64.
      const uint64_t dim = d.get<uint64_t>();
      SPADE_CHECK(dim <= static_cast<uint64_t>(INT64_MAX), path, ": tensor '", key, "' has a dimension too large");
      e.shape.push_back(static_cast<int64_t>(dim));
      SPADE_CHECK(dim == 0 || numel <= kMaxElements / dim, path, ": tensor '", key, "' is impossibly large");
      numel *= dim;
    }
    const auto& off = v["data_offsets"];
    SPADE_CHECK(off.is_array() && off.size() == 2 && off[0].is_number_unsigned() && off[1].is_number_unsigned(),
                path, ": tensor '", key, "' data_offsets must be two non-negative integers");
    e.begin = off[0].get<uint64_t>();
    e.end = off[1].get<uint64_t>();
    SPADE_CHECK(e.begin <= e.end && e.end <= data_size, path, ": tensor '", key, "' data_offsets [", e.begin, ", ",
                e.end, "] lie outside the data region of ", data_size, " bytes");
    const uint64_t nbytes = numel * static_cast<uint64_t>(SafetensorsElementSize(e.dtype));
    SPADE_CHECK(nbytes == e.end - e.begin, path, ": tensor '", key, "' has ", e.end - e.begin,
                " bytes but its dtype and shape need ", nbytes);
    out.entries.push_back(std::move(e));
  }
  std::stable_sort(out.entries.begin(), out.entries.end(), [](const SafetensorsEntry& a, const SafetensorsEntry& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
  });
  uint64_t expected = 0;
  for (const SafetensorsEntry& e : out.entries) {
    SPADE_CHECK(e.begin >= expected, path, ": tensor '", e.key, "' overlaps the previous tensor (starts at ",
                e.begin, ", previous ends at ", expected, ")");
    SPADE_CHECK(e.begin == expected, path, ": gap before tensor '", e.key, "' (bytes ", expected, "..", e.begin,
                " belong to no tensor)");
    expected = e.end;
  }
  SPADE_CHECK(expected == data_size, path, ": the tensors cover ", expected, " of the ", data_size,
              " data bytes (trailing bytes)");
  for (const SafetensorsEntry& e : out.entries)
    if (e.dtype == "BOOL")
      for (uint64_t i = e.begin; i < e.end; ++i)
        SPADE_CHECK(static_cast<unsigned char>(data[i]) <= 1, path, ": bool tensor '", e.key, "' holds byte ",
                    static_cast<int>(static_cast<unsigned char>(data[i])));
  return out;
}

}  // namespace spade
