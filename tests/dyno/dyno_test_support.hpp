#pragma once
// Shared fixtures of the dyno tests: the shipped test-cell system on the built FMUs, short procedure
// settings, scratch folders (test_support::Scratch).
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/dyno/test_cell.hpp"
#include "dieselmpc/test_support/scratch.hpp"

namespace dyno_test {

// A test cell on the built FMUs, from one of the shipped system files in resources/dyno.
inline dieselmpc::dyno::CellConfig cell_config(const char* system_file_in_resources) {
  dieselmpc::dyno::CellConfig cfg;
  cfg.system_file = std::string(DMPC_TEST_RESOURCES_DIR) + "/dyno/" + system_file_in_resources;
  cfg.fmu_dir = DMPC_TEST_FMU_DIR;
  return cfg;
}

inline const dieselmpc::dyno::TestCell& cell() {
  static const dieselmpc::dyno::TestCell c(cell_config("test_cell.ssd"));
  return c;
}

// The cell with the controller in the loop (closed-loop segments).
inline const dieselmpc::dyno::TestCell& closed_loop_cell() {
  static const dieselmpc::dyno::TestCell c(cell_config("test_cell_closed_loop.ssd"));
  return c;
}

// The same with the emissions network of the FMU folder in the controller's loop (test_cell_closed_loop_nn.ssd).
inline const dieselmpc::dyno::TestCell& closed_loop_nn_cell() {
  static const dieselmpc::dyno::TestCell c(cell_config("test_cell_closed_loop_nn.ssd"));
  return c;
}

using dieselmpc::test_support::read_text;
using dieselmpc::test_support::Scratch;

// The shipped fuel-system map with the main SOI moved to 40 deg BTDC at and below `n_max` rpm: outside the
// emissions unit's range (-20..30 deg BTDC), so every point there fails in the cell.
inline std::filesystem::path broken_fuel_map(const std::filesystem::path& dir, double n_max) {
  std::ifstream in(DMPC_TEST_RESOURCES_DIR "/dieselairpath/fuel_system_maps.csv");
  std::ofstream out(dir / "broken_fuel_map.csv");
  std::string line;
  int changed = 0;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] >= '0' && line[0] <= '9') {
      std::stringstream ss(line);
      std::string n, w, rail, soi, pilot;
      std::getline(ss, n, ',');
      std::getline(ss, w, ',');
      std::getline(ss, rail, ',');
      std::getline(ss, soi, ',');
      std::getline(ss, pilot, ',');
      if (std::stod(n) <= n_max) {
        line = n + "," + w + "," + rail + ",40.000," + pilot;
        ++changed;
      }
    }
    out << line << "\n";
  }
  if (changed == 0) throw std::runtime_error("broken_fuel_map: no row changed (map layout changed?)");
  return dir / "broken_fuel_map.csv";
}

}  // namespace dyno_test
