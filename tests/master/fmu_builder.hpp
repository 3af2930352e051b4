// Test helpers: the fixture FMUs, and building (broken) FMU archives with libzip or by hand.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "dieselmpc/test_support/scratch.hpp"

namespace dmpc_test {

namespace fs = std::filesystem;

fs::path fixture_dir();                 // where tests/fixtures put Gain.fmu, Integrator.fmu, ...
fs::path fixture(const std::string& n);  // fixture_dir() / n, which must exist
fs::path nocancel_library();            // Gain.so without fmi2CancelStep
fs::path crash_library();               // Gain.so whose fmi2DoStep raises SIGSEGV
fs::path hang_library();                // Gain.so whose fmi2DoStep never returns
// Gain.so variants (tests/fixtures/CMakeLists.txt): "crash", "hang", "exit" (in fmi2DoStep from
// t = 0.25 s on), "crash_instantiate", "crash_load", "hang_load" (library constructor).
fs::path broken_gain_library(const std::string& variant);
// Gain.fmu with that variant's binary, written to dst.
fs::path broken_gain_fmu(const std::string& variant, const fs::path& dst);
fs::path shared_dir();                  // DIESELMPC_SHARED_DIR (may not exist)

// A fresh folder, removed at the end of the test (the shared test setup).
using Scratch = dieselmpc::test_support::Scratch;

struct Entry {
  std::string name;
  std::string data;
  unsigned mode = 0100644;  // unix mode in the external attributes (S_IFLNK | 0777 for a symlink)
};

std::vector<Entry> read_zip(const fs::path& zip);
void write_zip(const fs::path& zip, const std::vector<Entry>& entries);  // via libzip
// Stored (uncompressed) zip written byte by byte: allows what libzip refuses (duplicate names).
void write_raw_zip(const fs::path& zip, const std::vector<Entry>& entries);

std::string read_file(const fs::path& p);
void write_file(const fs::path& p, const std::string& text);
// Replaces the first `from` with `to`; throws when `from` is absent (so a test cannot pass vacuously).
std::string replace(std::string s, const std::string& from, const std::string& to);
// Copies fixture `name` (e.g. "Gain.fmu") to `dst` with its modelDescription.xml edited by f.
template <class F>
fs::path edited_fmu(const std::string& name, const fs::path& dst, F f) {
  auto entries = read_zip(fixture(name));
  for (auto& e : entries)
    if (e.name == "modelDescription.xml") e.data = f(e.data);
  write_zip(dst, entries);
  return dst;
}

// Runs a command, returns the exit status; stdout+stderr in `output`.
int run(const std::string& command, std::string& output);

}  // namespace dmpc_test
