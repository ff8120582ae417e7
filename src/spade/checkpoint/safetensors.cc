#include "spade/checkpoint/safetensors.h"

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstring>
#include <fstream>

#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

namespace {

using Json = nlohmann::ordered_json;

struct DtypeCode {
  const char* code;
  c10::ScalarType type;
};
constexpr DtypeCode kDtypes[] = {{"F32", c10::kFloat}, {"F16", c10::kHalf},  {"BF16", c10::kBFloat16},
                                 {"F64", c10::kDouble}, {"I64", c10::kLong}, {"I32", c10::kInt},
                                 {"I16", c10::kShort},  {"I8", c10::kChar},  {"U8", c10::kByte},
                                 {"BOOL", c10::kBool}};

bool TypeFromCode(const std::string& code, c10::ScalarType* type) {
  for (const auto& d : kDtypes)
    if (code == d.code) {
      *type = d.type;
      return true;
    }
  return false;
}

const char* CodeFromType(c10::ScalarType type) {
  for (const auto& d : kDtypes)
    if (type == d.type) return d.code;
  SPADE_THROW("safetensors cannot hold dtype ", c10::toString(type));
}

struct Entry {
  std::string key;
  c10::ScalarType type;
  std::vector<int64_t> shape;
  uint64_t begin, end;
};

}  // namespace

StateDict ReadSafetensors(const std::string& path, SafetensorsInfo* info_out, const SafetensorsOptions& options) {
  const std::string bytes = ReadFileToString(path);
  SPADE_CHECK(bytes.size() >= 8, path, ": not a safetensors file (", bytes.size(), " bytes, shorter than 8)");
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(bytes[i]);
  SPADE_CHECK(n <= options.max_header_bytes, path, ": safetensors header length ", n, " exceeds the limit of ",
              options.max_header_bytes, " bytes");
  SPADE_CHECK(n <= bytes.size() - 8, path, ": safetensors header length ", n, " is larger than the file (",
              bytes.size(), " bytes): truncated or not a safetensors file");
  SPADE_CHECK(n >= 2 && bytes[8] == '{', path, ": safetensors header does not start with '{'");
  Json header;
  try {
    header = Json::parse(bytes.begin() + 8, bytes.begin() + 8 + static_cast<std::ptrdiff_t>(n));
  } catch (const std::exception& e) {
    SPADE_THROW(path, ": safetensors header is not valid JSON (", e.what(), ")");
  }
  SPADE_CHECK(header.is_object(), path, ": safetensors header is not a JSON object");
  const uint64_t data_size = bytes.size() - 8 - n;
  const char* data = bytes.data() + 8 + n;

  SafetensorsInfo info;
  info.header_length = n;
  std::vector<Entry> entries;
  for (const auto& [key, v] : header.items()) {
    if (key == "__metadata__") {
      SPADE_CHECK(v.is_object(), path, ": __metadata__ is not an object");
      for (const auto& [mk, mv] : v.items()) {
        SPADE_CHECK(mv.is_string(), path, ": __metadata__ value '", mk, "' is not a string");
        info.metadata[mk] = mv.get<std::string>();
      }
      continue;
    }
    SPADE_CHECK(v.is_object() && v.contains("dtype") && v.contains("shape") && v.contains("data_offsets"), path,
                ": tensor '", key, "' needs dtype, shape and data_offsets");
    Entry e;
    e.key = key;
    SPADE_CHECK(v["dtype"].is_string() && TypeFromCode(v["dtype"].get<std::string>(), &e.type), path,
                ": tensor '", key, "' has unsupported dtype ", v["dtype"].dump());
    SPADE_CHECK(v["shape"].is_array() && v["shape"].size() <= 64, path, ": tensor '", key, "' has a bad shape");
    __int128 numel = 1;
    for (const auto& d : v["shape"]) {
      SPADE_CHECK(d.is_number_unsigned(), path, ": tensor '", key, "' has a non-integer or negative dimension ",
                  d.dump());
      e.shape.push_back(d.get<int64_t>());
      SPADE_CHECK(e.shape.back() >= 0, path, ": tensor '", key, "' has a dimension too large");
      numel *= e.shape.back();
      SPADE_CHECK(numel <= (__int128{1} << 60), path, ": tensor '", key, "' is impossibly large");
    }
    const auto& off = v["data_offsets"];
    SPADE_CHECK(off.is_array() && off.size() == 2 && off[0].is_number_unsigned() && off[1].is_number_unsigned(),
                path, ": tensor '", key, "' data_offsets must be two non-negative integers");
    e.begin = off[0].get<uint64_t>();
    e.end = off[1].get<uint64_t>();
    SPADE_CHECK(e.begin <= e.end && e.end <= data_size, path, ": tensor '", key, "' data_offsets [", e.begin, ", ",
                e.end, "] lie outside the data region of ", data_size, " bytes");
    const __int128 nbytes = numel * static_cast<__int128>(c10::elementSize(e.type));
    SPADE_CHECK(nbytes == static_cast<__int128>(e.end - e.begin), path, ": tensor '", key, "' has ",
                e.end - e.begin, " bytes but its dtype and shape need ", static_cast<int64_t>(nbytes));
    entries.push_back(std::move(e));
  }
  std::stable_sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
  });
  uint64_t expected = 0;
  for (const Entry& e : entries) {
    SPADE_CHECK(e.begin >= expected, path, ": tensor '", e.key, "' overlaps the previous tensor (starts at ",
                e.begin, ", previous ends at ", expected, ")");
    SPADE_CHECK(e.begin == expected, path, ": gap before tensor '", e.key, "' (bytes ", expected, "..", e.begin,
                " belong to no tensor)");
    expected = e.end;
  }
  SPADE_CHECK(expected == data_size, path, ": the tensors cover ", expected, " of the ", data_size,
              " data bytes (trailing bytes)");

  StateDict dict;
  dict.items.reserve(entries.size());
  for (const Entry& e : entries) {
    if (e.type == c10::kBool)
      for (uint64_t i = e.begin; i < e.end; ++i)
        SPADE_CHECK(static_cast<unsigned char>(data[i]) <= 1, path, ": bool tensor '", e.key, "' holds byte ",
                    static_cast<int>(static_cast<unsigned char>(data[i])));
    at::Tensor t = at::empty(e.shape, at::TensorOptions().dtype(e.type));
    std::memcpy(t.data_ptr(), data + e.begin, e.end - e.begin);
    dict.Add(e.key, t);
  }
  if (info_out) *info_out = std::move(info);
  return dict;
}

