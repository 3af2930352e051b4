// A file's CRC-32 (zlib's: lib/nnweights/crc32.hpp), the one way the master fingerprints a file: `train`'s
// dataset provenance and `paper`'s FMU resources (its figures compare with a zip directory's CRCs, which are
// the same algorithm), both written with crc32_hex.
#pragma once

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "dieselmpc/nnweights/crc32.hpp"

namespace dieselmpc {

// Read in 64 KiB pieces (a weights file is megabytes). Throws std::runtime_error naming the file when it
// cannot be opened or read.
inline std::uint32_t file_crc32(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error(file.string() + ": cannot open for its CRC-32: " + std::strerror(errno));
  std::vector<char> buf(1 << 16);
  std::uint32_t crc = 0;
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    crc = nn::crc32_update(crc, buf.data(), static_cast<std::size_t>(in.gcount()));
  }
  if (in.bad()) throw std::runtime_error(file.string() + ": read failed while taking its CRC-32");
  return crc;
}

// "1a2b3c4d": eight lower-case hex digits, as `unzip -v` shows a zip entry's CRC.
inline std::string crc32_hex(std::uint32_t crc) {
  char b[9];
  std::snprintf(b, sizeof b, "%08x", crc);
  return b;
}

}  // namespace dieselmpc
