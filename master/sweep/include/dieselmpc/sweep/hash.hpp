// Content fingerprints for the sweep's manifest and result files: 64-bit FNV-1a. They tell a result of
// this spec and binary from one of another (and a truncated file from a whole one); not a security hash.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace dieselmpc::sweep {

inline constexpr std::uint64_t kFnvOffset = 0xcbf29ce484222325ull;

std::uint64_t fnv1a64(std::string_view bytes, std::uint64_t h = kFnvOffset);
// The file's bytes; throws SweepError naming the file when it cannot be read.
std::uint64_t fnv1a64_file(const std::filesystem::path& file, std::uint64_t h = kFnvOffset);
std::string hex64(std::uint64_t v);  // 16 lower-case hex digits

}  // namespace dieselmpc::sweep
