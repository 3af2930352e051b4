#pragma once
#include <string>

#include "dieselmpc/dieselairpath/parameters.hpp"

namespace dieselmpc::airpath::test {

inline std::string resource(const std::string& name) { return std::string(DIESELMPC_AIRPATH_RESOURCE_DIR) + "/" + name; }

inline const Parameters& params() {
  static const Parameters p = load_parameters(resource("engine_parameters.txt"));
  return p;
}

}  // namespace dieselmpc::airpath::test
