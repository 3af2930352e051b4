#pragma once
// Shared fixtures of the dyno tests: the shipped test-cell system on the built FMUs, short procedure
// settings, scratch folders.
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/dyno/test_cell.hpp"

namespace dyno_test {

inline const dieselmpc::dyno::TestCell& cell() {
  static const dieselmpc::dyno::TestCell c([] {
    dieselmpc::dyno::CellConfig cfg;
    cfg.system_file = DMPC_TEST_RESOURCES_DIR "/dyno/test_cell.ssd";
    cfg.fmu_dir = DMPC_TEST_FMU_DIR;
    return cfg;
  }());
  return c;
}

// The cell with the controller in the loop (closed-loop segments), on the built FMUs.
inline const dieselmpc::dyno::TestCell& closed_loop_cell() {
  static const dieselmpc::dyno::TestCell c([] {
    dieselmpc::dyno::CellConfig cfg;
    cfg.system_file = DMPC_TEST_RESOURCES_DIR "/dyno/test_cell_closed_loop.ssd";
    cfg.fmu_dir = DMPC_TEST_FMU_DIR;
    return cfg;
  }());
  return c;
}

class Scratch {
public:
  Scratch() {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() / ("dyno-test-" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }

private:
  std::filesystem::path path_;
};

inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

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