void SaveSafetensors(const std::string& path, const StateDict& dict,
                     const std::map<std::string, std::string>& metadata) {
  Json header = Json::object();
  if (!metadata.empty()) {
    Json m = Json::object();
    for (const auto& [k, v] : metadata) m[k] = v;
    header["__metadata__"] = m;
  }
  std::vector<at::Tensor> tensors;
  uint64_t offset = 0;
  for (const auto& [key, t0] : dict.items) {
    SPADE_CHECK(key != "__metadata__", "SaveSafetensors ", path, ": '__metadata__' cannot be a tensor name");
    SPADE_CHECK(t0.defined(), "SaveSafetensors ", path, ": tensor '", key, "' is undefined");
    const at::Tensor t = t0.cpu().contiguous();
    const uint64_t nbytes = t.nbytes();
    header[key] = {{"dtype", CodeFromType(t.scalar_type())},
                   {"shape", t.sizes().vec()},
                   {"data_offsets", {offset, offset + nbytes}}};
    offset += nbytes;
    tensors.push_back(t);
  }
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');
  WriteFileAtomically(path, [&](const std::string& temp_path) {
    std::ofstream out(temp_path, std::ios::binary | std::ios::trunc);
    SPADE_CHECK(out.good(), temp_path, ": cannot open for writing");
    char len[8];
    for (int i = 0; i < 8; ++i) len[i] = static_cast<char>((static_cast<uint64_t>(text.size()) >> (8 * i)) & 0xFF);
    out.write(len, 8);
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    for (const at::Tensor& t : tensors)
      out.write(static_cast<const char*>(t.data_ptr()), static_cast<std::streamsize>(t.nbytes()));
    out.close();
    SPADE_CHECK(!out.fail(), temp_path, ": write failed");
  });
}

}  // namespace spade
