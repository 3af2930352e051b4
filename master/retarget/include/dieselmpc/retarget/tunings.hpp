// The tunings `dieselmpc retarget` writes (step 5, docs/retarget.md): the shipped five bound to DIR's LPV table
// and targets, the soot limit rescaled, and the inner airpath MPC's weights and rate limits chosen for the plant
// by the stated rule of fmu/hierarchicalmpc (choose_airpath_weights, airpath_tuning.hpp) on DIR's identified table.
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/hierarchicalmpc/airpath_tuning.hpp"

namespace dieselmpc::retarget {

// The rule's answer for one identified table, starting from the controller's defaults (the values the shipped
// tunings run with: none of them sets an airpath parameter).
struct AirpathChoice {
  hierarchicalmpc::AirpathTuningResult result;
  std::size_t judged_points = 0;  // grid points where no actuator sat at a limit
  // (name, value) of every airpath FMU parameter, in airpath_parameters()' order: what the tunings get.
  std::vector<std::pair<std::string, double>> values;
  std::string summary() const;    // one sentence for retarget.md and the tunings' comment
};

AirpathChoice choose_airpath(const std::filesystem::path& lpv_table,
                             const hierarchicalmpc::AirpathTuningRule& rule = {});

// A shipped tuning (.ssv) bound to DIR's LPV table and targets (file: paths relative to DIR/tunings/), its soot
// limit times soot_ratio, the airpath parameters set to `airpath` (added, or replaced where the shipped file sets
// one), with `rule_comment` as its head comment. Throws std::runtime_error naming the file when the shipped file
// is not what it expects.
std::string tuning_ssv(const std::filesystem::path& shipped, double soot_ratio,
                       const std::vector<std::pair<std::string, double>>& airpath, const std::string& rule_comment);

}  // namespace dieselmpc::retarget
