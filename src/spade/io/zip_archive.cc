#include "spade/io/zip_archive.h"

#include <array>
#include <limits>
#include <ostream>
#include <set>

#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

namespace {

constexpr uint32_t kLocalSig = 0x04034b50;
constexpr uint32_t kCentralSig = 0x02014b50;
constexpr uint32_t kEndSig = 0x06054b50;
constexpr uint32_t kZip64EndSig = 0x06064b50;
constexpr uint32_t kZip64LocatorSig = 0x07064b50;
constexpr uint16_t kZip64ExtraId = 0x0001;
constexpr uint16_t kPaddingExtraId = 0x4246;  // "FB", the id PyTorch's writer uses for alignment padding
constexpr size_t kLocalSize = 30, kCentralSize = 46, kEndSize = 22, kZip64EndSize = 56, kLocatorSize = 20;

// Bounds-checked little-endian reads from the archive bytes.
class Reader {
 public:
  Reader(const std::string& bytes, const std::string& name) : bytes_(bytes), name_(name) {}
  void Need(uint64_t offset, uint64_t count, const char* what) const {
    SPADE_CHECK(offset <= bytes_.size() && count <= bytes_.size() - offset, name_, ": truncated zip archive (",
                what, " at byte ", offset, " needs ", count, " bytes, file has ", bytes_.size(), ")");
  }
  uint64_t Le(uint64_t offset, int n) const {
    uint64_t v = 0;
    for (int i = n - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(bytes_[offset + i]);
    return v;
  }
  uint16_t U16(uint64_t o) const { return static_cast<uint16_t>(Le(o, 2)); }
  uint32_t U32(uint64_t o) const { return static_cast<uint32_t>(Le(o, 4)); }
  uint64_t U64(uint64_t o) const { return Le(o, 8); }
  size_t size() const { return bytes_.size(); }

 private:
  const std::string& bytes_;
  const std::string& name_;
};

const std::array<uint32_t, 256>& CrcTable() {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  return table;
}

void PutLe(std::string& out, uint64_t v, int n) {
  for (int i = 0; i < n; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}

}  // namespace

uint32_t Crc32(std::string_view data, uint32_t crc) {
  const auto& t = CrcTable();
  uint32_t c = ~crc;
  for (unsigned char b : data) c = t[(c ^ b) & 0xFF] ^ (c >> 8);
  return ~c;
}

ZipArchive ZipArchive::Open(const std::string& path) { return FromBytes(ReadFileToString(path), path); }

ZipArchive ZipArchive::FromBytes(std::string bytes, const std::string& name) {
  ZipArchive zip;
  zip.name_ = name;
  auto owned = std::make_shared<std::string>(std::move(bytes));
  zip.bytes_ = owned;
  const Reader r(*owned, zip.name_);
  const uint64_t file_size = r.size();
  SPADE_CHECK(file_size >= kEndSize, name, ": not a zip archive (", file_size, " bytes, too short)");

  // The end record sits in the last 22 + 65535 bytes; take the last candidate whose comment ends the file.
  uint64_t end = std::numeric_limits<uint64_t>::max();
  const uint64_t lowest = file_size > kEndSize + 0xFFFF ? file_size - kEndSize - 0xFFFF : 0;
  for (uint64_t o = file_size - kEndSize + 1; o-- > lowest;) {
    if (r.U32(o) == kEndSig && o + kEndSize + r.U16(o + 20) == file_size) {
      end = o;
      break;
    }
  }
  SPADE_CHECK(end != std::numeric_limits<uint64_t>::max(), name,
              ": not a zip archive or truncated (no end-of-central-directory record)");
  SPADE_CHECK(r.U16(end + 4) == 0 && r.U16(end + 6) == 0, name, ": multi-disk zip archives are not supported");
  uint64_t count = r.U16(end + 10);
  uint64_t cd_size = r.U32(end + 12);
  uint64_t cd_offset = r.U32(end + 16);
  if (count == 0xFFFF || cd_size == 0xFFFFFFFF || cd_offset == 0xFFFFFFFF) {
    SPADE_CHECK(end >= kLocatorSize && r.U32(end - kLocatorSize) == kZip64LocatorSig, name,
                ": zip end record needs ZIP64 but the ZIP64 locator is missing");
    const uint64_t z64 = r.U64(end - kLocatorSize + 8);
    r.Need(z64, kZip64EndSize, "ZIP64 end record");
    SPADE_CHECK(r.U32(z64) == kZip64EndSig, name, ": bad ZIP64 end record signature at byte ", z64);
    count = r.U64(z64 + 32);
    cd_size = r.U64(z64 + 40);
    cd_offset = r.U64(z64 + 48);
  }
  r.Need(cd_offset, cd_size, "central directory");
  SPADE_CHECK(count <= cd_size / kCentralSize, name, ": central directory claims ", count,
              " entries but holds only ", cd_size, " bytes");

  std::set<std::string> names;
  uint64_t p = cd_offset;
  const uint64_t cd_end = cd_offset + cd_size;
  for (uint64_t k = 0; k < count; ++k) {
    SPADE_CHECK(p + kCentralSize <= cd_end, name, ": central directory entry ", k, " runs past its end");
    SPADE_CHECK(r.U32(p) == kCentralSig, name, ": bad central directory signature at byte ", p);
    ZipEntry e;
    e.flags = r.U16(p + 8);
    e.method = r.U16(p + 10);
    e.crc32 = r.U32(p + 16);
    e.compressed_size = r.U32(p + 20);
    e.size = r.U32(p + 24);
    const uint64_t name_len = r.U16(p + 28), extra_len = r.U16(p + 30), comment_len = r.U16(p + 32);
    e.header_offset = r.U32(p + 42);
    const uint64_t var_len = name_len + extra_len + comment_len;
    SPADE_CHECK(p + kCentralSize + var_len <= cd_end, name, ": central directory entry ", k, " runs past its end");
    e.name.assign(owned->data() + p + kCentralSize, name_len);
    // ZIP64 extended information: the saturated fields, in this order.
    uint64_t x = p + kCentralSize + name_len;
    const uint64_t x_end = x + extra_len;
    while (x + 4 <= x_end) {
      const uint16_t id = r.U16(x), len = r.U16(x + 2);
      SPADE_CHECK(x + 4 + len <= x_end, name, ": entry '", e.name, "' has a malformed extra field");
      if (id == kZip64ExtraId) {
        uint64_t f = x + 4;
        auto take = [&](uint64_t& field) {
          SPADE_CHECK(f + 8 <= x + 4 + len, name, ": entry '", e.name, "' has a short ZIP64 extra field");
          field = r.U64(f);
          f += 8;
        };
        if (e.size == 0xFFFFFFFF) take(e.size);
        if (e.compressed_size == 0xFFFFFFFF) take(e.compressed_size);
        if (e.header_offset == 0xFFFFFFFF) take(e.header_offset);
      }
      x += 4 + len;
    }
    p += kCentralSize + var_len;

    r.Need(e.header_offset, kLocalSize, "local file header");
    SPADE_CHECK(r.U32(e.header_offset) == kLocalSig, name, ": entry '", e.name,
                "' has a bad local header signature at byte ", e.header_offset);
    const uint64_t local_name_len = r.U16(e.header_offset + 26), local_extra_len = r.U16(e.header_offset + 28);
    r.Need(e.header_offset + kLocalSize, local_name_len, "local file name");
    SPADE_CHECK(local_name_len == name_len &&
                    owned->compare(e.header_offset + kLocalSize, name_len, e.name) == 0,
                name, ": entry '", e.name, "': local header names a different file");
    e.data_offset = e.header_offset + kLocalSize + local_name_len + local_extra_len;
    r.Need(e.data_offset, e.compressed_size, "entry data");
    SPADE_CHECK(names.insert(e.name).second, name, ": duplicate entry '", e.name, "'");
    zip.entries_.push_back(std::move(e));
  }
  return zip;
}

const ZipEntry* ZipArchive::Find(const std::string& entry_name) const {
  for (const ZipEntry& e : entries_)
    if (e.name == entry_name) return &e;
  return nullptr;
}

std::string_view ZipArchive::Read(const ZipEntry& e, bool verify_crc) const {
  SPADE_CHECK((e.flags & 1) == 0, name_, ": entry '", e.name, "' is encrypted");
  SPADE_CHECK(e.method == 0, name_, ": entry '", e.name, "' is compressed (method ", e.method,
              "); torch.save writes stored entries only, so re-save the file without compression");
  SPADE_CHECK(e.compressed_size == e.size, name_, ": entry '", e.name, "' is stored but its sizes differ (",
              e.compressed_size, " vs ", e.size, ")");
  SPADE_CHECK(e.data_offset <= bytes_->size() && e.size <= bytes_->size() - e.data_offset, name_, ": entry '",
              e.name, "' runs past the end of the file");
  const std::string_view data(bytes_->data() + e.data_offset, e.size);
  if (verify_crc) {
    const uint32_t crc = Crc32(data);
    SPADE_CHECK(crc == e.crc32, name_, ": entry '", e.name, "' is corrupt (CRC-32 ", crc, ", directory says ",
                e.crc32, ")");
  }
  return data;
}

std::string_view ZipArchive::Read(const std::string& entry_name, bool verify_crc) const {
  const ZipEntry* e = Find(entry_name);
  SPADE_CHECK(e != nullptr, name_, ": no entry '", entry_name, "' in the zip archive");
  return Read(*e, verify_crc);
}

ZipWriter::ZipWriter(std::ostream& out, uint64_t alignment, bool force_zip64)
    : out_(out), alignment_(alignment), force_zip64_(force_zip64) {
  SPADE_CHECK(alignment_ >= 1 && alignment_ <= 0x8000, "ZipWriter: alignment ", alignment_, " out of range");
}

void ZipWriter::Put(std::string_view bytes) {
  out_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  SPADE_CHECK(out_.good(), "ZipWriter: write failed after ", offset_, " bytes");
  offset_ += bytes.size();
}

void ZipWriter::Add(const std::string& entry_name, std::string_view data) {
  SPADE_CHECK(!finished_, "ZipWriter: Add after Finish");
  SPADE_CHECK(!entry_name.empty() && entry_name.size() <= 0xFFFF, "ZipWriter: bad entry name '", entry_name, "'");
  ZipEntry e;
  e.name = entry_name;
  e.crc32 = Crc32(data);
  e.size = e.compressed_size = data.size();
  e.header_offset = offset_;
  const bool zip64 = force_zip64_ || data.size() >= 0xFFFFFFFFull;
  std::string extra;
  if (zip64) {
    PutLe(extra, kZip64ExtraId, 2);
    PutLe(extra, 16, 2);
    PutLe(extra, e.size, 8);
    PutLe(extra, e.compressed_size, 8);
  }
  const uint64_t base = offset_ + kLocalSize + entry_name.size() + extra.size() + 4;
  const uint64_t pad = (alignment_ - base % alignment_) % alignment_;
  PutLe(extra, kPaddingExtraId, 2);
  PutLe(extra, pad, 2);
  extra.append(pad, 'Z');
  std::string h;
  PutLe(h, kLocalSig, 4);
  PutLe(h, zip64 ? 45 : 20, 2);  // version needed
  PutLe(h, 0, 2);                // flags
  PutLe(h, 0, 2);                // method: stored
  PutLe(h, 0, 2);                // time
  PutLe(h, 0x21, 2);             // date 1980-01-01
  PutLe(h, e.crc32, 4);
  PutLe(h, zip64 ? 0xFFFFFFFFull : e.size, 4);
  PutLe(h, zip64 ? 0xFFFFFFFFull : e.size, 4);
  PutLe(h, entry_name.size(), 2);
  PutLe(h, extra.size(), 2);
  h += entry_name;
  h += extra;
  Put(h);
  e.data_offset = offset_;
  Put(data);
  entries_.push_back(std::move(e));
}

void ZipWriter::Finish() {
  SPADE_CHECK(!finished_, "ZipWriter: Finish called twice");
  finished_ = true;
  const uint64_t cd_offset = offset_;
  bool any64 = force_zip64_ || entries_.size() >= 0xFFFF;
  for (const ZipEntry& e : entries_) {
    const bool big_size = force_zip64_ || e.size >= 0xFFFFFFFFull;
    const bool big_offset = force_zip64_ || e.header_offset >= 0xFFFFFFFFull;
    any64 = any64 || big_size || big_offset;
    std::string extra;
    if (big_size || big_offset) {
      PutLe(extra, kZip64ExtraId, 2);
      PutLe(extra, (big_size ? 16 : 0) + (big_offset ? 8 : 0), 2);
      if (big_size) {
        PutLe(extra, e.size, 8);
        PutLe(extra, e.compressed_size, 8);
      }
      if (big_offset) PutLe(extra, e.header_offset, 8);
    }
    std::string c;
    PutLe(c, kCentralSig, 4);
    PutLe(c, 45, 2);  // version made by
    PutLe(c, any64 ? 45 : 20, 2);
    PutLe(c, 0, 2);
    PutLe(c, 0, 2);
    PutLe(c, 0, 2);
    PutLe(c, 0x21, 2);
    PutLe(c, e.crc32, 4);
    PutLe(c, big_size ? 0xFFFFFFFFull : e.size, 4);
    PutLe(c, big_size ? 0xFFFFFFFFull : e.size, 4);
    PutLe(c, e.name.size(), 2);
    PutLe(c, extra.size(), 2);
    PutLe(c, 0, 2);  // comment
    PutLe(c, 0, 2);  // disk
    PutLe(c, 0, 2);  // internal attributes
    PutLe(c, 0, 4);  // external attributes
    PutLe(c, big_offset ? 0xFFFFFFFFull : e.header_offset, 4);
    c += e.name;
    c += extra;
    Put(c);
  }
  const uint64_t cd_size = offset_ - cd_offset;
  any64 = any64 || cd_offset >= 0xFFFFFFFFull || cd_size >= 0xFFFFFFFFull;
  std::string t;
  if (any64) {
    const uint64_t z64 = offset_;
    PutLe(t, kZip64EndSig, 4);
    PutLe(t, kZip64EndSize - 12, 8);
    PutLe(t, 45, 2);
    PutLe(t, 45, 2);
    PutLe(t, 0, 4);
    PutLe(t, 0, 4);
    PutLe(t, entries_.size(), 8);
    PutLe(t, entries_.size(), 8);
    PutLe(t, cd_size, 8);
    PutLe(t, cd_offset, 8);
    PutLe(t, kZip64LocatorSig, 4);
    PutLe(t, 0, 4);
    PutLe(t, z64, 8);
    PutLe(t, 1, 4);
  }
  PutLe(t, kEndSig, 4);
  PutLe(t, 0, 2);
  PutLe(t, 0, 2);
  PutLe(t, any64 ? 0xFFFF : entries_.size(), 2);
  PutLe(t, any64 ? 0xFFFF : entries_.size(), 2);
  PutLe(t, any64 ? 0xFFFFFFFFull : cd_size, 4);
  PutLe(t, any64 ? 0xFFFFFFFFull : cd_offset, 4);
  PutLe(t, 0, 2);
  Put(t);
  out_.flush();
}

}  // namespace spade
