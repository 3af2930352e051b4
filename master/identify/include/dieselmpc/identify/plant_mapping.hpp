// The identification system: any plant FMU + any emissions FMU, connected through the master, with the
// variables the identification needs found through a name mapping (defaults = the project's names), so a
// vendor plant (a GT-Power export, ...) can be re-identified without renaming anything.
//
// Roles and their defaults (interface units of DESIGN.md; a variable declaring another unit of the same
// dimension is converted by the master on connections, the roles read below must be in these units):
//   plant inputs   N_e [rpm], w_inj [mg/stroke], u_egr [%, 0 = closed], u_vgt [%, 100 = fully open]
//   plant outputs  p_im [kPa], chi_egr [%]
//   emissions out  NOx [ppm], soot [%]
// Every input of the emissions FMU is fed, in this order of precedence, by: an explicit `--connect in=src`
// (src = a plant output name, or one of the four plant-input roles to share the command), the plant output of
// the same name, or — when its name is a plant-input role — the command the plant receives.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "dieselmpc/system/system.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::identify {

struct SystemConfig {
  std::filesystem::path plant_fmu;
  std::filesystem::path emissions_fmu;
  std::map<std::string, std::string> names;     // role -> variable name (unset roles: the role name)
  std::map<std::string, std::string> connect;   // emissions input -> source (plant output or plant-input role)
  std::vector<std::string> params;              // "plant.var=value", "emissions.var=value"
};

inline constexpr const char* kPlant = "plant";
inline constexpr const char* kEmissions = "emissions";
// The roles, in the order used everywhere.
inline const std::vector<std::string>& plant_input_roles() {
  static const std::vector<std::string> r{signals::N_e, signals::w_inj, signals::u_egr, signals::u_vgt};
  return r;
}
inline const std::vector<std::string>& plant_output_roles() {
  static const std::vector<std::string> r{signals::p_im, signals::chi_egr};
  return r;
}
inline const std::vector<std::string>& emissions_output_roles() {
  static const std::vector<std::string> r{signals::NOx, signals::soot};
  return r;
}
// Optional plant outputs saying what the plant applied of the fuel and actuator commands (after its clamps, a
// smoke limiter, its actuator dynamics); the identification records them where the plant has them (point_run.hpp).
// (DieselAirpath's output names; the contract's signal names header does not carry them yet.)
inline constexpr char kWinjUsed[] = "w_inj_used", kUegrEff[] = "u_egr_eff", kUvgtEff[] = "u_vgt_eff";
inline const std::vector<std::string>& plant_applied_roles() {
  static const std::vector<std::string> r{kWinjUsed, kUegrEff, kUvgtEff};
  return r;
}

// Optional plant output: the oxygen-fuel ratio λ_O [1], recorded at each point's steady state for the soot row's λ
// term (table format 3, docs/identify.md); a plant without it gets a format-2 table and a note.
inline const std::string& plant_lambda_role() {
  static const std::string r{signals::lambda_O};
  return r;
}

// "role=name" entries into SystemConfig::names; throws std::invalid_argument for an unknown role.
void add_name_mapping(SystemConfig& cfg, const std::string& entry);
// "emissions_input=source" into SystemConfig::connect.
void add_connection(SystemConfig& cfg, const std::string& entry);

std::string mapped(const SystemConfig& cfg, const std::string& role);

// Builds the system (system inputs = the four plant-input roles, named by role) and checks that every
// mapped variable exists with the right causality. Errors name the FMU, the role and the variable.
master::System build_identification_system(const SystemConfig& cfg);

// The closed loop of the paper's validation (Fig. 8): the shipped resources/systems/closed_loop.ssd (or
// ControllerConfig::system), with its plant, emissions and controller components played by the configured FMUs
// (named here `plant`, `emissions`, `controller`), the plant's variables under the mapped names, the controller's
// tuning from ControllerConfig::ssv instead of the file's binding, and --connect replacing the file's source of an
// emissions input; an emissions FMU other than the file's gets the file's connections into the inputs it has and
// the rest by build_identification_system's rule. Components of the file feeding none of the three (the physics
// model) are left out.
struct ControllerConfig {
  std::filesystem::path fmu;         // HierarchicalMPC.fmu
  std::filesystem::path ssv;         // its tuning (resources/hierarchicalmpc/baseline.ssv); empty: FMU defaults
  std::vector<std::string> params;   // "controller.var=value", after the .ssv
  std::filesystem::path system;      // the loop's .ssd/.ssp; empty: default_closed_loop_system()
  // The file's names of the three components.
  std::string plant_component = "plant", emissions_component = "nn", controller_component = "mpc";
};
inline constexpr const char* kController = "controller";
std::filesystem::path default_closed_loop_system();  // resources/systems/closed_loop.ssd
master::System build_closed_loop_system(const SystemConfig& cfg, const ControllerConfig& controller);

// "plant.p_im" style signal names for the roles.
std::string plant_signal(const SystemConfig& cfg, const std::string& role);
// plant_signal of an applied role when the plant in `sys` has it as a Real output; empty otherwise.
std::string applied_signal(const master::System& sys, const SystemConfig& cfg, const std::string& role);
std::string emissions_signal(const SystemConfig& cfg, const std::string& role);

}  // namespace dieselmpc::identify
