#include "dieselmpc/identify/command.hpp"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "dieselmpc/datadir/datadir.hpp"

#include "dieselmpc/calibration/tables.hpp"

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
  } else {
    b = provisional_baseline();
  }
  if (!speeds.empty()) b.N_e_rpm = speeds;
  if (!fuels.empty()) b.w_inj_mg = fuels;
  return b;
}

}  // namespace dieselmpc::identify

