#pragma once
// ECU base maps of the fuel system as functions of (N_e, w_inj): rail pressure, main SOI and pilot
// quantity from a table (resources/dieselairpath/fuel_system_maps.csv), bilinear interpolation clamped at
// the table edges; the main quantity is the rest of the commanded fuel: q_main = w_inj/rho_fuel - q_pilot.
#include <string>
#include <vector>

namespace dieselmpc::airpath {

struct FuelSystemCommand {
  double p_rail_MPa;
  double soi_main_degBTDC;  // positive = before TDC
  double q_main_mm3;        // per stroke
  double q_pilot_mm3;       // per stroke
};

class FuelSystemMaps {
 public:
  // Throws ResourceFileError (file:line) for a malformed or non-rectangular table, non-ascending axes,
  // non-finite or negative values. rho_fuel_kg_m3 converts mg to mm3:
  // q [mm3] = 1e3 * w [mg] / rho [kg/m3].
  static FuelSystemMaps load(const std::string& path, double rho_fuel_kg_m3);
  static FuelSystemMaps parse(const std::string& text, const std::string& source, double rho_fuel_kg_m3);

  // Inputs outside the table are clamped to its edges. Non-finite inputs throw InvalidInputError.
  // dn_t_dt_rpm_s, the turbo-speed gradient, drives the ECU's tip-in pilot correction: while the turbo
  // spools up the charge lags the fuel (longer ignition delay), so the pilot is raised to keep the main
  // combustion's pressure rise (noise) down. Zero in steady state, so there the pilot is the map's.
  FuelSystemCommand evaluate(double N_e_rpm, double w_inj_mg, double dn_t_dt_rpm_s = 0) const;

  // The correction: +kPilotGain_mm3_per_rpm_s per rpm/s of turbo acceleration, at most kPilotBoostMax_mm3.
  static constexpr double kPilotGain_mm3_per_rpm_s = 1.0 / 20000.0;
  static constexpr double kPilotBoostMax_mm3 = 1.5;

  const std::vector<double>& speeds_rpm() const { return speeds_; }
  const std::vector<double>& fuels_mg() const { return fuels_; }
  double rho_fuel_kg_m3() const { return rho_; }

 private:
  std::vector<double> speeds_, fuels_;
  std::vector<double> p_rail_, soi_, q_pilot_;  // row-major [speed][fuel]
  double rho_ = 0;
};

}  // namespace dieselmpc::airpath
