// libFuzzer target: the calibration table readers (full-load curve, torque/fuel map, baseline
// calibration), each given the same input.
#include <cstddef>
#include <cstdint>
#include <exception>

#include "dieselmpc/calibration/tables.hpp"
#include "fuzz_file_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = dmpc_fuzz::write_input("table.csv", data, size);
  namespace c = dieselmpc::calibrate;
  try { (void)c::FullLoadCurve::load(file); } catch (const std::exception&) {}
  try { (void)c::TorqueFuelMap::load(file); } catch (const std::exception&) {}
  try { (void)c::BaselineCalibration::load(file); } catch (const std::exception&) {}
  return 0;
}
