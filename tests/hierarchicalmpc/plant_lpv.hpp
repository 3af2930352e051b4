#pragma once
// An LPV table whose airpath models are linearisations of the DieselAirpath plant's steady state at the
// baseline calibration's actuator positions (finite differences), with a first-order response of
// assumed time constants; emissions models from synthetic_table(). It stands in for the identified
// resources/lpv/lpv_tables.txt in the FMU tests until `dieselmpc identify` has written it.
#include <string>
#include <vector>

#include "dieselmpc/lpv/lpv_table.hpp"

namespace dieselmpc::hierarchicalmpc::test {

// Grid speeds × fuels; baseline positions read from `baseline_calibration_csv`.
LpvTable plant_linearised_table(const std::vector<double>& N_e_rpm, const std::vector<double>& w_inj_mg,
                                const std::string& baseline_calibration_csv);

}  // namespace dieselmpc::hierarchicalmpc::test
