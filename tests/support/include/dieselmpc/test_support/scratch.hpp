// The tests' shared setup: a scratch folder per test and reading a file whole (one copy instead of one per
// suite). Header-only: every suite links dieselmpc::test_support.
#pragma once

#include <stdlib.h>  // mkdtemp

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>

namespace dieselmpc::test_support {

// A fresh, empty folder <tmp>/<prefix>-XXXXXX (mkdtemp: unique across processes and tests running in
// parallel), removed with everything in it when the object goes.
class Scratch {
public:
  explicit Scratch(const std::string& prefix = "dmpc-test") {
    std::string templ = (std::filesystem::temp_directory_path() / (prefix + "-XXXXXX")).string();
    if (!::mkdtemp(templ.data())) throw std::runtime_error("mkdtemp failed for " + templ);
    path_ = templ;
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  Scratch(const Scratch&) = delete;
  Scratch& operator=(const Scratch&) = delete;

  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

private:
  std::filesystem::path path_;
};

// The bytes of `file`; empty when it cannot be read (tests then fail on what they expected in it).
inline std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace dieselmpc::test_support
