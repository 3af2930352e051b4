// CRC-32 (IEEE 802.3 / zlib / PNG polynomial, reflected 0xEDB88320, init and final xor 0xFFFFFFFF),
// so that a weights payload can be checked with any standard tool (e.g. Python's zlib.crc32).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace dieselmpc::nn {

// Continues a running CRC: crc32_update(0, a+b) == crc32_update(crc32_update(0, a), b).
std::uint32_t crc32_update(std::uint32_t crc, const void* data, std::size_t size);
inline std::uint32_t crc32(std::string_view bytes) { return crc32_update(0, bytes.data(), bytes.size()); }

}  // namespace dieselmpc::nn
