// The table of units the project's FMUs use, with their SI BaseUnit (value_SI = factor *
// value + offset). The generator refuses a unit that is not here.
#pragma once

#include <optional>
#include <string_view>
#include <vector>

#include "dieselmpc/md/model_description.hpp"

namespace dieselmpc::md {

std::optional<UnitDefinition> known_unit(std::string_view name);
std::vector<std::string_view> known_unit_names();

}  // namespace dieselmpc::md
