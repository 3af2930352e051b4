#include "dieselmpc/cycles/shipped_scenario.hpp"

#include <memory>
#include <stdexcept>

#include "dieselmpc/calibration/tables.hpp"
#include "dieselmpc/cycles/cycle_table.hpp"
#include "dieselmpc/cycles/from_calibration.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::cycles {

ShippedScenario parse_shipped_scenario(std::string_view name) {
  if (name == "step-ramp" || name == "step_ramp") return ShippedScenario::StepRamp;
  if (name == "whtc") return ShippedScenario::Whtc;
  if (name == "ftp") return ShippedScenario::Ftp;
  throw std::invalid_argument("unknown scenario '" + std::string(name) + "' (known: step_ramp, whtc, ftp)");
}

std::string_view file_key(ShippedScenario s) {
  switch (s) {
    case ShippedScenario::StepRamp: return "step_ramp";
    case ShippedScenario::Whtc: return "whtc";
    case ShippedScenario::Ftp: return "ftp";
  }
  return "?";
}

Scenario make_shipped_scenario(ShippedScenario which, const ShippedScenarioOptions& o) {
  const fs::path dir = default_cycles_dir();
  auto map = std::make_shared<const calibrate::TorqueFuelMap>(
      calibrate::TorqueFuelMap::load(o.calibration_dir / calibrate::kTorqueFuelFile));
  const FuelMap fuel = fuel_map(map);
  if (which == ShippedScenario::StepRamp) {
    // Speeds inside the calibrated plant's range (the torque map's speed axis).
    auto sr = load_step_ramp(o.file.empty() ? dir / "step_ramp.csv" : o.file, map->grid().x().front(), map->grid().x().back());
    return step_ramp_scenario(sr, fuel, {o.step_s, o.warmup_s >= 0 ? o.warmup_s : kStepRampWarmup_s});
  }
  auto curve = std::make_shared<const calibrate::FullLoadCurve>(
      calibrate::FullLoadCurve::load(o.calibration_dir / calibrate::kFullLoadFile));
  const EngineCurves engine = engine_curves(curve, o.idle_rpm);
  const CycleTable table = which == ShippedScenario::Whtc ? load_whtc(o.file.empty() ? dir / "whtc.csv" : o.file)
                                                          : load_ftp(o.file.empty() ? dir / "ftp_hd.csv" : o.file);
  DenormalizeOptions d;
  d.whtc_motoring = o.whtc_motoring;
  const ReferenceCycle ref = denormalize(table, engine, d);
  return cycle_scenario(ref, engine, fuel, {o.step_s, o.warmup_s >= 0 ? o.warmup_s : kCycleWarmup_s});
}

}  // namespace dieselmpc::cycles
