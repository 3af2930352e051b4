// libFuzzer target: the SSP 1.0 reader (.ssd, and an .ssv it binds). The input is the .ssd; a
// ParameterBinding to "p.ssv" finds the same bytes again as the .ssv, so both readers see it.
#include <cstddef>
#include <cstdint>
#include <exception>

#include "fuzz_file_input.hpp"
#include "dieselmpc/system/ssp.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto ssd = dmpc_fuzz::write_input("s.ssd", data, size);
  dmpc_fuzz::write_input("p.ssv", data, size);
  try {
    (void)dieselmpc::master::parse_ssd(ssd);
  } catch (const std::exception&) {
  }
  try {
    (void)dieselmpc::master::parse_ssv(dmpc_fuzz::scratch_file("p.ssv"), "");
  } catch (const std::exception&) {
  }
  return 0;
}
