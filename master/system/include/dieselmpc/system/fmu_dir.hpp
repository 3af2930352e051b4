// FMU sources of a system file resolved in a chosen folder first: `simulate --fmu-dir DIR` and
// `paper --fmu-dir DIR` run the shipped .ssd (which names "DieselAirpath.fmu", ...) on the FMUs of a
// build without copying or linking them next to the .ssd.
#pragma once

#include <filesystem>

#include "dieselmpc/system/ssp.hpp"

namespace dieselmpc::master {

// Every component whose source is written as a relative path is looked up as fmu_dir/<source as
// written>; when that file exists it is used, otherwise the source stays as resolved next to the .ssd.
// Absolute sources are left alone. Throws SystemError when fmu_dir is not a folder.
void resolve_fmu_sources(SystemSpec& spec, const std::filesystem::path& fmu_dir);

}  // namespace dieselmpc::master
