#pragma once
// The airpath MPC's weights and rate limits as FMU parameters (issue 14 item 3): one table of name, unit,
// declared range, description and the member of AirpathMpcParameters each binds. The HierarchicalMPC unit
// declares its parameters from it, and whoever writes a tuning for the FMU (the tuning rule of
// airpath_tuning.hpp, `dieselmpc retarget`) names them by it, so the names exist once.
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/hierarchicalmpc/airpath_mpc.hpp"

namespace dieselmpc::hierarchicalmpc {

struct AirpathParameter {
  const char* name;         // the FMU variable
  const char* unit;         // of the modelDescription's unit table
  double min;               // declared range [min, inf) (AirpathMpcParameters::validate() refuses R, rates = 0)
  const char* description;
  double& (*bind)(AirpathMpcParameters&);
};

std::span<const AirpathParameter> airpath_parameters();

// (name, value) of every parameter of the table for these parameters, in the table's order (an .ssv's lines).
std::vector<std::pair<std::string, double>> airpath_parameter_values(const AirpathMpcParameters& p);

}  // namespace dieselmpc::hierarchicalmpc
