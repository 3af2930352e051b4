#include "paper_testkit.hpp"
#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/test_support/in_process_units.hpp"
#include "dieselmpc/test_support/shell.hpp"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace paper_test {

// The study, not the FMU binaries: every run of this binary has the units in-process (no dlopen); the tests'
// broken or foreign FMUs still load from their archives.
const dieselmpc::test_support::UnitsInProcess kUnitsInProcess;

dieselmpc::paper::StudyOptions shipped_options(const fs::path& out) {
  dieselmpc::paper::StudyOptions o;
  const fs::path src = DMPC_TEST_SOURCE_DIR;
  o.out_dir = out;
  o.system_file = src / "resources/systems/closed_loop.ssd";
  o.fmu_dir = fs::path(DMPC_TEST_FMU_DIR);
  o.tuning_dir = src / "resources/hierarchicalmpc";
  o.calibration_dir = src / "resources/calibration";
  o.resources_dir = src / "resources";
  return o;
}

int run_cli(const std::string& args, std::string& output) {
  return dieselmpc::test_support::run_shell(std::string(DMPC_TEST_CLI) + " " + args, output);
}

int run_cli_in(const fs::path& data_dir, const std::string& args, std::string& output) {
  return dieselmpc::test_support::run_shell("DIESELMPC_DATA_DIR='" + data_dir.string() + "' " + DMPC_TEST_CLI + " " + args,
                                            output);
}

std::vector<MdTable> markdown_tables(const std::string& text) {
  std::vector<MdTable> out;
  std::istringstream is(text);
  std::string line;
  bool in_table = false;
  while (std::getline(is, line)) {
    if (line.size() < 2 || line[0] != '|') {
      in_table = false;
      continue;
    }
    std::vector<std::string> cells;
    std::size_t i = 1;
    while (i < line.size()) {
      const std::size_t j = line.find('|', i);
      if (j == std::string::npos) break;
      std::string c = line.substr(i, j - i);
      c.erase(0, c.find_first_not_of(' '));
      c.erase(c.find_last_not_of(' ') + 1);
      cells.push_back(c);
      i = j + 1;
    }
    if (!in_table) out.emplace_back();
    in_table = true;
    const bool separator = !cells.empty() && cells[0].find("---") != std::string::npos;
    if (!separator) out.back().push_back(cells);
  }
  return out;
}

}  // namespace paper_test
