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

}  // namespace

StateDict ReadSafetensors(const std::string& path, SafetensorsInfo* info_out, const SafetensorsOptions& options) {
  const std::string bytes = ReadFileToString(path);
  // Every check happens in the header parser, before any tensor is built.
  SafetensorsHeader header = ParseSafetensorsHeader(bytes, path, options);
  const char* data = bytes.data() + header.data_offset;
  StateDict dict;
  dict.items.reserve(header.entries.size());
  for (const SafetensorsEntry& e : header.entries) {
    c10::ScalarType type;
    SPADE_CHECK(TypeFromCode(e.dtype, &type), path, ": tensor '", e.key, "' has unsupported dtype ", e.dtype);
    at::Tensor t = at::empty(e.shape, at::TensorOptions().dtype(type));
    if (e.end > e.begin) std::memcpy(t.data_ptr(), data + e.begin, e.end - e.begin);  // empty: data_ptr() is null
    dict.Add(e.key, t);
  }
  if (info_out) *info_out = std::move(header.info);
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
