// libFuzzer target: the EmissionsNN weights file reader (a file an FMU parameter can name).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "dieselmpc/nnweights/weights_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)dieselmpc::nn::parse_weights(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.weights");
  } catch (const dieselmpc::nn::WeightsError&) {
  }
  return 0;
}
