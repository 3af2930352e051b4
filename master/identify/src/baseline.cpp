#include "dieselmpc/identify/command.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "dieselmpc/datadir/datadir.hpp"

#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/cycles/from_calibration.hpp"

namespace dieselmpc::identify {

namespace fs = std::filesystem;

std::string default_plant_fmu() { return (datadir::fmu_dir() / "DieselAirpath.fmu").string(); }
// The paper identifies from the plant and its emissions NN (Sec. 2.2).
std::string default_emissions_fmu() { return (datadir::fmu_dir() / "EmissionsNN.fmu").string(); }
std::string default_controller_fmu() { return (datadir::fmu_dir() / "HierarchicalMPC.fmu").string(); }
std::string default_controller_tuning() { return (datadir::resources_dir() / "hierarchicalmpc/baseline.ssv").string(); }
std::string default_calibration_dir() { return (datadir::resources_dir() / "calibration").string(); }

Baseline load_baseline(const std::string& dir, const std::vector<double>& speeds, const std::vector<double>& fuels,
                       bool force_provisional) {
  Baseline b;
  const fs::path file = fs::path(dir) / "baseline_calibration.csv";
  if (!force_provisional && fs::exists(file)) {
    auto cal = std::make_shared<calibrate::BaselineCalibration>(calibrate::BaselineCalibration::load(file));
    b.N_e_rpm = cal->N_e_axis_rpm();
    b.w_inj_mg = cal->w_inj_axis_mg();
    b.positions = [cal](double n, double w) { return std::pair{cal->u_egr_pct(n, w), cal->u_vgt_pct(n, w)}; };
    b.source = file.string();
    // The cycles' warm idle (600 rpm at zero torque: 6.45 mg on our engine), where the WHTC spends a fifth of its
    // time, as a grid point: interpolated between 500/700 rpm and 1/25 mg, the idle models made EMPC-B/D's EGR
    // command oscillate at idle (docs/identify.md, "Grid and baseline").
    const double n_idle = cycles::kDefaultIdle_rpm;
    if (n_idle > b.N_e_rpm.front() && n_idle < b.N_e_rpm.back() &&
        std::find(b.N_e_rpm.begin(), b.N_e_rpm.end(), n_idle) == b.N_e_rpm.end()) {
      b.N_e_rpm.push_back(n_idle);
      std::sort(b.N_e_rpm.begin(), b.N_e_rpm.end());
    }
    if (const fs::path map_file = fs::path(dir) / calibrate::kTorqueFuelFile; fs::exists(map_file)) {
      const double w_idle = calibrate::TorqueFuelMap::load(map_file).fuel_for_torque_mg(n_idle, 0.0);
      if (w_idle > b.w_inj_mg.front() && w_idle < b.w_inj_mg.back() &&
          std::find(b.w_inj_mg.begin(), b.w_inj_mg.end(), w_idle) == b.w_inj_mg.end()) {
        b.w_inj_mg.push_back(w_idle);
        std::sort(b.w_inj_mg.begin(), b.w_inj_mg.end());
      }
    }
  } else {
    b = provisional_baseline();
  }
  if (!speeds.empty()) b.N_e_rpm = speeds;
  if (!fuels.empty()) b.w_inj_mg = fuels;
  return b;
}

}  // namespace dieselmpc::identify

