#pragma once
#include <string>

#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/dieselairpath/parameters.hpp"

namespace dieselmpc::airpath::test {

inline std::string resource(const std::string& name) { return std::string(DMPC_TEST_RESOURCES_DIR "/dieselairpath") + "/" + name; }

inline const Parameters& params() {
  static const Parameters p = load_parameters(resource("engine_parameters.txt"));
  return p;
}

}  // namespace dieselmpc::airpath::test
