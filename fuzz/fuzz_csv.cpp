// libFuzzer target: the CSV reader (exogenous inputs, datasets, calibration tables all go through it).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "dieselmpc/csv/csv_table.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    auto t = dieselmpc::csv::parse_csv(text, "fuzz.csv");
    for (const auto& n : t.names) (void)t.find(n);
  } catch (const dieselmpc::csv::CsvError&) {
  }
  return 0;
}
