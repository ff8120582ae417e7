#include "spade/io/npz.h"

#include <cstdint>
#include <filesystem>
#include <random>
#include <string_view>

#include "spade/io/zip_archive.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

#ifdef SPADE_HAVE_ZLIB
#include <zlib.h>
#endif

namespace spade {
namespace {

std::string Inflate(std::string_view raw, uint64_t size, const std::string& what) {
#ifdef SPADE_HAVE_ZLIB
  std::string out(size, '\0');
  z_stream zs{};
  SPADE_CHECK(inflateInit2(&zs, -MAX_WBITS) == Z_OK, what, ": zlib inflateInit2 failed");
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(raw.data()));
  zs.avail_in = static_cast<uInt>(raw.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = static_cast<uInt>(out.size());
  const int rc = inflate(&zs, Z_FINISH);
  const uLong produced = zs.total_out;
  inflateEnd(&zs);
  SPADE_CHECK(rc == Z_STREAM_END && produced == size, what, ": corrupt deflate data (truncated file?)");
  return out;
#else
  (void)raw;
  (void)size;
  SPADE_THROW(what, ": the entry is deflated and this build has no zlib (install zlib1g-dev and rebuild)");
#endif
}

// ReadNpy reads files, so the entry goes through a private temporary file that is removed afterwards.
NpyArray ParseNpyBytes(const std::string& bytes) {
  std::random_device rd;
  const auto tmp = std::filesystem::temp_directory_path() /
                   ("spade_npz_" + std::to_string(rd()) + "_" + std::to_string(rd()) + ".npy");
  WriteBytesAtomically(tmp.string(), bytes);
  try {
    NpyArray a = ReadNpy(tmp.string());
    std::filesystem::remove(tmp);
    return a;
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

}  // namespace

bool NpzDeflateSupported() {
#ifdef SPADE_HAVE_ZLIB
  return true;
#else
  return false;
#endif
}

NpyArray ReadNpzArray(const std::string& path, const std::string& entry) {
  SPADE_CHECK(FileExists(path), path, ": no such file");
  const ZipArchive zip = ZipArchive::Open(path);
  const ZipEntry* e = nullptr;
  if (entry.empty()) {
    SPADE_CHECK(zip.entries().size() == 1, path, ": holds ", zip.entries().size(),
                " arrays; name the entry to read");
    e = &zip.entries().front();
  } else {
    e = zip.Find(entry);
    if (!e) e = zip.Find(entry + ".npy");
    if (!e) {
      std::string names;
      for (const auto& x : zip.entries()) names += (names.empty() ? "" : ", ") + x.name;
      SPADE_THROW(path, ": no entry '", entry, "' (entries: ", names, ")");
    }
  }
  const std::string what = path + " entry " + e->name;
  SPADE_CHECK(e->method == 0 || e->method == 8, what, ": unsupported zip compression method ", e->method);
  if (e->method == 0) return ParseNpyBytes(std::string(zip.Read(*e)));
  const std::string bytes = ReadFileToString(path);
  SPADE_CHECK(e->data_offset + e->compressed_size <= bytes.size(), what, ": truncated");
  return ParseNpyBytes(Inflate(std::string_view(bytes).substr(e->data_offset, e->compressed_size), e->size, what));
}

}  // namespace spade
