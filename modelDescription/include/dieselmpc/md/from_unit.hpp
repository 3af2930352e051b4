// Unit declaration -> ModelDescription (what the build-time generator writes).
#pragma once

#include <string>

#include "dieselmpc/fmu/unit.hpp"
#include "dieselmpc/md/model_description.hpp"

namespace dieselmpc::md {

// generation_date_and_time: an xs:dateTime, e.g. "2026-01-31T12:00:00Z" (see utc_now_xs()).
// Throws std::runtime_error naming the variable when a unit is not in the unit table.
ModelDescription from_unit(const fmu::ModelInfo& info, const fmu::Declaration& decl,
                           const std::string& generation_date_and_time);

// Current UTC time as xs:dateTime; honours SOURCE_DATE_EPOCH for reproducible builds.
std::string utc_now_xs();

}  // namespace dieselmpc::md
