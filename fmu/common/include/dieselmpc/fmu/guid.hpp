// The GUID is a hash of the declared interface (model info + every variable attribute,
// start values included), so the generator and the .so compute the same string and any
// interface change yields a new GUID.
#pragma once

#include <string>

#include "dieselmpc/fmu/unit.hpp"

namespace dieselmpc::fmu {

// The canonical text the GUID is hashed from (exposed for tests and diagnostics).
std::string canonical_interface_text(const ModelInfo& info, const Declaration& d);
// "{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}" from two independent 64-bit FNV-1a hashes.
std::string interface_guid(const ModelInfo& info, const Declaration& d);
// Exact text form of a double that round-trips (%.17g).
std::string format_real(double v);

}  // namespace dieselmpc::fmu
