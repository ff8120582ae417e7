// Shared by the fuzz targets: the parsers take paths, so each input goes to a per-process file first.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

namespace spade::fuzz {

// Writes data to /dev/shm (RAM) under a per-process name with the given extension; returns the path.
inline std::string WriteInput(const uint8_t* data, size_t size, const std::string& ext) {
  const std::string path = "/dev/shm/spade_fuzz_" + std::to_string(getpid()) + ext;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

}  // namespace spade::fuzz
