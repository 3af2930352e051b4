// Accuracy metrics of a trained emissions model, as the paper reports them (mean absolute error of
// NOx in ppm and soot in %, transient and steady state separately, on the test split), plus RMSE and
// the coefficient of determination R^2 = 1 - SS_res / SS_tot.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace dieselmpc::train {

struct ErrorMetrics {
  std::size_t n = 0;
  double mae = 0.0;
  double rmse = 0.0;
  double r2 = 0.0;     // NaN when the measured values are constant (SS_tot = 0)
  double bias = 0.0;   // mean(predicted - measured)
};
ErrorMetrics error_metrics(std::span<const double> measured, std::span<const double> predicted);

struct MetricsRow {
  std::string subset;  // "transient", "steady state", "all"
  std::string output;  // e.g. "NOx"
  std::string unit;
  ErrorMetrics m;
};

std::string metrics_csv(const std::vector<MetricsRow>& rows);
std::string metrics_markdown(const std::vector<MetricsRow>& rows);

}  // namespace dieselmpc::train
