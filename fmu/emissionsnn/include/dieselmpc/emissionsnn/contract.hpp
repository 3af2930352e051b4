// The EmissionsNN FMU's interface contract: the inputs and outputs it declares (names and interface units,
// in declaration order). The FMU (fmu/emissionsnn/unit) declares exactly these and loads a weights file
// whose inputs and outputs are these names (in any order); `dieselmpc train` keeps this input set by
// default, so a trained network is one the FMU loads (docs/emissionsnn.md, "Input contract").
#pragma once

#include <array>
#include <string>
#include <vector>

#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::nn {

struct ContractPort {
  const char* name;
  const char* unit;
};

// Names and units are those of the DieselAirpath FMU's outputs (and its u_egr/u_vgt inputs), so that a
// system file connects plant -> network by name with no unit conversion.
inline constexpr std::array<ContractPort, 10> kEmissionsNnInputs{{{signals::p_rail, "MPa"},
                                                                   {signals::soi_main, "deg"},
                                                                   {signals::q_main, "mm3/stroke"},
                                                                   {signals::M_e, "N.m"},
                                                                   {signals::N_e, "rpm"},
                                                                   {signals::p_im, "kPa"},
                                                                   {signals::p_em, "kPa"},
                                                                   {signals::maf, "g/s"},
                                                                   {signals::u_egr, "%"},
                                                                   {signals::u_vgt, "%"}}};
inline constexpr std::array<ContractPort, 2> kEmissionsNnOutputs{{{signals::NOx, "ppm"}, {signals::soot, "%"}}};

inline std::vector<std::string> emissions_nn_input_names() {
  std::vector<std::string> v;
  for (const auto& p : kEmissionsNnInputs) v.emplace_back(p.name);
  return v;
}

}  // namespace dieselmpc::nn
