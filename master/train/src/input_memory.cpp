#include "dieselmpc/train/input_memory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "dieselmpc/emissionsnn/first_order_lag.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/text/number.hpp"

namespace dieselmpc::train {

std::vector<LaggedInput> lagged_inputs(const std::vector<std::string>& inputs, const std::vector<double>& taus_s) {
  std::vector<LaggedInput> out;
  for (std::size_t j = 0; j < taus_s.size(); ++j) {
    const double tau = taus_s[j];
    if (!std::isfinite(tau) || !(tau > 0.0))
      throw std::runtime_error("train: --input-lags: the time constant " + text::general(tau) + " s is not finite and > 0");
    if (std::find(taus_s.begin(), taus_s.begin() + static_cast<std::ptrdiff_t>(j), tau) != taus_s.begin() + static_cast<std::ptrdiff_t>(j))
      throw std::runtime_error("train: --input-lags: the time constant " + text::general(tau) + " s is given twice");
    for (const auto& in : inputs) out.push_back({in + "_lag" + csv::format_number(tau) + "s", in, tau});
  }
  return out;
}

std::vector<double> lag_column(const std::vector<double>& x, const std::vector<double>& time_s, const Segments& segments,
                               double tau_s) {
  if (x.size() != time_s.size() || segments.first.size() != x.size())
    throw std::runtime_error("lag_column: the column, the time and the segments differ in length");
  std::vector<double> y(x.size());
  for (std::size_t r = 0; r < x.size(); ++r) {
    if (segments.first[r] == r) {
      y[r] = x[r];
      continue;
    }
    if (!(time_s[r] > time_s[r - 1]))
      throw std::runtime_error("lag_column: time does not increase at data row " + std::to_string(r + 1) + " (" +
                               text::general(time_s[r - 1]) + " s, then " + text::general(time_s[r]) + " s)");
    y[r] = nn::first_order_lag_step(y[r - 1], x[r - 1], x[r], time_s[r] - time_s[r - 1], tau_s);
  }
  return y;
}

std::vector<double> recorded_input_lags(const nn::NetworkWeights& w, const std::string& where) {
  std::vector<std::string> measured;
  std::vector<double> taus;
  for (const auto& s : w.inputs) {
    if (!s.is_lag()) {
      measured.push_back(s.name);
    } else if (std::find(taus.begin(), taus.end(), s.lag_tau_s) == taus.end()) {
      taus.push_back(s.lag_tau_s);
    }
  }
  if (taus.empty()) return taus;
  // The file must be exactly what `train --input-lags` writes: the measured inputs, then their lags per time constant.
  const std::vector<LaggedInput> expected = lagged_inputs(measured, taus);
  bool same = w.inputs.size() == measured.size() + expected.size();
  for (std::size_t k = 0; same && k < expected.size(); ++k) {
    const nn::Signal& s = w.inputs[measured.size() + k];
    same = s.name == expected[k].name && s.lag_source == expected[k].source && s.lag_tau_s == expected[k].tau_s;
  }
  if (!same)
    throw std::runtime_error(where + ": its input_lag lines are not the pattern `train --input-lags` writes (the measured "
                             "inputs, then each of them lagged per time constant, named <input>_lag<tau>s): it cannot be "
                             "re-derived from the datasets");
  return taus;
}

}  // namespace dieselmpc::train
