// libFuzzer target: the HierarchicalMPC LPV table reader.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <sstream>
#include <string>

#include "dieselmpc/lpv/lpv_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  try {
    (void)dieselmpc::hierarchicalmpc::read_lpv_table(in, "fuzz.lpv");
  } catch (const std::exception&) {
  }
  return 0;
}
