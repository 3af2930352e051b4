// Exogenous (system-level) inputs: time series read from a CSV file or given in code.
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace dieselmpc::master {

enum class Interpolation { Linear, ZeroOrderHold };

// A scalar signal sampled at non-decreasing times. Outside [first, last] it holds the end values.
// A repeated time is a jump: from that time on the later sample applies (both interpolations).
// at() remembers the last interval (O(1) when time moves forward), so one object must not be
// read from two threads at once; Execution::set_input keeps its own copy.
class TimeSeries {
public:
  TimeSeries() = default;
  // Throws std::invalid_argument naming `label` on sizes that differ, an empty series, NaN or
  // decreasing times.
  TimeSeries(std::vector<double> t, std::vector<double> v, Interpolation mode, std::string label = "series");
  double at(double t) const;
  double first_time() const { return t_.front(); }
  double last_time() const { return t_.back(); }
  Interpolation mode() const { return mode_; }
  const std::string& label() const { return label_; }

private:
  std::vector<double> t_, v_;
  Interpolation mode_ = Interpolation::Linear;
  std::string label_;
  mutable std::size_t hint_ = 0;  // last interval used: steps move forward, so lookups are O(1)
};

// Reads a CSV (see common/csv_table.hpp) with a time column (`time_column`, or the first column
// when empty) and returns one series per other column, named by its header. Errors name the file.
std::vector<std::pair<std::string, TimeSeries>> load_input_csv(const std::filesystem::path& file, Interpolation mode,
                                                               const std::string& time_column = "");

}  // namespace dieselmpc::master
