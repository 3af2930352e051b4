#include "dieselmpc/algorithm/exogenous.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "dieselmpc/csv/csv_table.hpp"

namespace dieselmpc::master {

TimeSeries::TimeSeries(std::vector<double> t, std::vector<double> v, Interpolation mode, std::string label)
    : t_(std::move(t)), v_(std::move(v)), mode_(mode), label_(std::move(label)) {
  if (t_.empty()) throw std::invalid_argument(label_ + ": empty time series");
  if (t_.size() != v_.size())
    throw std::invalid_argument(label_ + ": " + std::to_string(t_.size()) + " times but " + std::to_string(v_.size()) +
                                " values");
  for (std::size_t i = 0; i < t_.size(); ++i) {
    if (!std::isfinite(t_[i]))
      throw std::invalid_argument(label_ + ": sample " + std::to_string(i + 1) + ": time is not a finite number");
    if (i > 0 && t_[i] < t_[i - 1])
      throw std::invalid_argument(label_ + ": sample " + std::to_string(i + 1) + ": time " + std::to_string(t_[i]) +
                                  " is before the previous one (" + std::to_string(t_[i - 1]) + ")");
  }
}

double TimeSeries::at(double t) const {
  const std::size_t n = t_.size();
  if (t <= t_.front()) {
    // At the first time itself a jump (repeated first time) resolves to the last of the repeats.
    std::size_t i = 0;
    while (i + 1 < n && t_[i + 1] == t_.front() && t >= t_.front()) ++i;
    return v_[i];
  }
  if (t >= t_.back()) return v_.back();
  // Find i with t_[i] <= t < t_[i+1]: the previous interval or the next one in the common case
  // of a simulation moving forward, a binary search otherwise.
  auto inside = [&](std::size_t i) { return i + 1 < n && t_[i] <= t && t < t_[i + 1]; };
  std::size_t i = hint_;
  if (!inside(i)) {
    if (inside(i + 1)) {
      ++i;
    } else {
      auto it = std::upper_bound(t_.begin(), t_.end(), t);
      i = static_cast<std::size_t>(it - t_.begin()) - 1;
    }
  }
  hint_ = i;
  if (mode_ == Interpolation::ZeroOrderHold) return v_[i];
  const double dt = t_[i + 1] - t_[i];
  if (dt <= 0.0) return v_[i + 1];
  const double w = (t - t_[i]) / dt;
  return v_[i] + w * (v_[i + 1] - v_[i]);
}

std::vector<std::pair<std::string, TimeSeries>> load_input_csv(const std::filesystem::path& file, Interpolation mode,
                                                               const std::string& time_column) {
  auto table = csv::read_csv(file);
  if (table.cols() < 2)
    throw csv::CsvError(file.string(), 0, 0, "an input file needs a time column and at least one signal column");
  if (table.rows() == 0) throw csv::CsvError(file.string(), 0, 0, "no data rows");
  std::size_t tc = time_column.empty() ? 0 : table.index(time_column);
  std::vector<std::pair<std::string, TimeSeries>> out;
  for (std::size_t c = 0; c < table.cols(); ++c) {
    if (c == tc) continue;
    try {
      out.emplace_back(table.names[c], TimeSeries(table.data[tc], table.data[c], mode,
                                                  file.string() + " column '" + table.names[c] + "'"));
    } catch (const std::invalid_argument& e) {
      throw csv::CsvError(file.string(), 0, 0, e.what());
    }
  }
  return out;
}

}  // namespace dieselmpc::master
