// A minimal zip archive reader and writer (torch.save checkpoints, NumPy .npz): the writer stores every entry (no
// compression) with its data 64-byte aligned, as torch.save does, and ZIP64 end records when the archive is large;
// the reader returns stored entries (npz.h inflates deflated ones from data_offset). No LibTorch here.
//
// Reader: the end-of-central-directory record (and the ZIP64 end record when the 32-bit fields are saturated)
// gives the central directory; each central entry gives the local header, whose name and extra field lengths give
// the data offset. Every offset and size is checked against the file size before use; a compressed entry, an
// encrypted entry or a CRC-32 mismatch throws spade::Error naming the file and the entry.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace spade {

struct ZipEntry {
  std::string name;
  uint16_t method = 0;        // 0 = stored; anything else is refused when the entry is read
  uint16_t flags = 0;         // general purpose flags (bit 0 = encrypted)
  uint32_t crc32 = 0;
  uint64_t compressed_size = 0;
  uint64_t size = 0;          // uncompressed size in bytes
  uint64_t header_offset = 0; // offset of the local file header
  uint64_t data_offset = 0;   // offset of the first data byte
};

class ZipArchive {
 public:
  // Reads the whole file into memory and parses its directory; throws spade::Error naming path on any problem.
  static ZipArchive Open(const std::string& path);
  // Parses an archive held in memory; `name` is used in error messages.
  static ZipArchive FromBytes(std::string bytes, const std::string& name);

  const std::string& name() const { return name_; }
  const std::vector<ZipEntry>& entries() const { return entries_; }
  // The entry called `entry_name`, or nullptr.
  const ZipEntry* Find(const std::string& entry_name) const;
  // The stored bytes of an entry (a view into the archive's memory, valid while the archive lives); checks the
  // method, the sizes and, when verify_crc, the CRC-32.
  std::string_view Read(const ZipEntry& entry, bool verify_crc = true) const;
  std::string_view Read(const std::string& entry_name, bool verify_crc = true) const;

 private:
  std::string name_;
  std::shared_ptr<const std::string> bytes_;
  std::vector<ZipEntry> entries_;
};

// CRC-32 (IEEE 802.3, the zip checksum) of data, continuing from `crc` (0 to start).
uint32_t Crc32(std::string_view data, uint32_t crc = 0);

// Streams a zip archive of stored entries to `out`, each entry's data aligned to `alignment` bytes by padding the
// local header's extra field (as PyTorch's writer does). ZIP64 records are written when an offset or size needs
// them, or always when force_zip64.
class ZipWriter {
 public:
  explicit ZipWriter(std::ostream& out, uint64_t alignment = 64, bool force_zip64 = false);
  void Add(const std::string& entry_name, std::string_view data);
  // Writes the central directory and the end records; nothing may be added afterwards.
  void Finish();

 private:
  void Put(std::string_view bytes);
  std::ostream& out_;
  uint64_t alignment_;
  bool force_zip64_;
  uint64_t offset_ = 0;
  std::vector<ZipEntry> entries_;
  bool finished_ = false;
};

}  // namespace spade
