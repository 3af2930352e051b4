// Shared by the paper tests: a scratch folder per test process, the shipped study's options, running the
// CLI, Markdown table parsing.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "dieselmpc/test_support/scratch.hpp"
#include "dieselmpc/paper/plan.hpp"

namespace paper_test {

namespace fs = std::filesystem;

// A fresh folder under $TMPDIR, removed at the end of the test; reading a file whole (the shared test setup).
using dieselmpc::test_support::Scratch;
using dieselmpc::test_support::read_text;

// The defaults of `dieselmpc paper` (shipped system, tunings, calibration; FMUs of this build, their units run
// in-process: tests/support in_process_units).
dieselmpc::paper::StudyOptions shipped_options(const fs::path& out);

// Runs `dieselmpc ARGS` with stderr merged into `output`; returns the exit status.
int run_cli(const std::string& args, std::string& output);
// The same with $DIESELMPC_DATA_DIR set to `data_dir` (the command's resources/, cycles/ and fmus/).
int run_cli_in(const fs::path& data_dir, const std::string& args, std::string& output);

// Every Markdown table in `text`: rows of cells (header first; the --- separator row dropped).
using MdTable = std::vector<std::vector<std::string>>;
std::vector<MdTable> markdown_tables(const std::string& text);

}  // namespace paper_test
