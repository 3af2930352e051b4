// Reading a whole file whose name comes from outside (an FMU parameter, a command-line argument)
// with an upper bound: a parameter set to /dev/zero or a 10 GB file must fail with a message, not
// read until memory runs out. Header-only so that the plain model libraries can use it too.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

namespace dieselmpc::text {

// The file's bytes; throws Error(path + ": <what is wrong> (<kind>)") when it is a directory, cannot
// be opened or read, or holds more than `max_bytes`. `kind` names the file in messages ("engine
// parameter file").
template <class Error>
std::string read_bounded(const std::filesystem::path& path, std::uint64_t max_bytes, const std::string& kind) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw Error(path.string() + ": is a directory, not a " + kind);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open the " + kind);
  std::string out;
  char chunk[1 << 16];
  while (in) {
    in.read(chunk, sizeof chunk);
    out.append(chunk, static_cast<std::size_t>(in.gcount()));
    if (out.size() > max_bytes)
      throw Error(path.string() + ": more than " + std::to_string(max_bytes) + " bytes, too large for a " + kind +
                  " (a device such as /dev/zero, or the wrong file?)");
  }
  if (in.bad()) throw Error(path.string() + ": read error in the " + kind);
  return out;
}

}  // namespace dieselmpc::text
