// Shared by the paper tests: a scratch folder per test process, the shipped study's options, running the
// CLI, Markdown table parsing.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "paper/plan.hpp"

namespace paper_test {

namespace fs = std::filesystem;

// A fresh folder under $TMPDIR, removed at the end of the test.
class Scratch {
public:
  Scratch();
  ~Scratch();
  const fs::path& path() const { return dir_; }
  fs::path operator/(const std::string& s) const { return dir_ / s; }

private:
  fs::path dir_;
};

// The defaults of `dieselmpc paper` (shipped system, tunings, calibration; FMUs of this build).
dieselmpc::paper::StudyOptions shipped_options(const fs::path& out);

// Runs `dieselmpc ARGS` with stderr merged into `output`; returns the exit status.
int run_cli(const std::string& args, std::string& output);

std::string read_text(const fs::path& file);

// Every Markdown table in `text`: rows of cells (header first; the --- separator row dropped).
using MdTable = std::vector<std::vector<std::string>>;
std::vector<MdTable> markdown_tables(const std::string& text);

}  // namespace paper_test
