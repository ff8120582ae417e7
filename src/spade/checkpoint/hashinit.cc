#include "spade/checkpoint/hashinit.h"

#include <ATen/ATen.h>

#include <fstream>
#include <map>

#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

int64_t KeyTableEntry::Numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

namespace {

std::vector<int64_t> ParseShape(const std::string& text, const std::string& what) {
  std::vector<int64_t> shape;
  if (text == "scalar") return shape;
  for (const std::string& part : Split(text, 'x')) {
    const long long d = ParseInt(part, what);
    SPADE_CHECK(d >= 0, what, ": negative dimension in '", text, "'");
    shape.push_back(d);
  }
  return shape;
}

}  // namespace

std::vector<KeyTableEntry> ReadKeyTable(const std::string& tsv_path) {
  std::ifstream in(tsv_path);
  SPADE_CHECK(in.good(), tsv_path, ": cannot open key table");
  std::vector<KeyTableEntry> table;
  std::map<std::string, size_t> index_of;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const std::string where = StrCat(tsv_path, ":", line_no);
    const std::vector<std::string> f = Split(line, '\t');
    SPADE_CHECK(f.size() == 8, where, ": expected 8 tab-separated fields, got ", f.size());
    KeyTableEntry e;
    e.key = f[0];
    SPADE_CHECK(!e.key.empty(), where, ": empty key");
    e.shape = ParseShape(f[1], where + " shape");
    e.dtype = f[2];
    SPADE_CHECK(e.dtype == "float32" || e.dtype == "int64", where, ": unknown dtype '", e.dtype, "'");
    e.role = f[3];
    if (e.dtype == "float32") {
      e.a = ParseDouble(f[4], where + " a");
      e.b = ParseDouble(f[5], where + " b");
    }
    e.alias_of = f[6] == "-" ? "" : f[6];
    e.hashinit_sum = ParseDouble(f[7], where + " hashinit_sum");
    SPADE_CHECK(index_of.count(e.key) == 0, where, ": duplicate key '", e.key, "'");
    if (!e.alias_of.empty()) {
      auto it = index_of.find(e.alias_of);
      SPADE_CHECK(it != index_of.end(), where, ": alias of '", e.alias_of, "', which is not defined before it");
      const KeyTableEntry& c = table[it->second];
      SPADE_CHECK(c.shape == e.shape && c.dtype == e.dtype, where, ": alias '", e.key,
                  "' differs in shape or dtype from '", e.alias_of, "'");
    }
    index_of[e.key] = table.size();
    table.push_back(std::move(e));
  }
  SPADE_CHECK(!table.empty(), tsv_path, ": no keys in key table");
  return table;
}

uint64_t Fnv1a64(const std::string& bytes) {
  uint64_t h = 0xCBF29CE484222325ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x00000100000001B3ULL;
  }
  return h;
}

uint64_t SplitMix64(uint64_t x) {
  uint64_t z = x + 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

namespace {

// HASHINIT.md §1: a*u is rounded to double, then + b rounded to double, then to float32. (The fixtures' own C++
// check found FMA contraction gives the same bits on these tables, so no special flags are needed.)
inline float ValueFromHash(uint64_t h, uint64_t index, double a, double b) {
  const uint64_t z = SplitMix64(h ^ index);
  const double u = static_cast<double>(z >> 40) / 16777216.0 * 2.0 - 1.0;
  const double au = a * u;
  return static_cast<float>(au + b);
}

}  // namespace

float HashinitValue(const std::string& key, uint64_t index, double a, double b) {
  return ValueFromHash(Fnv1a64(key), index, a, b);
}

StateDict MakeHashinitStateDict(const std::vector<KeyTableEntry>& table) {
  StateDict dict;
  dict.items.reserve(table.size());
  for (const KeyTableEntry& e : table) {
    if (!e.alias_of.empty()) {
      const at::Tensor* canonical = dict.Find(e.alias_of);
      SPADE_CHECK(canonical != nullptr, "hashinit: alias '", e.key, "' of unknown key '", e.alias_of, "'");
      dict.Add(e.key, *canonical);
      continue;
    }
    if (e.dtype == "int64") {
      dict.Add(e.key, at::zeros(e.shape, at::kLong));
      continue;
    }
    SPADE_CHECK(e.dtype == "float32", "hashinit: key '", e.key, "' has unsupported dtype '", e.dtype, "'");
    at::Tensor t = at::empty(e.shape, at::kFloat);
    float* p = t.data_ptr<float>();
    const uint64_t h = Fnv1a64(e.key);
    const int64_t n = t.numel();
    for (int64_t i = 0; i < n; ++i) p[i] = ValueFromHash(h, static_cast<uint64_t>(i), e.a, e.b);
    dict.Add(e.key, t);
  }
  return dict;
}

}  // namespace spade
